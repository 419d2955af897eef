//! `sabir-soak`: the three release daemons at 2 kHz in real time for a given time, insert tasks
//! in a loop, optionally with busy threads loading the same cores; then a report: ticks, samples
//! lost per process, plant deadline misses, ticks the controller caught up on after a stall, the
//! monitor's processing-time percentiles, alarms raised on the normal tasks (false alarms), and
//! each process's resident memory after the first task, at half time and at the end, split into
//! private memory (which must stay flat) and shared iceoryx2 segments (paged in as deeper queue
//! slots are first used; bounded by the mapped size, which is also printed).
//!
//! `cargo build --release --workspace && target/release/sabir-soak --minutes 10 --load 1`

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use sabir_e2e::{
    ControlProbe, Daemon, TOOL_BUFFER, binary, subscribe, train_model_with_beta, unique_prefix,
};

/// The trained model's bound on the probability that a normal task raises a detection alarm.
/// A soak runs about 400 tasks an hour, and every detection alarm halts: at `models train`'s
/// default of 0.01 a 10-minute soak expects 0.7 false halts by calibration alone. At 2e-4 it is
/// one in about 5000 tasks (12 hours of the soak), extrapolated from the held-out maxima's tail.
const SOAK_BETA: f64 = 2e-4;

/// Held-out normal runs the soak's model is calibrated on (20 tail excesses).
const SOAK_HELD_OUT: usize = 200;
use sabir_protocol::ipc;
use sabir_protocol::*;

struct Args {
    minutes: f64,
    load: usize,
    model: Option<PathBuf>,
}

fn parse_args() -> Args {
    let mut a = Args {
        minutes: 10.0,
        load: 0,
        model: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || {
            it.next()
                .unwrap_or_else(|| usage(&format!("{flag} needs a value")))
        };
        match flag.as_str() {
            "--minutes" => a.minutes = value().parse().unwrap_or_else(|_| usage("--minutes N")),
            "--load" => a.load = value().parse().unwrap_or_else(|_| usage("--load THREADS")),
            "--model" => a.model = Some(PathBuf::from(value())),
            "-h" | "--help" => usage(""),
            other => usage(&format!("unknown argument {other}")),
        }
    }
    a
}

fn usage(problem: &str) -> ! {
    if !problem.is_empty() {
        eprintln!("sabir-soak: {problem}");
    }
    eprintln!(
        "usage: sabir-soak [--minutes N (10)] [--load BUSY_THREADS (0)] [--model FILE]\n\
         Runs sim-plant, controller and monitor (release builds next to this binary) in real time."
    );
    std::process::exit(if problem.is_empty() { 0 } else { 1 })
}

/// Resident memory of a process, kB, split as the kernel counts it: private (heap, stacks) and
/// shared memory (the iceoryx2 segments it has mapped and touched).
#[derive(Debug, Clone, Copy, Default)]
struct Rss {
    anon_kb: u64,
    shmem_kb: u64,
    file_kb: u64,
    /// The size of every shared-memory mapping (the bound of `shmem_kb`).
    shm_mapped_kb: u64,
}

impl Rss {
    fn of(pid: u32) -> Self {
        let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        let field = |name: &str| {
            text.lines()
                .find(|l| l.starts_with(name))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
                .unwrap_or(0)
        };
        let smaps = std::fs::read_to_string(format!("/proc/{pid}/smaps")).unwrap_or_default();
        let mut in_shm = false;
        let mut shm_mapped_kb = 0;
        for line in smaps.lines() {
            let mut words = line.split_whitespace();
            match words.next() {
                Some("Size:") if in_shm => {
                    shm_mapped_kb += words.next().and_then(|v| v.parse().ok()).unwrap_or(0)
                }
                Some(first) if first.contains('-') && !first.ends_with(':') => {
                    in_shm = words.nth(4).is_some_and(|p| p.starts_with("/dev/shm/"))
                }
                _ => {}
            }
        }
        Self {
            shm_mapped_kb,
            anon_kb: field("RssAnon:"),
            shmem_kb: field("RssShmem:"),
            file_kb: field("RssFile:"),
        }
    }
}

/// The `key=value` fields of the last log line of `path` containing `marker` (ANSI removed).
fn summary_fields(path: &Path, marker: &str) -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut clean = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for d in chars.by_ref() {
                if d == 'm' {
                    break;
                }
            }
        } else {
            clean.push(c);
        }
    }
    clean
        .lines()
        .rev()
        .find(|l| l.contains(marker))
        .map(|l| {
            l.split_whitespace()
                .filter_map(|w| w.split_once('='))
                .map(|(k, v)| (k.to_owned(), v.to_owned()))
                .collect()
        })
        .unwrap_or_default()
}

