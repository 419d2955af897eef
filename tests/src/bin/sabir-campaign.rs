//! `sabir-campaign`: a fault campaign against the three release daemons in real time. Each case
//! runs on a fresh rig (its own prefix) during an insert task: processes SIGKILLed or stalled at
//! a random moment (and restarted), every fault kind injected, corrupt inputs published on the
//! topics, and a malformed model file and a bad configuration given at start. For each case it
//! reports what was detected (alarm kind), how fast, whether motion halted, and whether the rig
//! recovered; at the end it checks that every incident file written is whole.
//!
//! `cargo build --release --workspace && target/release/sabir-campaign [--seed S] [--only CASE]
//! [--repeat N]`: `--only` runs one case (its name as the table prints it without the group:
//! `saturation`, `kill-plant`, `nan`, `malformed-model`, ...), `--repeat` each case N times
//! (each on a fresh rig, at its own random moment).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use sabir_e2e::{
    ControlProbe, Daemon, TOOL_BUFFER, binary, calibrated_threshold, subscribe, train_model,
    unique_prefix,
};
use sabir_protocol::ipc::{self, IpcService};
use sabir_protocol::*;

/// What one case found.
struct Outcome {
    case: String,
    /// What raised the alarm (or why nothing did).
    detected: String,
    /// A remark printed under the table.
    note: Option<String>,
    delay_ms: Option<f64>,
    halted: Option<bool>,
    recovered: Option<bool>,
    ok: bool,
}

struct Rig {
    prefix: String,
    config: PathBuf,
    plant: Option<Daemon>,
    controller: Option<Daemon>,
    monitor: Option<Daemon>,
    probe: ControlProbe,
    /// Keeps the subscribers' node alive.
    _node: ipc::IpcNode,
    alarms: Subscriber<IpcService, Alarm, ()>,
    truth: Subscriber<IpcService, PlantTruth, ()>,
}

struct Campaign {
    dir: PathBuf,
    model: PathBuf,
    threshold: f64,
    rng: u64,
    cases: usize,
}

