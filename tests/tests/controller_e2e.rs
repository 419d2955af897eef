//! `sim-plant` and `controller` as separate processes over iceoryx2 in lockstep: an insert task
//! submitted with `controller task insert` completes within accuracy and the software samples
//! carry the documented variables; an alarm published mid-insertion halts motion within one tick
//! and the halt reason is reported; without the monitor's heartbeat, motion is refused. In real
//! time, a controller stopped for a while steps every tick it missed when it resumes.

use std::process::Command;
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use sabir_e2e::{Daemon, binary, unique_prefix};
use sabir_protocol::ipc::{self, IpcNode, IpcService, IpcSettings};
use sabir_protocol::schema::{self, intermediate as im};
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::*;

/// Queue depth for these tests: the test drains topics every millisecond while lockstep runs at
/// tens of kilohertz, so every process of the rig uses deep queues (a config file they share).
const BUFFER: usize = 4096;

struct Rig {
    prefix: String,
    config: std::path::PathBuf,
    /// The key the controller verifies the monitor's streams with (tests that play the
    /// monitor sign with it).
    key: std::path::PathBuf,
    _plant: Daemon,
    _controller: Daemon,
}

impl Drop for Rig {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.config);
        let _ = std::fs::remove_file(&self.key);
    }
}

fn settings() -> IpcSettings {
    IpcSettings {
        subscriber_buffer: BUFFER,
        ..IpcSettings::default()
    }
}

fn start(name: &str, controller_args: &[&str]) -> Rig {
    start_clocked(name, "lockstep", controller_args)
}

/// A rig whose plant runs on `clock` (`lockstep` or `realtime`).
fn start_clocked(name: &str, clock: &str, controller_args: &[&str]) -> Rig {
    let prefix = unique_prefix(name);
    let config = std::env::temp_dir().join(format!("{prefix}.toml"));
    let key = sabir_e2e::fresh_key(&prefix);
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{prefix}\"\nsubscriber-buffer = {BUFFER}\n{}",
            sabir_e2e::security_toml(&key)
        ),
    )
    .unwrap();
    let c = config.to_str().unwrap();
    let plant = Daemon::start("sim-plant", &["run", "--clock", clock, "--config", c]);
    let mut args = vec!["run", "--config", c];
    args.extend_from_slice(controller_args);
    let controller = Daemon::start("controller", &args);
    Rig {
        prefix,
        config,
        key,
        _plant: plant,
        _controller: controller,
    }
}

fn controller_cmd(rig: &Rig, args: &[&str]) -> std::process::Output {
    let mut all: Vec<&str> = args.to_vec();
    all.extend_from_slice(&["--config", rig.config.to_str().unwrap()]);
    Command::new(binary("controller"))
        .args(&all)
        .output()
        .unwrap()
}

