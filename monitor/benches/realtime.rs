//! The monitor at 2 kHz in real time, as deployed: the three release binaries as separate
//! processes over iceoryx2, insert tasks in a loop for `SABIR_BENCH_SECONDS` (default 60) of
//! real time, in three modes: detection only; with the lookahead predictor (the default: a point
//! every 10 ticks on the scoring loop); and with the lookahead and the DBN's mean rollouts of
//! k = 1000 every 100 ticks on the worker thread. For
//! each it prints the monitor's per-tick processing time (median, p99, p99.9, max, from its
//! status), samples seen and lost, false alarms during the normal tasks, the monitor's CPU use
//! (from `/proc`), and then, for an encoder failure injected mid-insertion, the latency from the
//! publication of the sample whose transition crossed the threshold to this process receiving
//! the alarm.
//!
//! Run: `cargo build --release --workspace && cargo bench -p monitor --bench realtime`
//! (the plant, controller and models binaries must exist in `target/release`). With
//! `SABIR_BENCH_CONSOLE=1` an operator console (`sabir-console`) is open on each rig throughout,
//! in a pseudo-terminal read as a terminal would, to show that watching does not slow the rig.
//! `SABIR_BENCH_MODEL=FILE` runs a given model (such as a deployable one with per-group
//! CUSUMs, which a 16-run bench model is too small to have) at its own calibrated threshold,
//! instead of training a small one and adding 100 nats to its threshold.
//! `SABIR_BENCH_RECORD=1` records the session (`monitor.record-dir`, in a temporary directory
//! removed afterwards) and prints the file's size and the ticks the writer dropped.
//! `SABIR_BENCH_BRIDGE=1` runs the bridge (`sabir-bridge`) on each rig throughout, its metrics
//! scraped every 100 ms (a hundred times a usual Prometheus rate), and prints the scrapes and the
//! bridge's CPU use. `SABIR_BENCH_BRIDGE=zenoh` also puts the rig on Zenoh as deployed across
//! hosts: the bridge a client of a `sabir-bridge router` over TLS with client certificates, its
//! state stream at 100 Hz, and a remote `sabir-bridge watch` through the router throughout.
//! `SABIR_BENCH_BRIDGE=all` adds the bridge's Foxglove server to that, with a viewer (the
//! tests' Foxglove client) subscribed to every channel throughout.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use sabir_e2e::{
    ControlProbe, Daemon, TOOL_BUFFER, binary, calibrated_threshold, subscribe, train_model,
    unique_prefix,
};
use sabir_protocol::ipc;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::*;

