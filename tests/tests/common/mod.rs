//! The rig the end-to-end test binaries share: the three daemons as separate processes over
//! iceoryx2 (plant in lockstep) under a prefix of their own, a small calibrated model trained
//! once per build with the real `models` command, and helpers that drive the rig through
//! the real command-line tools. Not every test binary uses every helper.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use sabir_e2e::{ControlProbe, Daemon, binary, unique_prefix};
use sabir_protocol::ipc::{self, IpcSettings};
use sabir_protocol::*;

pub const BUFFER: usize = 4096;

/// Nats added to the model's calibrated threshold in these tests. The calibration bounds false
/// alarms per normal run at 5 %, which a product accepts but a suite of several runs would turn
/// into a flaky test (sensor noise differs run to run); the faults tested here score far above it.
pub const TEST_THRESHOLD_MARGIN: f64 = 100.0;

/// The calibrated threshold of the test model, read back with `models inspect`.
pub fn calibrated_threshold() -> f64 {
    static THRESHOLD: OnceLock<f64> = OnceLock::new();
    *THRESHOLD.get_or_init(|| sabir_e2e::calibrated_threshold(model()))
}

/// A small calibrated model, trained with the real `models` command once for every test binary
/// of this build (see [`sabir_e2e::shared_model`]).
pub fn model() -> &'static Path {
    static MODEL: OnceLock<PathBuf> = OnceLock::new();
    MODEL.get_or_init(|| sabir_e2e::shared_model("hs", 10, 20, 3))
}

/// Where a rig's monitor writes incident files.
pub fn incident_dir(prefix: &str) -> PathBuf {
    std::env::temp_dir().join(format!("{prefix}-incidents"))
}

/// The rigs of this file run one at a time: each is three processes, two of them in a lockstep
/// that runs flat out, and several at once on two cores starve each other's timing.
pub static ONE_RIG_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The three daemons of one test, under a prefix of their own.
pub struct Rig {
    pub prefix: String,
    pub config: PathBuf,
    /// The key file the monitor signs with and the controller verifies with.
    pub key: PathBuf,
    pub plant: Option<Daemon>,
    pub monitor: Option<Daemon>,
    pub _controller: Daemon,
    /// Last, so the processes stop before the next rig may start.
    _turn: std::sync::MutexGuard<'static, ()>,
}

impl Drop for Rig {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.config);
        let _ = std::fs::remove_file(&self.key);
        let _ = std::fs::remove_dir_all(incident_dir(&self.prefix));
    }
}

pub fn start(name: &str) -> Rig {
    start_with(name, 600, &[])
}

/// A rig whose delegator allows `heartbeat_ms` without a monitor heartbeat and whose controller
/// gets `controller_args` too.
pub fn start_with(name: &str, heartbeat_ms: u64, controller_args: &[&str]) -> Rig {
    start_configured(name, heartbeat_ms, controller_args, "")
}