/// Submits the reference insert task (entry (95, 0, 0) mm, depth 16 mm); it must be accepted.
fn submit_insert(rig: &Rig) {
    let out = controller_cmd(
        rig,
        &["task", "insert", "--entry", "95", "0", "0", "--depth", "16"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Waits until `controller status` answers (the controller's ports are open), then
/// acknowledges its start-up halt as an operator does.
fn wait_ready(rig: &Rig) {
    let started = Instant::now();
    loop {
        let out = controller_cmd(rig, &["status", "--timeout-ms", "500"]);
        if out.status.success() {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "controller never answered"
        );
    }
    sabir_e2e::acknowledge_start(&rig.config);
}

fn subscriber<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    node: &IpcNode,
    prefix: &str,
    topic: Topic,
) -> Subscriber<IpcService, T, ()> {
    ipc::open_topic::<T>(
        node,
        &ServicePrefix::new(prefix).unwrap(),
        topic,
        &settings(),
    )
    .unwrap()
    .subscriber_builder()
    .buffer_size(BUFFER)
    .create()
    .unwrap()
}

#[test]
fn an_insert_task_completes_within_accuracy_and_publishes_the_documented_variables() {
    let rig = start("insert", &["--no-deadman"]);
    wait_ready(&rig);
    let node = ipc::create_node("e2e-insert").unwrap();
    let software = subscriber::<SoftwareSample>(&node, &rig.prefix, Topic::Software);
    let truth = subscriber::<PlantTruth>(&node, &rig.prefix, Topic::Truth);
    let plans = subscriber::<PlannedMotion>(&node, &rig.prefix, Topic::Plan);
    // Submit and follow in a child process (it prints progress), while this test drains topics.
    let mut task = Command::new(binary("controller"))
        .args([
            "task", "insert", "--entry", "95", "1", "-1", "--yaw", "0.02", "--pitch", "-0.03",
        ])
        .args([
            "--depth",
            "16",
            "--wait",
            "--config",
            rig.config.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let depth = 16.0;
    let d = [
        0.02f64.cos() * (-0.03f64).cos(),
        0.02f64.sin() * (-0.03f64).cos(),
        0.03f64.sin(),
    ];
    let target = [95.0 + depth * d[0], 1.0 + depth * d[1], -1.0 + depth * d[2]];
    let mut phases_seen = std::collections::BTreeSet::new();
    let mut hold_errors = Vec::new();
    let mut last_phase = 0.0;
    let mut plan_kinds = Vec::new();
    let mut samples = 0u64;
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        while let Some(s) = software.receive().unwrap() {
            samples += 1;
            let v = &s.values;
            last_phase = v[schema::SW_PHASE];
            phases_seen.insert(last_phase as u32);
            if last_phase as u32 == MotionKind::Insert as u32 {
                assert_eq!(v[schema::SW_ACTION], 1.0, "action: insert");
                assert!((v[schema::SW_INSERT_DISTANCE] - (15.0 + depth)).abs() < 1e-9);
                assert!(v[schema::SW_INSERTION_POSE] == 95.0);
            }
        }
        while let Some(t) = truth.receive().unwrap() {
            if last_phase as u32 == MotionKind::Hold as u32 {
                let e: f64 = (0..3)
                    .map(|i| (t.tip_position[i] - target[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                hold_errors.push(e);
            }
        }
        while let Some(p) = plans.receive().unwrap() {
            plan_kinds.push(p.motion_kind);
        }
        if let Some(status) = task.try_wait().unwrap() {
            assert!(
                status.success(),
                "controller task insert --wait failed: {status}"
            );
            break;
        }
        assert!(Instant::now() < deadline, "the task did not finish");
        std::thread::sleep(Duration::from_millis(2));
    }
    let out = task.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("task 1 done"), "{text}");
    assert!(samples > 1000, "software samples arrived: {samples}");
    for kind in [
        MotionKind::Ready,
        MotionKind::Approach,
        MotionKind::Insert,
        MotionKind::Hold,
        MotionKind::Retract,
    ] {
        assert!(
            phases_seen.contains(&(kind as u32)),
            "phase {kind:?} seen in software samples: {phases_seen:?}"
        );
    }
    assert!(
        plan_kinds.contains(&(MotionKind::Insert as u32)),
        "{plan_kinds:?}"
    );
    assert!(!hold_errors.is_empty(), "truth during the hold");
    let settled = hold_errors[hold_errors.len() * 3 / 4..]
        .iter()
        .copied()
        .fold(0.0, f64::max);
    assert!(
        settled < 0.25,
        "tip error in the last quarter of the hold: {settled} mm"
    );
    assert_eq!(
        schema::state_schema().len(),
        schema::HARDWARE_LEN + SOFTWARE_SAMPLE_LEN
    );
}

#[test]
fn an_alarm_mid_insertion_halts_motion_within_one_tick_and_the_reason_is_reported() {
    let rig = start("halt", &["--no-deadman"]);
    wait_ready(&rig);
    let node = ipc::create_node("e2e-halt").unwrap();
    let prefix = ServicePrefix::new(&rig.prefix).unwrap();
    let alarms = ipc::open_topic::<Alarm>(&node, &prefix, Topic::Alarm, &settings())
        .unwrap()
        .publisher_builder()
        .create()
        .unwrap();
    let software = subscriber::<SoftwareSample>(&node, &rig.prefix, Topic::Software);
    submit_insert(&rig);
    // Wait for the insertion, then raise a critical alarm.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let mut inserting = false;
        while let Some(s) = software.receive().unwrap() {
            inserting = s.values[schema::SW_PHASE] as u32 == MotionKind::Insert as u32
                && s.values[schema::SW_INTERMEDIATE + im::PROGRESS] > 0.2;
        }
        if inserting {
            break;
        }
        assert!(Instant::now() < deadline, "never reached the insertion");
        std::thread::sleep(Duration::from_millis(1));
    }
    // This test is the rig's only alarm publisher: it plays the monitor, signing with the key.
    let key = sabir_protocol::auth::StreamKey::load(&rig.key).unwrap();
    let unsigned_alarm = |state: AlarmState, sequence: u64| Alarm {
        header: MessageHeader::new(PayloadKind::Alarm, 0, 0, monotonic_ns()),
        alarm_id: 4242,
        onset_tick: 0,
        kind: AlarmKind::Detection as u32,
        severity: Severity::Critical as u32,
        state: state as u32,
        horizon_ticks: 0,
        score: 99.0,
        threshold: 10.0,
        lead_time_s: f64::NAN,
        contributor_index: [0; ALARM_CONTRIBUTORS],
        contributor_count: 0,
        predicted_deviation_mm: f32::NAN,
        contributor_nll: [0.0; ALARM_CONTRIBUTORS],
        cause: 0,
        reserved: 0,
        sequence,
        boot_nonce: 99,
        mac: [0; sabir_protocol::auth::MAC_LEN],
    };
    let alarm = |state: AlarmState, sequence: u64| {
        let mut a = unsigned_alarm(state, sequence);
        key.sign(&mut a);
        a
    };
    // An unsigned alarm is not believed: nothing halts.
    alarms
        .send_copy(unsigned_alarm(AlarmState::Raised, 1))
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let status = controller_cmd(&rig, &["status"]);
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(
        text.contains("state running"),
        "an unsigned alarm halted: {text}"
    );
    // Built and signed first; the clock is read once the send has returned, when the alarm is
    // certainly in the controller's queue (read before it, a preemption of this test between the
    // clock and the send would count ticks computed before the alarm existed).
    let raised = alarm(AlarmState::Raised, 1);
    alarms.send_copy(raised).unwrap();
    let sent_ns = monotonic_ns();
    // The first tick the controller published after the alarm was sent, and what followed. That
    // tick may have read its alarms just before the send (it is stamped when it is published);
    // the one after it read them after the send, so the halt shows by then.
    let mut after: Vec<SoftwareSample> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while after.len() < 400 {
        while let Some(s) = software.receive().unwrap() {
            if s.header.mono_ns > sent_ns {
                after.push(*s);
            }
        }
        assert!(Instant::now() < deadline, "software samples stopped");
        std::thread::sleep(Duration::from_millis(1));
    }
    let status = controller_cmd(&rig, &["status"]);
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(
        text.contains("HALTED") && text.contains("alarm #4242") && text.contains("Detection"),
        "{text}"
    );
    // Counted in published ticks, not tick numbers: under load the plant can miss a period or
    // the controller lose a hardware sample, and the tick after 5208 is then 5210.
    let first = after[0].header.tick;
    let halted_index = after
        .iter()
        .position(|s| s.values[schema::SW_PHASE] == 0.0)
        .expect("motion stopped");
    let halted_at = after[halted_index].header.tick;
    println!(
        "alarm sent; first controller tick after it {first}, halted at tick {halted_at} \
         (controller tick {} after the send)",
        halted_index + 1
    );
    assert!(
        halted_index <= 1,
        "halted at {halted_at}, {halted_index} controller ticks after {first}"
    );
    let r = schema::SW_INTERMEDIATE + im::JOINT_REFERENCE;
    let frozen = &after
        .iter()
        .find(|s| s.header.tick == halted_at)
        .unwrap()
        .values[r..r + 5];
    for s in after.iter().filter(|s| s.header.tick >= halted_at) {
        assert_eq!(
            &s.values[r..r + 5],
            frozen,
            "joint references frozen after the halt"
        );
    }
    // Latched: a new task is refused until acknowledged.
    let out = controller_cmd(&rig, &["task", "home"]);
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::Refused.code())
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("acknowledge"));
    // While the alarm is raised the cause is still there: resume and retract are refused,
    // saying so.
    for decision in ["--resume", "--retract"] {
        let out = controller_cmd(&rig, &["ack", decision]);
        assert_eq!(
            out.status.code(),
            Some(sabir_protocol::exit::Exit::Refused.code()),
            "{decision} during a raised alarm"
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("alarm #4242 is still raised"), "{err}");
    }
    // Once the monitor clears it, the task resumes.
    alarms.send_copy(alarm(AlarmState::Cleared, 2)).unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let out = controller_cmd(&rig, &["ack", "--resume"]);
        if out.status.success() {
            break;
        }
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("still raised") && Instant::now() < deadline,
            "resume after the clear: {err}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = controller_cmd(&rig, &["status"]);
    let text = String::from_utf8_lossy(&status.stdout);
    assert!(text.contains("state running"), "resumed: {text}");
}

#[test]
fn without_the_monitors_heartbeat_motion_and_fault_injection_are_refused() {
    let rig = start("deadman", &[]);
    wait_ready(&rig);
    assert_refused(
        &rig,
        &["task", "insert", "--entry", "95", "0", "0", "--depth", "16"],
        "no heartbeat from the monitor",
    );
    let status = controller_cmd(&rig, &["status"]);
    assert!(String::from_utf8_lossy(&status.stdout).contains("NOT VOUCHING"));
    // Fault injection is off unless the rig's configuration allows it.
    assert_refused(
        &rig,
        &["inject-sweep", "--into", "approach"],
        "fault injection is off",
    );
}

/// Runs `controller ARGS` on the rig: it must be refused (exit 7) with `words` in its reason.
fn assert_refused(rig: &Rig, args: &[&str], words: &str) {
    let out = controller_cmd(rig, args);
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::Refused.code()),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(words), "{args:?}: {err}");
}

#[test]
fn a_controller_stopped_in_real_time_publishes_every_tick_it_missed_when_it_resumes() {
    let rig = start_clocked("catch-up", "realtime", &["--no-deadman"]);
    wait_ready(&rig);
    let node = ipc::create_node("e2e-catch-up").unwrap();
    let software = subscriber::<SoftwareSample>(&node, &rig.prefix, Topic::Software);
    // (tick, arrival ns) of every software sample.
    let mut arrivals: Vec<(u64, u64)> = Vec::new();
    let mut collect = |how_long: Duration| {
        let until = Instant::now() + how_long;
        while Instant::now() < until {
            while let Some(s) = software.receive().unwrap() {
                arrivals.push((s.header.tick, monotonic_ns()));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    collect(Duration::from_millis(300));
    // Stopped for 40 ms (80 plant ticks): longer than any scheduling hiccup, shorter than the
    // queues (4096) and the catch-up limit (256 ticks).
    rig._controller.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(40));
    rig._controller.signal(libc::SIGCONT);
    collect(Duration::from_millis(500));
    assert!(arrivals.len() > 500, "samples arrived: {}", arrivals.len());
    for pair in arrivals.windows(2) {
        assert_eq!(
            pair[1].0,
            pair[0].0 + 1,
            "software ticks are consecutive: {} then {}",
            pair[0].0,
            pair[1].0
        );
    }
    // The stop was real: one long pause in arrivals, then the missed ticks in a burst.
    let longest_pause_ms = arrivals
        .windows(2)
        .map(|p| (p[1].1 - p[0].1) as f64 * 1e-6)
        .fold(0.0, f64::max);
    assert!(
        longest_pause_ms >= 30.0,
        "the controller was stopped (longest pause {longest_pause_ms:.1} ms)"
    );
}

#[test]
fn an_operator_stop_halts_the_task_latched_until_the_operator_resumes_it() {
    let rig = start("stop", &["--no-deadman"]);
    wait_ready(&rig);
    submit_insert(&rig);
    let status =
        |rig: &Rig| String::from_utf8_lossy(&controller_cmd(rig, &["status"]).stdout).into_owned();
    let deadline = Instant::now() + Duration::from_secs(30);
    while !status(&rig).contains("Approach") {
        assert!(Instant::now() < deadline, "the task never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = controller_cmd(&rig, &["stop"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("stopped"), "{text}");
    let halted = status(&rig);
    assert!(
        halted.contains("HALTED") && halted.contains("an operator's stop"),
        "{halted}"
    );
    // Latched: the reference holds still, and a second stop keeps the first reason.
    std::thread::sleep(Duration::from_millis(200));
    let later = status(&rig);
    let tip_ref = |s: &str| s.split("tip ref").nth(1).map(str::to_owned);
    assert_eq!(tip_ref(&halted), tip_ref(&later), "{halted}\n{later}");
    let again = controller_cmd(&rig, &["stop"]);
    assert!(String::from_utf8_lossy(&again.stdout).contains("already halted"));
    // No alarm is raised, so resume is accepted and the task runs on to its end.
    let out = controller_cmd(&rig, &["ack", "--resume"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("Resume"), "{text}");
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let s = status(&rig);
        if s.contains("tasks done 1") && s.contains("state idle") {
            break;
        }
        assert!(!s.contains("HALTED"), "{s}");
        assert!(
            Instant::now() < deadline,
            "the resumed task never finished: {s}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Asserts that the rig's controller is halted with reason `code` and a message that says
/// `words`.
fn assert_halted(rig: &Rig, code: u32, words: &str) {
    let probe = sabir_e2e::ControlProbe::connect(&rig.prefix);
    let status = probe.status().expect("the controller answers");
    assert_eq!(
        (status.state, status.halt_reason),
        (2, code),
        "halted, reason {code}: {}",
        status.message()
    );
    assert!(status.message().contains(words), "{}", status.message());
}

/// The restart that once pulled a needle out of the tissue: mid-insertion, with the needle at
/// least 5 mm in, the controller is SIGKILLed and started again 0.5 s later (what
/// `Restart=on-failure` with `RestartSec=500ms` does). Judged by the plant's ground truth: the
/// tip moves at most 0.1 mm in the 5 s after the restart (and at most 0.2 mm while no
/// controller ran, most of it the insertion going on for the command watchdog's 10 ms); the
/// new controller is
/// halted with reason "restarted" and refuses a task; an operator's `ack --retract` then pulls
/// the needle out along its own axis (never sideways).
#[test]
fn a_controller_restarted_mid_insertion_holds_the_needle_until_an_operator_acknowledges() {
    let mut rig = start_clocked("restart", "realtime", &["--no-deadman"]);
    wait_ready(&rig);
    let truth = sabir_e2e::truth::TruthWatch::connect(&rig.prefix, &settings());
    submit_insert(&rig);
    let inside = truth
        .wait_for(Duration::from_secs(30), |t| t.inserted_length[0] >= 5.0)
        .expect("the needle reaches 5 mm into the tissue");
    rig._controller.signal(libc::SIGKILL);
    let _ = rig._controller.child.wait();
    let at_kill = truth.latest().unwrap_or(inside);
    // While no controller runs: the plant holds the last voltages for its command watchdog
    // (10 ms, open loop, so the insertion goes on and speeds up a little), then switches the
    // amplifiers off and the brakes on.
    let (dead_move, before_restart) =
        truth.largest_move(at_kill.tip_position, Duration::from_millis(500));
    let at_restart = before_restart.expect("the plant publishes its truth");
    let c = rig.config.to_str().unwrap().to_owned();
    rig._controller = Daemon::start("controller", &["run", "--no-deadman", "--config", &c]);
    let (after_move, last) = truth.largest_move(at_restart.tip_position, Duration::from_secs(5));
    let last = last.expect("the plant publishes its truth");
    println!(
        "the tip moved {dead_move:.4} mm from the kill while no controller ran, then \
         {after_move:.4} mm in the 5 s after the restart"
    );
    assert!(
        after_move <= 0.1,
        "the tip moved {after_move:.3} mm in the 5 s after the restart (at most 0.1 mm)"
    );
    // Most of it is the insertion going on for the watchdog's 10 ms, forward along the axis.
    assert!(
        dead_move <= 0.2,
        "the tip moved {dead_move:.3} mm while no controller ran"
    );
    assert!(
        last.inserted_length[0] >= 4.9,
        "the needle is still in: {:.2} mm",
        last.inserted_length[0]
    );
    assert_halted(&rig, 5, "restarted");
    let refused = controller_cmd(&rig, &["task", "home"]);
    assert_eq!(
        refused.status.code(),
        Some(sabir_protocol::exit::Exit::Refused.code()),
        "a task before the acknowledgement is refused: {}",
        String::from_utf8_lossy(&refused.stdout)
    );
    // The retract pulls the needle out along its own axis: the tip stays on the line it was
    // on (the axis through the tip at the kill).
    let axis = at_kill.needle_axis;
    let out = controller_cmd(&rig, &["ack", "--retract"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("moving to tip ("),
        "the reply shows where: {text}"
    );
    let mut off_axis = 0.0f64;
    let outside = truth.wait_for(Duration::from_secs(30), |t| {
        let d: [f64; 3] = std::array::from_fn(|i| t.tip_position[i] - at_kill.tip_position[i]);
        let along: f64 = (0..3).map(|i| d[i] * axis[i]).sum();
        let across = (d.iter().map(|x| x * x).sum::<f64>() - along * along)
            .max(0.0)
            .sqrt();
        off_axis = off_axis.max(across);
        t.inserted_length[0] == 0.0
    });
    assert!(
        outside.is_some(),
        "the retract takes the needle out of the tissue"
    );
    assert!(
        off_axis <= 0.5,
        "the retract pulls along the needle's axis: {off_axis:.3} mm off it"
    );
}

/// A controller stopped for 200 ms mid-insertion (SIGSTOP, then SIGCONT): the drives' watchdog
/// switched the amplifiers off and the brakes on meanwhile, so when it runs again it halts
/// (reason 7, stalled) before its references, which ran on, can pull the needle after them. The
/// tip moves at most 0.1 mm from where it stood when the controller ran again.
#[test]
fn a_controller_stalled_past_the_watchdog_halts_and_holds_where_the_robot_stopped() {
    let rig = start_clocked("stall", "realtime", &["--no-deadman"]);
    wait_ready(&rig);
    let truth = sabir_e2e::truth::TruthWatch::connect(&rig.prefix, &settings());
    submit_insert(&rig);
    truth
        .wait_for(Duration::from_secs(30), |t| t.inserted_length[0] >= 5.0)
        .expect("the needle reaches 5 mm into the tissue");
    rig._controller.signal(libc::SIGSTOP);
    let (_, stopped) = truth.largest_move([0.0; 3], Duration::from_millis(200));
    let at_resume = stopped.expect("the plant publishes its truth");
    rig._controller.signal(libc::SIGCONT);
    let (after, _) = truth.largest_move(at_resume.tip_position, Duration::from_secs(2));
    println!("the tip moved {after:.4} mm in the 2 s after the controller ran again");
    assert_halted(&rig, 7, "did not run for");
    assert!(after <= 0.1, "the tip moved {after:.3} mm after the stall");
}