fn seconds() -> u64 {
    std::env::var("SABIR_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60)
}

/// Whether an operator console is to be open on each rig (`SABIR_BENCH_CONSOLE=1`).
fn console_open() -> bool {
    std::env::var("SABIR_BENCH_CONSOLE").is_ok_and(|v| v == "1")
}

/// Whether the bridge is to run and be scraped on each rig (`SABIR_BENCH_BRIDGE=1`, `zenoh`
/// or `all`).
fn bridge_on() -> bool {
    std::env::var("SABIR_BENCH_BRIDGE").is_ok_and(|v| v == "1" || v == "zenoh" || v == "all")
}

/// Whether the bridge is also on Zenoh over TLS through a router (`SABIR_BENCH_BRIDGE=zenoh`
/// or `all`).
fn bridge_on_zenoh() -> bool {
    std::env::var("SABIR_BENCH_BRIDGE").is_ok_and(|v| v == "zenoh" || v == "all")
}

/// Whether the bridge also serves Foxglove to a viewer (`SABIR_BENCH_BRIDGE=all`).
fn bridge_on_foxglove() -> bool {
    std::env::var("SABIR_BENCH_BRIDGE").is_ok_and(|v| v == "all")
}

/// The far side of a rig on Zenoh: a TLS router, the `[bridge]` section that makes the rig's
/// bridge its client, and (once started) a remote watcher following every line it prints.
struct RemoteSide {
    _router: Daemon,
    bridge_toml: String,
    watcher_args: Vec<String>,
    certs: PathBuf,
}

impl RemoteSide {
    fn start(prefix: &str) -> Self {
        use sabir_e2e::bridge::free_port;
        let certs = std::env::temp_dir().join(format!("{prefix}-certs"));
        let lab = sabir_e2e::tls::TestCa::new(&certs, "lab");
        let endpoint = format!("tls/127.0.0.1:{}", free_port());
        let (router, _) = sabir_e2e::bridge::start_router(&endpoint, &lab.leaf("router"), &[]);
        let bridge_toml = format!(
            "[bridge]\nzenoh-mode = \"client\"\nzenoh-connect = [\"{endpoint}\"]\nstate-hz = 100\n{}",
            lab.leaf("bench").toml()
        );
        let mut watcher_args = vec!["watch".to_owned(), "--zenoh".into(), endpoint];
        watcher_args.extend(lab.leaf("operator").args());
        Self {
            _router: router,
            bridge_toml,
            watcher_args,
            certs,
        }
    }
}

/// The bridge on a rig and a thread scraping its metrics every 100 ms until dropped; with
/// Foxglove, a viewer subscribed to every channel on a thread of its own.
struct ScrapedBridge {
    bridge: sabir_e2e::bridge::Bridge,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    scraper: Option<std::thread::JoinHandle<(u64, u64)>>,
    viewer: Option<std::thread::JoinHandle<u64>>,
}

impl ScrapedBridge {
    fn start(config: &Path, foxglove: bool) -> Self {
        use std::sync::atomic::{AtomicBool, Ordering};
        let args: &[&str] = if foxglove {
            &["--foxglove-listen", "127.0.0.1:0"]
        } else {
            &[]
        };
        let bridge = sabir_e2e::bridge::Bridge::start(config, args);
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let viewer = bridge.foxglove_port.map(|port| {
            let mut viewer =
                sabir_e2e::foxglove::FoxgloveClient::connect(port, Duration::from_secs(10))
                    .expect("a Foxglove viewer connects");
            let topics = [
                "/log",
                "/monitor/alarm",
                "/monitor/score",
                "/rig/state",
                "/rig/tip",
                "/rig/reference",
            ];
            viewer
                .wait_for_channels(&topics, Duration::from_secs(10))
                .expect("the Foxglove channels");
            viewer.subscribe(&topics).expect("a subscription");
            let stopping = std::sync::Arc::clone(&stop);
            std::thread::spawn(move || {
                let mut n = 0;
                while !stopping.load(Ordering::Relaxed) {
                    n += viewer.count_messages(Duration::from_millis(200));
                }
                viewer.close();
                n
            })
        });
        let (addr, stopping) = (bridge.addr, std::sync::Arc::clone(&stop));
        let scraper = std::thread::spawn(move || {
            let (mut ok, mut failed) = (0u64, 0u64);
            while !stopping.load(Ordering::Relaxed) {
                match sabir_e2e::bridge::scrape(addr) {
                    Ok(body) if body.ends_with("# EOF\n") => ok += 1,
                    _ => failed += 1,
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            (ok, failed)
        });
        Self {
            bridge,
            stop,
            scraper: Some(scraper),
            viewer,
        }
    }

    /// Stops scraping and viewing; the scrapes that answered, those that failed, and the
    /// messages the Foxglove viewer received (`None` without one).
    fn finish(&mut self) -> (u64, u64, Option<u64>) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let (ok, failed) = self
            .scraper
            .take()
            .map_or((0, 0), |t| t.join().unwrap_or((0, 0)));
        let viewed = self.viewer.take().map(|t| t.join().unwrap_or(0));
        (ok, failed, viewed)
    }
}

/// Whether the session is to be recorded (`SABIR_BENCH_RECORD=1`).
fn record_session() -> bool {
    std::env::var("SABIR_BENCH_RECORD").is_ok_and(|v| v == "1")
}

/// The model to run and the threshold to run it at: `SABIR_BENCH_MODEL` at its own threshold,
/// or a small model trained here at its threshold + 100 nats (16 runs calibrate a loose bound).
fn bench_model(dir: &Path) -> (PathBuf, f64) {
    if let Some(given) = std::env::var_os("SABIR_BENCH_MODEL") {
        let path = PathBuf::from(given);
        let threshold = calibrated_threshold(&path);
        return (path, threshold);
    }
    let path = dir.join("bench-hs.dbn");
    train_model("hs", 16, 20, 3, &path);
    let threshold = calibrated_threshold(&path) + 100.0;
    (path, threshold)
}

/// CPU seconds (user + system) used so far by process `pid`.
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = after.split_whitespace().collect();
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let f = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    // Fields 14 and 15 of stat (utime, stime) are 11 and 12 after the command name.
    (f(11) + f(12)) / tick
}

fn controller(config: &Path, args: &[&str]) -> std::process::Output {
    Command::new(binary("controller"))
        .args(args)
        .args(["--config", config.to_str().unwrap()])
        .output()
        .unwrap()
}

/// One configuration of prediction to measure.
#[derive(Debug, Clone, Copy)]
struct Mode {
    /// Its name in the output.
    name: &'static str,
    /// Whether the lookahead predictor runs.
    lookahead: bool,
    /// Mean-rollout horizon (0: none).
    horizon: usize,
}

fn run_mode(model: &Path, threshold: f64, mode: Mode) {
    let Mode {
        name,
        lookahead,
        horizon,
    } = mode;
    let prefix = unique_prefix(&format!("bench{horizon}{}", u8::from(lookahead)));
    let config = std::env::temp_dir().join(format!("{prefix}.toml"));
    // Authentication on, as deployed: heartbeats and alarms are signed and verified.
    let key = sabir_e2e::fresh_key(&prefix);
    let record_dir = std::env::temp_dir().join(format!("{prefix}-sessions"));
    let record = if record_session() {
        format!("record-dir = \"{}\"\n", record_dir.display())
    } else {
        String::new()
    };
    let remote = bridge_on_zenoh().then(|| RemoteSide::start(&prefix));
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {TOOL_BUFFER}\n\
             [monitor]\nlookahead-prediction = {lookahead}\nprediction-horizon-ticks = {horizon}\nincident-dir = \"\"\n\
             threshold = {threshold}\n{record}{}\n{}",
            sabir_e2e::security_toml(&key),
            remote.as_ref().map_or("", |r| r.bridge_toml.as_str())
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap().to_owned();
    let monitor_log = std::env::temp_dir().join(format!("{prefix}-monitor.log"));
    let mut monitor = Daemon::start_logged(
        "monitor",
        &["run", "--config", &c, "--model", model.to_str().unwrap()],
        &monitor_log,
        "info",
    );
    let _plant = Daemon::start("sim-plant", &["run", "--clock", "realtime", "--config", &c]);
    let _controller = Daemon::start("controller", &["run", "--config", &c]);
    let probe = ControlProbe::connect(&prefix);
    probe
        .wait_for(Duration::from_secs(30), |r| r.monitor_alive == 1)
        .expect("the rig came up");
    // The controller starts halted, holding what it measured, until an operator says.
    sabir_e2e::acknowledge_start(&config);
    let console = console_open().then(|| {
        let c = sabir_e2e::pty::Console::start(&config);
        c.wait_for(
            &["alive"],
            Duration::from_secs(20),
            "the console shows the rig",
        );
        c
    });
    let mut bridge = bridge_on().then(|| ScrapedBridge::start(&config, bridge_on_foxglove()));
    let watcher = remote.as_ref().map(|r| {
        let args: Vec<&str> = r.watcher_args.iter().map(String::as_str).collect();
        let (watcher, lines) = sabir_e2e::bridge::follow(&args);
        sabir_e2e::bridge::line_where(&lines, Duration::from_secs(20), |l| {
            l.contains(": status: tick")
        })
        .expect("the remote watcher sees the rig through the router");
        (watcher, lines)
    });
    let bridge_cpu0 = bridge
        .as_ref()
        .map_or(0.0, |b| cpu_seconds(b.bridge.daemon.child.id()));
    let node = ipc::create_node("bench").unwrap();
    let alarms = subscribe::<Alarm>(&node, &prefix, Topic::Alarm);
    let status = subscribe::<MonitorStatus>(&node, &prefix, Topic::Status);
    let latest_status = || {
        let mut last = None;
        while let Some(s) = status.receive().unwrap() {
            last = Some(*s);
        }
        last
    };
    let pid = monitor.child.id();
    let cpu0 = cpu_seconds(pid);
    let t0 = Instant::now();
    let mut tasks = 0;
    let mut false_alarms = 0;
    while t0.elapsed() < Duration::from_secs(seconds()) {
        let y = format!("{:.1}", (tasks % 5) as f64 - 2.0);
        let out = controller(
            &config,
            &[
                "task", "insert", "--entry", "95", &y, "0", "--depth", "16", "--wait",
            ],
        );
        let failed = !out.status.success();
        if failed {
            eprintln!(
                "task {tasks} ended: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        tasks += 1;
        let mut raised = 0u32;
        while let Some(a) = alarms.receive().unwrap() {
            if a.state == AlarmState::Raised as u32 {
                false_alarms += 1;
                raised += 1;
            } else if a.state == AlarmState::Cleared as u32 {
                raised = raised.saturating_sub(1);
            }
        }
        if failed {
            // No new motion while an alarm is raised: wait (up to 10 s) for it to clear, then
            // abort the halted task, instead of retrying every few milliseconds.
            let until = Instant::now() + Duration::from_secs(10);
            while raised > 0 && Instant::now() < until {
                while let Some(a) = alarms.receive().unwrap() {
                    if a.state == AlarmState::Cleared as u32 {
                        raised -= 1;
                    }
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = controller(&config, &["ack", "--abort"]);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let cpu = cpu_seconds(pid) - cpu0;
    let bridge_figures = bridge.as_mut().map(|b| {
        let cpu = cpu_seconds(b.bridge.daemon.child.id()) - bridge_cpu0;
        (b.finish(), cpu)
    });
    std::thread::sleep(Duration::from_millis(200));
    let s = latest_status().expect("monitor status");
    if let Some(c) = &console {
        // Still drawing the rig at the end.
        c.wait_for(
            &["alive", "score"],
            Duration::from_secs(5),
            "the console at the end",
        );
    }
    println!(
        "{name}{}: {tasks} insert tasks in {wall:.0} s; processing median {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; {} samples seen, {} lost; {false_alarms} alarms on normal tasks; monitor CPU {:.1} % of one core; prediction refresh {:.3} s",
        match (console.is_some(), bridge.is_some()) {
            (true, true) => " (console open, bridge scraped)",
            (true, false) => " (console open)",
            (false, true) => " (bridge scraped)",
            (false, false) => "",
        },
        s.proc_p50_ns as f64 / 1e3,
        s.proc_p99_ns as f64 / 1e3,
        s.proc_p999_ns as f64 / 1e3,
        s.proc_max_ns as f64 / 1e3,
        s.samples_seen,
        s.samples_lost,
        100.0 * cpu / wall,
        s.prediction_refresh_s
    );
    if let Some(((ok, failed, viewed), cpu)) = bridge_figures {
        println!(
            "          bridge: {ok} scrapes answered, {failed} failed (every 100 ms); bridge CPU {:.1} % of one core",
            100.0 * cpu / wall
        );
        if let Some(n) = viewed {
            println!(
                "          foxglove: a viewer subscribed to all six channels received {n} messages ({:.0} per second)",
                n as f64 / wall
            );
        }
    }
    if let Some((_watcher, lines)) = &watcher {
        println!(
            "          on zenoh over TLS through a router (state at 100 Hz): the remote watcher printed {} more lines",
            lines.try_iter().count()
        );
    }
    if let Some(r) = &remote {
        let _ = std::fs::remove_dir_all(&r.certs);
    }
    // Publish-to-alarm latency: an encoder failure mid-insertion.
    let software = subscribe::<SoftwareSample>(&node, &prefix, Topic::Software);
    sabir_e2e::encoder_fault_mid_insertion(&config, &probe);
    let mut published: HashMap<u64, u64> = HashMap::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut latency = None;
    while latency.is_none() && Instant::now() < deadline {
        while let Some(s) = software.receive().unwrap() {
            published.insert(s.header.tick, s.header.mono_ns);
        }
        while let Some(a) = alarms.receive().unwrap() {
            let received = monotonic_ns();
            if a.kind == AlarmKind::Detection as u32 && a.state == AlarmState::Raised as u32 {
                latency = Some((a.header.tick, received, a.header.mono_ns));
            }
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    match latency {
        Some((tick, received, sent)) => match published.get(&tick) {
            Some(&p) => println!(
                "          encoder failure: sample published to alarm received {:.2} ms (monitor publishing the alarm {:.2} ms after the sample)",
                (received - p) as f64 * 1e-6,
                (sent.saturating_sub(p)) as f64 * 1e-6
            ),
            None => println!(
                "          encoder failure: alarm at tick {tick}, its sample not seen by the bench"
            ),
        },
        None => println!("          encoder failure: no detection alarm within 10 s"),
    }
    // The monitor logs what each phase of its per-tick work cost when it stops.
    monitor.terminate(Duration::from_secs(5));
    let log = std::fs::read_to_string(&monitor_log).unwrap_or_default();
    match log.lines().find(|l| l.contains("phase costs")) {
        Some(line) => {
            let field = |name: &str| -> f64 {
                line.split_whitespace()
                    .filter_map(|w| {
                        // Strip the ANSI colour codes of the log's field names.
                        let w: String = w.chars().filter(|c| !c.is_control()).collect();
                        let w = w.replace("[3m", "").replace("[0m", "").replace("[2m", "");
                        w.strip_prefix(&format!("{name}=")).map(str::to_owned)
                    })
                    .find_map(|v| v.parse().ok())
                    .unwrap_or(f64::NAN)
            };
            let phase = |p: &str| {
                format!(
                    "{p} {:.2} / {:.2}",
                    field(&format!("{p}_p50_ns")) / 1e3,
                    field(&format!("{p}_p99_ns")) / 1e3
                )
            };
            println!(
                "          per tick, median / p99 µs (50 ns buckets): {}, {}, {}, {}, {}; per pass: {}",
                phase("wake"),
                phase("join"),
                phase("score"),
                phase("alarms"),
                phase("hand_offs"),
                phase("rest")
            );
        }
        None => println!("          phase costs: not in the monitor's log"),
    }
    if record_session() {
        let files: Vec<(String, u64)> = std::fs::read_dir(&record_dir)
            .map(|d| {
                d.flatten()
                    .map(|e| {
                        let size = e.metadata().map_or(0, |m| m.len());
                        (e.file_name().to_string_lossy().into_owned(), size)
                    })
                    .collect()
            })
            .unwrap_or_default();
        let fell_behind = log.lines().find(|l| l.contains("fell behind"));
        println!(
            "          session recording: {} file(s), {:.1} MB; {}",
            files.len(),
            files.iter().map(|f| f.1).sum::<u64>() as f64 / 1e6,
            fell_behind.map_or("no ticks dropped".to_owned(), |l| l.trim().to_owned())
        );
        let _ = std::fs::remove_dir_all(&record_dir);
    }
    let _ = std::fs::remove_file(&monitor_log);
    let _ = std::fs::remove_file(&config);
    let _ = std::fs::remove_file(&key);
}

fn main() {
    let dir = std::env::temp_dir().join(format!("monitor-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (model, threshold) = bench_model(&dir);
    println!(
        "monitor at 2 kHz in real time, {} s per mode, model {} at threshold {threshold:.1}{}",
        seconds(),
        model.display(),
        if record_session() {
            ", session recorded"
        } else {
            ""
        }
    );
    for mode in [
        Mode {
            name: "detection only",
            lookahead: false,
            horizon: 0,
        },
        Mode {
            name: "lookahead (default)",
            lookahead: true,
            horizon: 0,
        },
        Mode {
            name: "lookahead + rollouts k = 1000",
            lookahead: true,
            horizon: 1000,
        },
    ] {
        run_mode(&model, threshold, mode);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