/// Like [`start_with`], with `monitor_toml` added to the `[monitor]` section.
pub fn start_configured(
    name: &str,
    heartbeat_ms: u64,
    controller_args: &[&str],
    monitor_toml: &str,
) -> Rig {
    let model = model();
    let _ = calibrated_threshold();
    let turn = ONE_RIG_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let prefix = unique_prefix(name);
    let config = std::env::temp_dir().join(format!("{prefix}.toml"));
    let key = sabir_e2e::fresh_key(&prefix);
    // Several rigs share two cores in CI: timings that are tight at 2 kHz on a quiet machine
    // are relaxed, so load alone never looks like a dead peer; and prediction is off, as the
    // detection threshold has a margin, so that a test of one alarm sees that alarm; so are the
    // per-group CUSUMs, whose thresholds (calibrated on the test model's few held-out runs) have
    // none (a test's `monitor_toml` may set them back).
    let relaxed: String = [
        "stale-input-ms = 300",
        "overload-ms = 2000",
        "lookahead-prediction = false",
        "group-cusum = false",
    ]
    .iter()
    .filter(|line| !monitor_toml.contains(line.split(' ').next().unwrap()))
    .map(|line| format!("{line}\n"))
    .collect();
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {BUFFER}\n\
             [monitor]\n{relaxed}incident-dir = \"{}\"\nthreshold = {}\n\
             {monitor_toml}\n[controller.safety]\nheartbeat-timeout-ms = {heartbeat_ms}\n{}",
            incident_dir(&prefix).display(),
            calibrated_threshold() + TEST_THRESHOLD_MARGIN,
            sabir_e2e::security_toml(&key),
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap().to_owned();
    let monitor = Daemon::start(
        "monitor",
        &["run", "--config", &c, "--model", model.to_str().unwrap()],
    );
    let plant = Daemon::start("sim-plant", &["run", "--clock", "lockstep", "--config", &c]);
    let mut args = vec!["run", "--config", c.as_str()];
    args.extend_from_slice(controller_args);
    let controller = Daemon::start("controller", &args);
    let rig = Rig {
        _turn: turn,
        prefix,
        config,
        key,
        plant: Some(plant),
        monitor: Some(monitor),
        _controller: controller,
    };
    // Ready when the delegator sees the monitor's heartbeat.
    let started = Instant::now();
    loop {
        let out = ctl(&rig, &["status", "--timeout-ms", "500"]);
        if String::from_utf8_lossy(&out.stdout).contains("monitor alive") {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the rig never came up"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // A controller starts halted, holding what it measured, until an operator acknowledges.
    sabir_e2e::acknowledge_start(&rig.config);
    rig
}

pub fn ctl(rig: &Rig, args: &[&str]) -> std::process::Output {
    let mut all: Vec<&str> = args.to_vec();
    all.extend_from_slice(&["--config", rig.config.to_str().unwrap()]);
    Command::new(binary("controller"))
        .args(&all)
        .output()
        .unwrap()
}

pub fn alarms(
    rig: &Rig,
    node: &ipc::IpcNode,
) -> iceoryx2::port::subscriber::Subscriber<ipc::IpcService, Alarm, ()> {
    let settings = IpcSettings {
        subscriber_buffer: BUFFER,
        ..IpcSettings::default()
    };
    ipc::open_topic::<Alarm>(
        node,
        &ServicePrefix::new(&rig.prefix).unwrap(),
        Topic::Alarm,
        &settings,
    )
    .unwrap()
    .subscriber_builder()
    .create()
    .unwrap()
}

/// Polls `controller status` until it shows `pattern` or `timeout` passes; returns the line.
pub fn wait_status(rig: &Rig, pattern: &str, timeout: Duration) -> Option<String> {
    let started = Instant::now();
    while started.elapsed() < timeout {
        let out = ctl(rig, &["status", "--timeout-ms", "500"]);
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        if text.contains(pattern) {
            return Some(text);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// Waits (polling the delegator every millisecond) until the task is in `phase`.
pub fn reach_phase(probe: &ControlProbe, phase: MotionKind, what: &str) -> ControlReply {
    probe
        .wait_for(Duration::from_secs(60), |r| r.phase == phase as u32)
        .unwrap_or_else(|| panic!("{what}: {phase:?} never reached"))
}

/// `controller task insert` of the rigs' standard biopsy, whatever its outcome.
pub fn insert_output(rig: &Rig) -> std::process::Output {
    ctl(
        rig,
        &[
            "task", "insert", "--entry", "95", "1", "-1", "--yaw", "0.02", "--depth", "16",
        ],
    )
}

pub fn insert(rig: &Rig) {
    let out = insert_output(rig);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Asks the rig's plant for a fault (`sim-plant inject ARGS`); panics unless it is accepted.
pub fn inject(rig: &Rig, args: &[&str]) {
    let out = Command::new(binary("sim-plant"))
        .arg("inject")
        .args(args)
        .args(["--config", rig.config.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "sim-plant inject {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The first publication of an alarm of `kind` on `sub`, waiting up to `timeout`.
pub fn wait_alarm(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::IpcService, Alarm, ()>,
    kind: AlarmKind,
    timeout: Duration,
) -> Option<Alarm> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        while let Some(a) = sub.receive().unwrap() {
            if a.kind == kind as u32 {
                return Some(*a);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

/// The newest status the monitor published since the last call.
pub fn newest_status(
    status: &iceoryx2::port::subscriber::Subscriber<ipc::IpcService, MonitorStatus, ()>,
) -> Option<MonitorStatus> {
    let mut last = None;
    while let Some(s) = status.receive().unwrap() {
        last = Some(*s);
    }
    last
}

/// The first raised alarm on `sub`, waiting up to `timeout`.
pub fn first_raised(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::IpcService, Alarm, ()>,
    timeout: Duration,
) -> Option<Alarm> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        while let Some(a) = sub.receive().unwrap() {
            if a.state == AlarmState::Raised as u32 {
                return Some(*a);
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

/// The operator's part of the demo's fault on a console (local or remote) whose rig is in its
/// insertion: an encoder fault on the tilt motor, the alarm and the halt on the screen with the
/// motor named, the fault repaired at the plant and the monitor's clear seen, then the
/// operator's retract (`t`, `y`) accepted and run until the rig is idle. Once the monitor has
/// cleared the alarm that halted motion the delegator takes the retract (it refuses one while
/// that alarm is raised); the needle held in tissue is a state the model never learned, so a
/// new alarm may be raised while the robot is held, which blocks a resume but not the retract,
/// the way out of it.
pub fn console_fault_then_retract(console: &mut sabir_e2e::pty::Console, rig: &Rig) {
    inject(rig, &["--kind", "encoder", "--motor", "4"]);
    let halted = console.wait_for(
        &["HALTED", "Detection", "r resume · t retract · a abort"],
        Duration::from_secs(30),
        "the alarm and the halt",
    );
    assert!(
        halted.contains("on motor tilt"),
        "the selected alarm names the faulted motor:\n{halted}"
    );
    inject(rig, &["--kind", "clear"]);
    console.wait_for(
        &["cleared"],
        Duration::from_secs(30),
        "the monitor clears the alarm",
    );
    console.keys("t");
    console.wait_for(
        &["retract to the ready point?"],
        Duration::from_secs(5),
        "the retract confirmation",
    );
    console.keys("y");
    console.wait_for(
        &["retract to the ready point: accepted"],
        Duration::from_secs(10),
        "the delegator's answer",
    );
    console.wait_for(&["state idle"], Duration::from_secs(60), "the retract ends");
}