fn main() {
    let args = parse_args();
    let dir = std::env::temp_dir().join(format!("sabir-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = args.model.clone().unwrap_or_else(|| {
        let path = dir.join("hs.dbn");
        eprintln!(
            "training a model on 16 normal runs (calibrated on {SOAK_HELD_OUT} more, \
             beta {SOAK_BETA})..."
        );
        train_model_with_beta("hs", 16, SOAK_HELD_OUT, 5, SOAK_BETA, &path);
        path
    });
    let prefix = unique_prefix("soak");
    let config = dir.join("soak.toml");
    let key = dir.join("soak.key");
    let _ = std::fs::remove_file(&key);
    sabir_protocol::auth::StreamKey::generate(&key).unwrap();
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {TOOL_BUFFER}\n[monitor]\nincident-dir = \"{}\"\n{}",
            dir.join("incidents").display(),
            sabir_e2e::security_toml(&key)
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap().to_owned();
    let start = |name: &str, args: &[&str]| {
        let log = std::fs::File::create(dir.join(format!("{name}.log"))).unwrap();
        let child = Command::new(binary(name))
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap();
        Daemon {
            child,
            name: name.into(),
        }
    };
    let mut monitor = start(
        "monitor",
        &["run", "--config", &c, "--model", model.to_str().unwrap()],
    );
    let mut plant = start("sim-plant", &["run", "--clock", "realtime", "--config", &c]);
    let mut controller = start("controller", &["run", "--config", &c]);
    let probe = ControlProbe::connect(&prefix);
    probe
        .wait_for(Duration::from_secs(30), |r| r.monitor_alive == 1)
        .expect("the rig came up");
    // The controller starts halted, holding what it measured, until an operator says.
    sabir_e2e::acknowledge_start(std::path::Path::new(&c));
    let node = ipc::create_node("soak").unwrap();
    let alarms = subscribe::<Alarm>(&node, &prefix, Topic::Alarm);
    let status = subscribe::<MonitorStatus>(&node, &prefix, Topic::Status);
    // Load: busy threads on the same cores.
    let stop_load = Arc::new(AtomicBool::new(false));
    let load: Vec<_> = (0..args.load)
        .map(|_| {
            let stop = stop_load.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    let pids = [
        ("sim-plant", plant.child.id()),
        ("controller", controller.child.id()),
        ("monitor", monitor.child.id()),
    ];
    let t0 = Instant::now();
    // The baseline is taken after the first task: buffers allocated at start-up (the
    // predictor's rollout, the recorder's ring) are only paged in when first used.
    let mut rss_start: Option<Vec<Rss>> = None;
    let mut rss_half: Option<Vec<Rss>> = None;
    let total = Duration::from_secs_f64(args.minutes * 60.0);
    let (mut tasks, mut failed, mut raised) = (0u64, 0u64, Vec::new());
    let mut refused_while_raised = 0u64;
    let mut last = None;
    while t0.elapsed() < total {
        let y = format!("{:.1}", (tasks % 7) as f64 - 3.0);
        let out = Command::new(binary("controller"))
            .args([
                "task", "insert", "--entry", "95", &y, "0", "--depth", "16", "--wait",
            ])
            .args(["--config", &c])
            .output()
            .unwrap();
        // Refused while the alarm of an earlier halt is still raised (the delegator allows no
        // new motion until the monitor clears it, about a second): not a task, wait and retry.
        if out.status.code() == Some(sabir_protocol::exit::Exit::Refused.code())
            && String::from_utf8_lossy(&out.stderr).contains("still raised")
        {
            refused_while_raised += 1;
            std::thread::sleep(Duration::from_millis(100));
            continue;
        }
        tasks += 1;
        let rss_now = || {
            pids.iter()
                .map(|(_, pid)| Rss::of(*pid))
                .collect::<Vec<_>>()
        };
        rss_start.get_or_insert_with(rss_now);
        if t0.elapsed() >= total / 2 {
            rss_half.get_or_insert_with(rss_now);
        }
        if !out.status.success() {
            failed += 1;
            let _ = Command::new(binary("controller"))
                .args(["ack", "--abort", "--config", &c])
                .output();
        }
        // Status is read as it comes, as an operator's tool would: samples left queued keep
        // the monitor's shared-memory chunks borrowed, and it pages in new ones.
        while let Some(s) = status.receive().unwrap() {
            last = Some(*s);
        }
        while let Some(a) = alarms.receive().unwrap() {
            if a.state == AlarmState::Raised as u32 {
                // What explains it, so a false alarm can be told from a real anomaly of the
                // rig (the incident file in the log directory has the seconds around it).
                let names = sabir_protocol::schema::state_schema();
                let top: Vec<String> = a.contributor_index[..(a.contributor_count as usize).min(4)]
                    .iter()
                    .zip(&a.contributor_nll)
                    .map(|(i, nll)| {
                        let name = names.get(*i as usize).map_or("?", |v| v.name.as_str());
                        format!("{name} {nll:.1}")
                    })
                    .collect();
                raised.push(format!(
                    "{:?} at tick {}, score {:.1} vs threshold {:.1}: {}",
                    AlarmKind::from_raw(a.kind),
                    a.header.tick,
                    a.score,
                    a.threshold,
                    top.join(", ")
                ));
            }
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let rss_end: Vec<Rss> = pids.iter().map(|(_, pid)| Rss::of(*pid)).collect();
    while let Some(s) = status.receive().unwrap() {
        last = Some(*s);
    }
    stop_load.store(true, Ordering::Relaxed);
    for t in load {
        let _ = t.join();
    }
    for d in [&mut controller, &mut plant, &mut monitor] {
        d.terminate(Duration::from_secs(5));
    }
    let plant_sum = summary_fields(&dir.join("sim-plant.log"), "sim-plant stopped");
    let ctl_sum = summary_fields(&dir.join("controller.log"), "controller stopped");
    let mon_sum = summary_fields(&dir.join("monitor.log"), "monitor stopped");
    let get =
        |m: &BTreeMap<String, String>, k: &str| m.get(k).cloned().unwrap_or_else(|| "?".into());
    println!(
        "soak: {wall:.0} s in real time at 2 kHz, {} busy thread(s) of load, {tasks} insert tasks ({failed} did not complete; {refused_while_raised} retries refused while an alarm was still raised)",
        args.load
    );
    println!(
        "  sim-plant:  {} ticks, {} deadline misses, {} late commands",
        get(&plant_sum, "ticks"),
        get(&plant_sum, "deadline_misses"),
        get(&plant_sum, "late_commands")
    );
    println!(
        "  controller: {} ticks, {} hardware samples lost, {} stepped late without a command (caught up after a stall), {} halts",
        get(&ctl_sum, "ticks"),
        get(&ctl_sum, "lost_samples"),
        get(&ctl_sum, "superseded"),
        get(&ctl_sum, "halts")
    );
    if let Some(s) = last {
        println!(
            "  monitor:    {} samples scored, {} lost, {} invalid; processing median {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
            s.samples_seen,
            s.samples_lost,
            s.invalid_samples,
            s.proc_p50_ns as f64 / 1e3,
            s.proc_p99_ns as f64 / 1e3,
            s.proc_p999_ns as f64 / 1e3,
            s.proc_max_ns as f64 / 1e3
        );
    } else {
        println!(
            "  monitor:    no status received; log: {}",
            get(&mon_sum, "scored")
        );
    }
    let rt = std::env::var(sabir_protocol::service::RT_PRIORITY_ENV).ok();
    println!(
        "  false halts (no fault was injected): {} halts, {} tasks did not complete; real-time priority: {}",
        get(&ctl_sum, "halts"),
        failed,
        rt.map_or("none (SCHED_OTHER)".to_owned(), |p| format!(
            "SCHED_FIFO {p} asked"
        ))
    );
    println!(
        "  alarms raised on normal tasks (false alarms): {}{}",
        raised.len(),
        if raised.is_empty() {
            String::new()
        } else {
            format!(" ({})", raised.join("; "))
        }
    );
    let rss_start = rss_start.unwrap_or_else(|| rss_end.clone());
    let rss_half = rss_half.unwrap_or_else(|| rss_start.clone());
    println!(
        "  memory (kB; private = heap and stacks, shared = iceoryx2 segments paged in, file = code):"
    );
    for (k, (name, _)) in pids.iter().enumerate() {
        let (a, h, e) = (rss_start[k], rss_half[k], rss_end[k]);
        println!(
            "    {name:<10} private {:>6} -> {:>6} -> {:>6} ({:+} in the second half), shared {:>6} -> {:>6} -> {:>6} of {} mapped, file {:>6} -> {:>6}",
            a.anon_kb,
            h.anon_kb,
            e.anon_kb,
            e.anon_kb as i64 - h.anon_kb as i64,
            a.shmem_kb,
            h.shmem_kb,
            e.shmem_kb,
            e.shm_mapped_kb,
            a.file_kb,
            e.file_kb,
        );
    }
    println!("    (after the first task -> at half time -> at the end)");
    println!("  logs: {}", dir.display());
}
