//! From the rig's shared memory to another Zenoh session, on loopback TCP: the three release
//! daemons in real time with the bridge in peer mode, and this process as the remote client.
//! It prints the hop every status sample takes (the monitor's publication to the remote
//! receipt: median, p99, max over `SABIR_BENCH_SECONDS`, default 20, of insert tasks), then
//! for an encoder failure injected mid-insertion the latency from the publication of the
//! sample whose transition crossed the threshold to the remote receipt of the alarm, and the
//! hop of each of the alarm's updates (every 20 ticks here) over the next 3 s.
//!
//! Run: `cargo build --release --workspace && cargo bench -p sabir-bridge --bench remote_alarm`
//! (`SABIR_BENCH_MODEL=FILE` runs a given model at its own threshold).

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use sabir_e2e::{
    ControlProbe, Daemon, TOOL_BUFFER, binary, calibrated_threshold, subscribe, train_model,
    unique_prefix,
};
use sabir_protocol::ipc;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{SoftwareSample, Topic};
use zenoh::Wait;

fn seconds() -> u64 {
    std::env::var("SABIR_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20)
}

fn quantile(sorted: &[u64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i] as f64
}

/// What the remote session received: per status its hop (ns), and the detection alarm's tick
/// with its receipt time.
#[derive(Default)]
struct Received {
    status_hops_ns: Vec<u64>,
    /// Every alarm publication's hop (raised, then updated every 10 ms while it holds).
    alarm_hops_ns: Vec<u64>,
    alarm: Option<(u64, u64)>,
}

/// A sample's JSON object, `None` if it is not one.
fn json_of(sample: &zenoh::sample::Sample) -> Option<serde_json::Value> {
    serde_json::from_slice(&sample.payload().to_bytes()).ok()
}

fn main() {
    let dir = std::env::temp_dir().join(format!("remote-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (model, threshold) = match std::env::var_os("SABIR_BENCH_MODEL") {
        Some(m) => {
            let m = PathBuf::from(m);
            let t = calibrated_threshold(&m);
            (m, t)
        }
        None => {
            let m = dir.join("bench-hs.dbn");
            train_model("hs", 16, 20, 3, &m);
            let t = calibrated_threshold(&m) + 100.0;
            (m, t)
        }
    };
    let prefix = unique_prefix("remote");
    let key = sabir_e2e::fresh_key(&prefix);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let config = dir.join("bench.toml");
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {TOOL_BUFFER}\n\
             [monitor]\nincident-dir = \"\"\nthreshold = {threshold}\nalarm-update-ticks = 20\n{}\n\
             [bridge]\nrig = \"bench\"\nmetrics-listen = \"\"\nzenoh-mode = \"peer\"\nzenoh-listen = [\"{endpoint}\"]\n",
            sabir_e2e::security_toml(&key)
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap().to_owned();
    let _monitor = Daemon::start(
        "monitor",
        &["run", "--config", &c, "--model", model.to_str().unwrap()],
    );
    let _plant = Daemon::start("sim-plant", &["run", "--clock", "realtime", "--config", &c]);
    let _controller = Daemon::start("controller", &["run", "--config", &c]);
    let probe = ControlProbe::connect(&prefix);
    probe
        .wait_for(Duration::from_secs(30), |r| r.monitor_alive == 1)
        .expect("the rig came up");
    // Metrics off: nothing to read back from its first line; a moment to listen.
    let _bridge = Daemon::start("sabir-bridge", &["run", "--config", &c]);
    std::thread::sleep(Duration::from_secs(1));

    let mut zc = zenoh::Config::default();
    zc.insert_json5("mode", "\"client\"").unwrap();
    zc.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    zc.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let session = zenoh::open(zc).wait().expect("the bridge's zenoh endpoint");
    let received = Arc::new(Mutex::new(Received::default()));
    let on_status = {
        let r = Arc::clone(&received);
        move |sample: zenoh::sample::Sample| {
            let now = monotonic_ns();
            let Some(v) = json_of(&sample) else {
                return;
            };
            if let Some(sent) = v["published_mono_ns"].as_u64() {
                r.lock()
                    .unwrap()
                    .status_hops_ns
                    .push(now.saturating_sub(sent));
            }
        }
    };
    let on_alarm = {
        let r = Arc::clone(&received);
        move |sample: zenoh::sample::Sample| {
            let now = monotonic_ns();
            let Some(v) = json_of(&sample) else {
                return;
            };
            let mut r = r.lock().unwrap();
            if let Some(sent) = v["published_mono_ns"].as_u64() {
                r.alarm_hops_ns.push(now.saturating_sub(sent));
            }
            if v["kind"] == "detection" && v["state"] == "raised" && r.alarm.is_none() {
                r.alarm = v["tick"].as_u64().map(|t| (t, now));
            }
        }
    };
    let _status = session
        .declare_subscriber("sabir/bench/status")
        .callback(on_status)
        .wait()
        .unwrap();
    let _alarms = session
        .declare_subscriber("sabir/bench/alarm")
        .callback(on_alarm)
        .wait()
        .unwrap();

    let controller = |args: &[&str]| {
        Command::new(binary("controller"))
            .args(args)
            .args(["--config", &c])
            .output()
            .unwrap()
    };
    let t0 = Instant::now();
    let mut tasks = 0;
    while t0.elapsed() < Duration::from_secs(seconds()) {
        let y = format!("{:.1}", (tasks % 5) as f64 - 2.0);
        controller(&[
            "task", "insert", "--entry", "95", &y, "0", "--depth", "16", "--wait",
        ]);
        tasks += 1;
    }
    let mut hops = received.lock().unwrap().status_hops_ns.clone();
    hops.sort_unstable();
    println!(
        "bridge on zenoh, loopback TCP: {} status samples in {:.0} s of {tasks} insert tasks; monitor publication to remote receipt median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        hops.len(),
        t0.elapsed().as_secs_f64(),
        quantile(&hops, 0.5) * 1e-6,
        quantile(&hops, 0.99) * 1e-6,
        hops.last().copied().unwrap_or(0) as f64 * 1e-6,
    );

    // An encoder failure mid-insertion: sample publication to remote alarm receipt.
    let node = ipc::create_node("remote-bench").unwrap();
    let software = subscribe::<SoftwareSample>(&node, &prefix, Topic::Software);
    sabir_e2e::encoder_fault_mid_insertion(&config, &probe);
    let mut published: HashMap<u64, u64> = HashMap::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut alarm = None;
    while alarm.is_none() && Instant::now() < deadline {
        while let Some(s) = software.receive().unwrap() {
            published.insert(s.header.tick, s.header.mono_ns);
        }
        alarm = received.lock().unwrap().alarm;
        std::thread::sleep(Duration::from_micros(200));
    }
    while let Some(s) = software.receive().unwrap() {
        published.insert(s.header.tick, s.header.mono_ns);
    }
    match alarm {
        Some((tick, at)) => match published.get(&tick) {
            Some(&p) => println!(
                "          encoder failure: sample published to remote alarm received {:.2} ms",
                at.saturating_sub(p) as f64 * 1e-6
            ),
            None => {
                println!("          encoder failure: alarm at tick {tick}, its sample not seen")
            }
        },
        None => println!("          encoder failure: no remote detection alarm within 10 s"),
    }
    // The alarm's updates (every 20 ticks while it holds) for a few seconds: each one's hop.
    received.lock().unwrap().alarm_hops_ns.clear();
    std::thread::sleep(Duration::from_secs(3));
    let mut hops = received.lock().unwrap().alarm_hops_ns.clone();
    hops.sort_unstable();
    println!(
        "          its {} updates over 3 s: monitor publication to remote receipt median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        hops.len(),
        quantile(&hops, 0.5) * 1e-6,
        quantile(&hops, 0.99) * 1e-6,
        hops.last().copied().unwrap_or(0) as f64 * 1e-6,
    );
    drop(session);
    let _ = std::fs::remove_file(&key);
    let _ = std::fs::remove_dir_all(&dir);
}