impl Campaign {
    fn random(&mut self, lo: f64, hi: f64) -> f64 {
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        lo + (hi - lo) * ((self.rng >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn incidents(&self) -> PathBuf {
        self.dir.join("incidents")
    }

    fn start(&mut self, controller_args: &[&str]) -> Rig {
        self.cases += 1;
        let prefix = unique_prefix(&format!("campaign{}", self.cases));
        let config = self.dir.join(format!("{prefix}.toml"));
        let key = self.dir.join(format!("{prefix}.key"));
        let _ = std::fs::remove_file(&key);
        sabir_protocol::auth::StreamKey::generate(&key).unwrap();
        std::fs::write(
            &config,
            format!(
                "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {TOOL_BUFFER}\n\
                 [monitor]\nstale-input-ms = 100\nincident-dir = \"{}\"\nthreshold = {}\n\
                 [controller.safety]\nheartbeat-timeout-ms = 200\n{}",
                self.incidents().display(),
                self.threshold,
                sabir_e2e::security_toml(&key)
            ),
        )
        .unwrap();
        let c = config.to_str().unwrap().to_owned();
        let monitor = Daemon::start(
            "monitor",
            &[
                "run",
                "--config",
                &c,
                "--model",
                self.model.to_str().unwrap(),
            ],
        );
        let plant = Daemon::start("sim-plant", &["run", "--clock", "realtime", "--config", &c]);
        let mut args = vec!["run", "--config", c.as_str()];
        args.extend_from_slice(controller_args);
        let controller = Daemon::start("controller", &args);
        let probe = ControlProbe::connect(&prefix);
        probe
            .wait_for(Duration::from_secs(30), |r| r.monitor_alive == 1)
            .expect("the rig came up");
        let node = ipc::create_node("campaign").unwrap();
        let alarms = subscribe::<Alarm>(&node, &prefix, Topic::Alarm);
        let truth = subscribe::<PlantTruth>(&node, &prefix, Topic::Truth);
        Rig {
            prefix,
            config,
            plant: Some(plant),
            controller: Some(controller),
            monitor: Some(monitor),
            probe,
            _node: node,
            alarms,
            truth,
        }
    }
}

impl Rig {
    /// `sim-plant inject ARGS` against this rig's plant; panics unless the plant accepts it.
    fn inject(&self, args: &[&str]) {
        let out = Command::new(binary("sim-plant"))
            .arg("inject")
            .args(args)
            .args(["--config", self.config.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn ctl(&self, args: &[&str]) -> std::process::Output {
        Command::new(binary("controller"))
            .args(args)
            .args(["--config", self.config.to_str().unwrap()])
            .output()
            .unwrap()
    }

    fn insert(&self) {
        let out = self.ctl(&[
            "task", "insert", "--entry", "95", "1", "-1", "--depth", "16",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn wait_phase(&self, phase: MotionKind) {
        let _ = self
            .probe
            .wait_for(Duration::from_secs(30), |r| r.phase == phase as u32);
    }

    fn drain_alarms(&self) {
        while self.alarms.receive().unwrap().is_some() {}
    }

    /// The first alarm raised (optionally of `kind`) within `timeout`, and the wall time.
    fn first_alarm(&self, kind: Option<AlarmKind>, timeout: Duration) -> Option<(Alarm, Instant)> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            while let Some(a) = self.alarms.receive().unwrap() {
                let raised = a.state == AlarmState::Raised as u32;
                if raised && kind.is_none_or(|k| a.kind == k as u32) {
                    return Some((*a, Instant::now()));
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }

    fn cleared(&self, kind: AlarmKind, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            while let Some(a) = self.alarms.receive().unwrap() {
                if a.kind == kind as u32 && a.state == AlarmState::Cleared as u32 {
                    return true;
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        false
    }

    fn halted(&self) -> bool {
        self.probe
            .wait_for(Duration::from_secs(5), |r| r.state == 2)
            .is_some()
    }

    /// Whether the true tip moves less than 0.2 mm over 1 s (after 0.3 s to settle).
    fn tip_still(&self) -> bool {
        std::thread::sleep(Duration::from_millis(300));
        while self.truth.receive().unwrap().is_some() {}
        std::thread::sleep(Duration::from_millis(20));
        let first = self.latest_tip();
        std::thread::sleep(Duration::from_secs(1));
        match (first, self.latest_tip()) {
            (Some(a), Some(b)) => (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt() < 0.2,
            // No truth at all: the plant is gone, nothing moves it.
            _ => true,
        }
    }

    fn latest_tip(&self) -> Option<[f64; 3]> {
        let mut last = None;
        while let Some(t) = self.truth.receive().unwrap() {
            last = Some(t.tip_position);
        }
        last
    }

    fn restart(&mut self, name: &str, args: &[&str]) -> Daemon {
        let c = self.config.to_str().unwrap().to_owned();
        let mut all: Vec<&str> = args.to_vec();
        all.extend_from_slice(&["--config", &c]);
        let _ = &self.prefix;
        Daemon::start(name, &all)
    }
}

fn kill(d: &mut Option<Daemon>, signal: i32) {
    if let Some(mut d) = d.take() {
        d.signal(signal);
        let _ = d.child.wait();
    }
}

fn outcome(case: &str, alarm: Option<(Alarm, Instant)>, since: Instant) -> (String, Option<f64>) {
    match alarm {
        Some((a, at)) => (
            format!("{:?}", AlarmKind::from_raw(a.kind).expect("a known kind")),
            Some(at.duration_since(since).as_secs_f64() * 1e3),
        ),
        None => (format!("nothing ({case})"), None),
    }
}

fn process_case(c: &mut Campaign, which: &str) -> Outcome {
    let mut rig = c.start(&[]);
    rig.insert();
    rig.wait_phase(MotionKind::Approach);
    std::thread::sleep(Duration::from_secs_f64(c.random(0.2, 1.5)));
    rig.drain_alarms();
    let t0 = Instant::now();
    let (detected, delay, halted, recovered) = match which {
        "kill-plant" => {
            kill(&mut rig.plant, libc::SIGKILL);
            let a = rig.first_alarm(Some(AlarmKind::StaleInput), Duration::from_secs(5));
            let halted = rig.halted();
            // A restarted plant is a new robot with a new clock: the controller and monitor
            // trust only the robot they started with, so the stack restarts together.
            kill(&mut rig.controller, libc::SIGTERM);
            kill(&mut rig.monitor, libc::SIGTERM);
            rig.plant = Some(rig.restart("sim-plant", &["run", "--clock", "realtime"]));
            let m = c.model.to_str().unwrap().to_owned();
            rig.monitor = Some(rig.restart("monitor", &["run", "--model", &m]));
            rig.controller = Some(rig.restart("controller", &["run"]));
            let recovered = rig
                .probe
                .wait_for(Duration::from_secs(10), |r| r.monitor_alive == 1)
                .is_some();
            let (d, ms) = outcome(which, a, t0);
            (d, ms, Some(halted), Some(recovered))
        }
        "stall-plant" => {
            if let Some(p) = &rig.plant {
                p.signal(libc::SIGSTOP);
            }
            let a = rig.first_alarm(Some(AlarmKind::StaleInput), Duration::from_secs(5));
            let halted = rig.halted();
            if let Some(p) = &rig.plant {
                p.signal(libc::SIGCONT);
            }
            let recovered = rig.cleared(AlarmKind::StaleInput, Duration::from_secs(10));
            let (d, ms) = outcome(which, a, t0);
            (d, ms, Some(halted), Some(recovered))
        }
        "kill-controller" => {
            kill(&mut rig.controller, libc::SIGKILL);
            let a = rig.first_alarm(Some(AlarmKind::StaleInput), Duration::from_secs(5));
            // The controller cannot halt; the amplifiers' command watchdog must stop the motors.
            let still = rig.tip_still();
            rig.controller = Some(rig.restart("controller", &["run"]));
            let recovered = rig
                .probe
                .wait_for(Duration::from_secs(10), |r| r.monitor_alive == 1)
                .is_some();
            let (d, ms) = outcome(which, a, t0);
            (d, ms, Some(still), Some(recovered))
        }
        "kill-monitor" => {
            kill(&mut rig.monitor, libc::SIGKILL);
            let stopped = rig.probe.wait_for(Duration::from_secs(5), |r| r.state == 2);
            let ms = stopped.map(|_| t0.elapsed().as_secs_f64() * 1e3);
            let m = c.model.to_str().unwrap().to_owned();
            rig.monitor = Some(rig.restart("monitor", &["run", "--model", &m]));
            // The delegator trusts a restarted monitor only once an operator accepts it.
            let waiting = rig
                .probe
                .wait_for(Duration::from_secs(10), |r| r.monitor_alive == 2)
                .is_some();
            let accepted = waiting && rig.ctl(&["ack", "--accept-monitor"]).status.success();
            let recovered = accepted
                && rig
                    .probe
                    .wait_for(Duration::from_secs(10), |r| r.monitor_alive == 1)
                    .is_some();
            (
                "dead-man (no heartbeat)".into(),
                ms,
                Some(stopped.is_some()),
                Some(recovered),
            )
        }
        _ => unreachable!(),
    };
    let ok = delay.is_some() && halted == Some(true) && recovered == Some(true);
    Outcome {
        note: None,
        case: which.into(),
        detected,
        delay_ms: delay,
        halted,
        recovered,
        ok,
    }
}

fn fault_case(c: &mut Campaign, which: &str) -> Outcome {
    let oow = which == "oow";
    let mut rig = c.start(if oow {
        &["--fault-skip-workspace-check"]
    } else {
        &[]
    });
    let t0;
    if oow {
        rig.drain_alarms();
        t0 = Instant::now();
        let out = rig.ctl(&["task", "move", "--pose", "165", "30", "10", "0", "0"]);
        assert!(out.status.success());
    } else {
        rig.insert();
        rig.wait_phase(if which == "sweep" {
            MotionKind::Approach
        } else {
            MotionKind::Insert
        });
        std::thread::sleep(Duration::from_secs_f64(c.random(0.1, 0.8)));
        rig.drain_alarms();
        t0 = Instant::now();
        if which == "sweep" {
            let out = rig.ctl(&["inject-sweep"]);
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        } else {
            let (kind, magnitude, mode) = match which {
                "encoder" => ("encoder", "0", "freeze"),
                // The reading drops to the home angle.
                "encoder-zero" => ("encoder", "0", "zero"),
                "slip" => ("tendon-slip", "0.5", "freeze"),
                "noise" => ("noise-burst", "0.002", "freeze"),
                // 0.5 % of the voltage limit (0.12 V): an insertion commands well under 1 V,
                // so a higher limit is often never reached and changes nothing.
                _ => ("torque-saturation", "0.005", "freeze"),
            };
            rig.inject(&[
                "--kind",
                kind,
                "--motor",
                "2",
                "--magnitude",
                magnitude,
                "--mode",
                mode,
            ]);
        }
    }
    if which == "saturation" {
        return saturation_outcome(&rig, t0);
    }
    let a = rig.first_alarm(None, Duration::from_secs(10));
    let halted = a.is_some() && rig.halted();
    let (detected, delay) = outcome(which, a, t0);
    let _ = &mut rig;
    Outcome {
        note: None,
        case: format!("fault: {which}"),
        ok: delay.is_some() && halted,
        detected,
        delay_ms: delay,
        halted: Some(halted),
        recovered: None,
    }
}

/// A saturation changes nothing until a command reaches its reduced limit: the plant's ground
/// truth says when that first happened, and the delay is counted from there. A saturation that
/// never acted in 10 s left the robot exactly as without it; it is reported as such, and it is
/// only a correct outcome if no alarm halted a robot that behaved normally either.
fn saturation_outcome(rig: &Rig, injected: Instant) -> Outcome {
    let deadline = injected + Duration::from_secs(10);
    let mut acted: Option<(u64, Instant)> = None;
    let mut alarm: Option<(Alarm, Instant)> = None;
    while Instant::now() < deadline && alarm.is_none() {
        while let Some(t) = rig.truth.receive().unwrap() {
            if t.fault_limited != 0 && acted.is_none() {
                acted = Some((t.header.tick, Instant::now()));
            }
        }
        while let Some(a) = rig.alarms.receive().unwrap() {
            if a.state == AlarmState::Raised as u32 && alarm.is_none() {
                alarm = Some((*a, Instant::now()));
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let halted = alarm.is_some() && rig.halted();
    let name = |a: &Alarm| format!("{:?}", AlarmKind::from_raw(a.kind).expect("a known kind"));
    let after_injection = |at: Instant| at.duration_since(injected).as_secs_f64() * 1e3;
    let (detected, delay_ms, ok, note) = match (acted, alarm) {
        (Some((tick, at)), Some((a, _))) if a.header.tick < tick => (
            format!("{} (false alarm)", name(&a)),
            None,
            false,
            format!(
                "an alarm {} ticks before the reduced limit first cut a command ({:.0} ms after the injection)",
                tick - a.header.tick,
                after_injection(at)
            ),
        ),
        (Some((tick, at)), Some((a, _))) => (
            name(&a),
            Some(a.header.tick.saturating_sub(tick) as f64 * 0.5),
            halted,
            format!(
                "the reduced limit first cut a command {:.0} ms after the injection; the delay is counted from there; the alarm names {}",
                after_injection(at),
                Cause::from_raw(a.cause).map_or("no known cause".into(), |c| c.describe())
            ),
        ),
        (Some((_, at)), None) => (
            "nothing".into(),
            None,
            false,
            format!(
                "the reduced limit cut commands from {:.0} ms after the injection on, and nothing was detected",
                after_injection(at)
            ),
        ),
        (None, Some((a, at))) => (
            format!("{} (false alarm)", name(&a)),
            Some(after_injection(at)),
            false,
            "an alarm although the reduced limit never cut a command".into(),
        ),
        (None, None) => (
            "nothing (no effect)".into(),
            None,
            true,
            "the reduced limit never cut a command in 10 s: the robot moved as without the fault"
                .into(),
        ),
    };
    Outcome {
        case: "fault: saturation".into(),
        ok,
        detected,
        note: Some(format!("saturation: {note}")),
        delay_ms,
        halted: Some(halted),
        recovered: None,
    }
}

fn input_case(c: &mut Campaign, which: &str) -> Outcome {
    let rig = c.start(&[]);
    rig.insert();
    rig.wait_phase(MotionKind::Approach);
    // Every topic has one writer, so a corrupt sample comes from the writer itself: the
    // plant's corrupt-sample fault corrupts one published hardware sample (a broken driver).
    let corruption = match which {
        "nan" => "nan",
        "reordered" => "tick-behind",
        _ => "foreign-version",
    };
    rig.drain_alarms();
    let t0 = Instant::now();
    rig.inject(&["--kind", "corrupt-sample", "--corruption", corruption]);
    let want = if which == "foreign-version" {
        AlarmKind::ModelMismatch
    } else {
        AlarmKind::InvalidSample
    };
    let a = rig.first_alarm(Some(want), Duration::from_secs(5));
    let halted = rig.halted();
    let (detected, delay) = outcome(which, a, t0);
    Outcome {
        note: None,
        case: format!("input: {which}"),
        ok: delay.is_some() && halted,
        detected,
        delay_ms: delay,
        halted: Some(halted),
        recovered: None,
    }
}

fn refusal_case(c: &Campaign, which: &str) -> Outcome {
    let junk = c.dir.join("junk.dbn");
    std::fs::write(&junk, b"SABIRDBN but not really a model file").unwrap();
    let bad_config = c.dir.join("bad.toml");
    std::fs::write(&bad_config, "[monitor]\nwindow = 0\n").unwrap();
    let (name, args, want): (&str, Vec<String>, i32) = match which {
        "malformed-model" => (
            "monitor",
            vec!["run".into(), "--model".into(), junk.display().to_string()],
            3,
        ),
        "bad-config-monitor" => (
            "monitor",
            vec![
                "run".into(),
                "--model".into(),
                c.model.display().to_string(),
                "--config".into(),
                bad_config.display().to_string(),
            ],
            2,
        ),
        "bad-config-controller" => (
            "controller",
            vec![
                "run".into(),
                "--config".into(),
                bad_config.display().to_string(),
            ],
            2,
        ),
        _ => (
            "sim-plant",
            vec![
                "run".into(),
                "--config".into(),
                bad_config.display().to_string(),
            ],
            2,
        ),
    };
    let t0 = Instant::now();
    let out = Command::new(binary(name))
        .args(&args)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let code = out.status.code().unwrap_or(-1);
    let err = String::from_utf8_lossy(&out.stderr);
    let names_it = err.contains("junk.dbn") || err.contains("monitor.window");
    Outcome {
        note: None,
        case: format!("refused: {which}"),
        detected: format!(
            "exit code {code}{}",
            if names_it { ", names the problem" } else { "" }
        ),
        delay_ms: Some(t0.elapsed().as_secs_f64() * 1e3),
        halted: None,
        recovered: None,
        ok: code == want && names_it,
    }
}

/// Every incident file whole, no unfinished ones: (whole, unfinished, damaged).
fn check_incidents(dir: &Path) -> (usize, usize, Vec<String>) {
    let mut whole = 0;
    let mut partial = 0;
    let mut damaged = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        let name = p.display().to_string();
        if name.ends_with(".partial") {
            partial += 1;
        } else if name.ends_with(".mcap") {
            match models::recording::read(&p) {
                Ok(_) => whole += 1,
                Err(err) => damaged.push(format!("{name}: {err}")),
            }
        }
    }
    (whole, partial, damaged)
}

/// Every case, by group, in the order the campaign runs them.
const PROCESS_CASES: [&str; 4] = [
    "kill-plant",
    "stall-plant",
    "kill-controller",
    "kill-monitor",
];
const FAULT_CASES: [&str; 7] = [
    "encoder",
    "encoder-zero",
    "slip",
    "noise",
    "saturation",
    "sweep",
    "oow",
];
const INPUT_CASES: [&str; 3] = ["nan", "reordered", "foreign-version"];
const REFUSAL_CASES: [&str; 4] = [
    "malformed-model",
    "bad-config-monitor",
    "bad-config-controller",
    "bad-config-plant",
];

fn usage() -> String {
    format!(
        "usage: sabir-campaign [--seed S] [--only CASE] [--repeat N]: a fault campaign against the release daemons; cases: {}",
        PROCESS_CASES
            .iter()
            .chain(&FAULT_CASES)
            .chain(&INPUT_CASES)
            .chain(&REFUSAL_CASES)
            .copied()
            .collect::<Vec<_>>()
            .join(", ")
    )
}

fn main() {
    let mut seed = 7u64;
    let mut only: Option<String> = None;
    let mut repeat = 1usize;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seed" => match it.next().and_then(|s| s.parse().ok()) {
                Some(s) => seed = s,
                None => {
                    eprintln!("sabir-campaign: --seed needs a number\n{}", usage());
                    std::process::exit(1);
                }
            },
            "--only" => {
                let name = it.next().unwrap_or_default();
                let known = PROCESS_CASES
                    .iter()
                    .chain(&FAULT_CASES)
                    .chain(&INPUT_CASES)
                    .chain(&REFUSAL_CASES)
                    .any(|c| *c == name);
                if !known {
                    eprintln!("sabir-campaign: no case named {name:?}\n{}", usage());
                    std::process::exit(1);
                }
                only = Some(name);
            }
            "--repeat" => match it.next().and_then(|s| s.parse().ok()).filter(|&n| n > 0) {
                Some(n) => repeat = n,
                None => {
                    eprintln!(
                        "sabir-campaign: --repeat needs a positive number\n{}",
                        usage()
                    );
                    std::process::exit(1);
                }
            },
            "-h" | "--help" => {
                println!("{}", usage());
                return;
            }
            other => {
                eprintln!("sabir-campaign: unknown argument {other}");
                std::process::exit(1);
            }
        }
    }
    let dir = std::env::temp_dir().join(format!("sabir-campaign-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("hs.dbn");
    eprintln!("training a model on 16 normal runs (calibrated on 100 more)...");
    train_model("hs", 16, 100, 5, &model);
    let threshold = calibrated_threshold(&model);
    let mut c = Campaign {
        dir,
        model,
        threshold,
        rng: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
        cases: 0,
    };
    let mut results = Vec::new();
    let chosen = |which: &str| only.as_deref().is_none_or(|o| o == which);
    for _ in 0..repeat {
        for which in PROCESS_CASES.into_iter().filter(|w| chosen(w)) {
            eprintln!("case {which}...");
            results.push(process_case(&mut c, which));
        }
        for which in FAULT_CASES.into_iter().filter(|w| chosen(w)) {
            eprintln!("case fault {which}...");
            results.push(fault_case(&mut c, which));
        }
        for which in INPUT_CASES.into_iter().filter(|w| chosen(w)) {
            eprintln!("case input {which}...");
            results.push(input_case(&mut c, which));
        }
        for which in REFUSAL_CASES.into_iter().filter(|w| chosen(w)) {
            results.push(refusal_case(&c, which));
        }
    }
    let (whole, partial, damaged) = check_incidents(&c.incidents());
    let yn = |b: Option<bool>| match b {
        Some(true) => "yes",
        Some(false) => "NO",
        None => "-",
    };
    println!("fault campaign (seed {seed}): {} cases", results.len());
    println!(
        "{:<30} {:<28} {:>10} {:>7} {:>10} {:>5}",
        "case", "detected", "after ms", "halted", "recovered", "ok"
    );
    for r in &results {
        println!(
            "{:<30} {:<28} {:>10} {:>7} {:>10} {:>5}",
            r.case,
            r.detected,
            r.delay_ms.map_or("-".into(), |d| format!("{d:.0}")),
            yn(r.halted),
            yn(r.recovered),
            if r.ok { "ok" } else { "FAIL" }
        );
    }
    for note in results.iter().filter_map(|r| r.note.as_ref()) {
        println!("{note}");
    }
    println!(
        "incident files: {whole} whole, {partial} unfinished, {} damaged{}",
        damaged.len(),
        if damaged.is_empty() {
            String::new()
        } else {
            format!(": {}", damaged.join("; "))
        }
    );
    let failed = results.iter().filter(|r| !r.ok).count();
    println!(
        "{} of {} cases ok; logs and incidents in {}",
        results.len() - failed,
        results.len(),
        c.dir.display()
    );
    if failed > 0 || !damaged.is_empty() || partial > 0 {
        std::process::exit(1);
    }
}
