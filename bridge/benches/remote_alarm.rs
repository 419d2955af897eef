//! From the rig's shared memory to another host's Zenoh session, on loopback: the three release
//! daemons in real time; by default over TLS with client certificates through a router (the
//! bridge a client of `sabir-bridge router`, this process another client: the two-host
//! deployment), or with `SABIR_BENCH_TRANSPORT=tcp` plain TCP straight to the bridge in peer
//! mode.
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

use sabir_bridge::session::{Role, session_config};
use sabir_config::TlsFiles;
use sabir_e2e::bridge::{follow, line_where};
use sabir_e2e::tls::TestCa;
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
    let tls = std::env::var("SABIR_BENCH_TRANSPORT").as_deref() != Ok("tcp");
    // TLS: a lab CA, the router's, the bridge's and this client's certificates.
    let certs = tls.then(|| {
        let lab = TestCa::new(&dir.join("certs"), "lab");
        (lab.leaf("router"), lab.leaf("bench"), lab.leaf("operator"))
    });
    let endpoint = format!("{}/127.0.0.1:{port}", if tls { "tls" } else { "tcp" });
    let mut router_args = vec!["router".to_owned(), "--listen".into(), endpoint.clone()];
    let zenoh_section = match &certs {
        Some((router, bridge, _)) => {
            router_args.extend(router.args());
            format!(
                "zenoh-mode = \"client\"\nzenoh-connect = [\"{endpoint}\"]\n{}",
                bridge.toml()
            )
        }
        None => format!("zenoh-mode = \"peer\"\nzenoh-listen = [\"{endpoint}\"]\n"),
    };
    let _router = tls.then(|| {
        let args: Vec<&str> = router_args.iter().map(String::as_str).collect();
        let (router, routed) = follow(&args);
        line_where(&routed, Duration::from_secs(20), |l| {
            l.starts_with("routing as")
        })
        .expect("the router came up");
        router
    });
    let config = dir.join("bench.toml");
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {TOOL_BUFFER}\n\
             [monitor]\nincident-dir = \"\"\nthreshold = {threshold}\nalarm-update-ticks = 20\n{}\n\
             [bridge]\nrig = \"bench\"\nmetrics-listen = \"\"\n{zenoh_section}",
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
    // The controller starts halted, holding what it measured, until an operator says.
    sabir_e2e::acknowledge_start(&config);
    // Metrics off: nothing to read back from its first line.
    let _bridge = Daemon::start("sabir-bridge", &["run", "--config", &c]);

    let operator = certs.as_ref().map(|(_, _, operator)| TlsFiles {
        ca: operator.ca.clone(),
        cert: operator.cert.clone(),
        key: operator.key.clone(),
    });
    // The bridge listens (peer) or has reached the router (client) a moment after it starts.
    let opened = Instant::now();
    let session = loop {
        let zc = session_config(
            Role::Client,
            &[],
            std::slice::from_ref(&endpoint),
            operator.as_ref(),
        )
        .expect("a client's configuration");
        match zenoh::open(zc).wait() {
            Ok(s) => break s,
            Err(e) if opened.elapsed() > Duration::from_secs(20) => {
                panic!("no zenoh session on {endpoint} within 20 s: {e}")
            }
            Err(_) => std::thread::sleep(Duration::from_millis(200)),
        }
    };
    let path = if tls {
        "loopback TLS via a router"
    } else {
        "loopback TCP to the bridge"
    };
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
        "bridge on zenoh, {path}: {} status samples in {:.0} s of {tasks} insert tasks; monitor publication to remote receipt median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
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
