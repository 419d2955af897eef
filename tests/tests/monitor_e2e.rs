//! The three binaries as separate processes over iceoryx2 (plant in lockstep): a normal insert
//! task raises no alarm; an encoder failure gives a detection alarm and the delegator halts; a
//! plant killed with SIGKILL gives a stale-input alarm and a halt; a killed monitor makes the
//! delegator halt through the dead-man; corrupt samples are alarmed and never become the clock.

mod common;

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;
use sabir_e2e::{ControlProbe, Daemon, binary};
use sabir_protocol::ipc;
use sabir_protocol::*;

#[test]
fn a_normal_insert_task_raises_no_alarm() {
    let rig = start("normal");
    let node = ipc::create_node("e2e-normal").unwrap();
    let sub = alarms(&rig, &node);
    insert(&rig);
    let done = wait_status(&rig, "tasks done 1", Duration::from_secs(120));
    let mut raised = Vec::new();
    while let Some(a) = sub.receive().unwrap() {
        raised.push(*a);
    }
    assert!(raised.is_empty(), "alarms on a normal task: {raised:?}");
    assert!(done.is_some(), "the task completed");
}

#[test]
fn an_encoder_failure_gives_a_detection_alarm_and_the_delegator_halts() {
    let rig = start("encoder");
    let node = ipc::create_node("e2e-encoder").unwrap();
    let sub = alarms(&rig, &node);
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    let out = Command::new(binary("sim-plant"))
        .args([
            "inject",
            "--kind",
            "encoder",
            "--motor",
            "4",
            "--config",
            rig.config.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let onset: u64 = String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .last()
        .unwrap()
        .parse()
        .unwrap();
    let status =
        wait_status(&rig, "HALTED", Duration::from_secs(30)).expect("the delegator halted");
    let mut first = None;
    while let Some(a) = sub.receive().unwrap() {
        if first.is_none() && a.state == AlarmState::Raised as u32 {
            first = Some(*a);
        }
    }
    let a = first.expect("an alarm was raised");
    assert_eq!(a.kind, AlarmKind::Detection as u32);
    assert!(a.header.tick >= onset, "no alarm before the fault");
    assert!(status.contains("Detection"), "{status}");
    let halt: u64 = status
        .split("halted at tick ")
        .nth(1)
        .and_then(|s| s.split(':').next())
        .unwrap()
        .parse()
        .unwrap();
    // In lockstep the plant and controller run tens of times faster than real time while the
    // monitor and the alarm path run on the wall clock, so tick latencies here are inflated by
    // that factor; the realtime demo measures the deployed figures (alarm to halt: 1 tick).
    println!(
        "encoder failure (lockstep): onset tick {onset}, alarm tick {} (+{} ticks), halt tick {halt} (+{} ticks)",
        a.header.tick,
        a.header.tick - onset,
        halt - a.header.tick
    );
    assert!(halt >= a.header.tick, "no halt before the alarm");
    assert!(
        a.header.tick - onset < 2000,
        "detected within a second of simulated time"
    );
    // The flight recorder wrote a complete, readable incident file around the alarm.
    let dir = incident_dir(&rig.prefix);
    let deadline = Instant::now() + Duration::from_secs(20);
    let file = loop {
        let found = std::fs::read_dir(&dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .find(|p| p.extension().is_some_and(|x| x == "mcap"));
        if let Some(f) = found {
            break f;
        }
        assert!(
            Instant::now() < deadline,
            "no incident file in {}",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let rec = models::recording::read(&file).expect("the incident file reads");
    assert_eq!(rec.schema.len(), schema::STATE_LEN);
    assert!(
        rec.ticks.first().unwrap() < &a.header.tick && rec.ticks.last().unwrap() > &a.header.tick
    );
    assert_eq!(rec.nll.len(), rec.ticks.len());
    assert!(
        rec.events
            .iter()
            .any(|e| e["kind"] == "Detection" && e["alarm_id"] == a.alarm_id)
    );
    // The same alarm as a foxglove.Log line, for a viewer's Log panel: an error, as it is
    // critical.
    assert!(
        rec.logs.iter().any(|l| l["level"] == 4
            && l["name"] == "sabir.monitor"
            && l["message"].as_str().is_some_and(
                |m| m.contains(&format!("ALARM #{} Raised Critical Detection", a.alarm_id))
            )),
        "{:?}",
        rec.logs
    );
    let md = &rec.metadata["incident"];
    assert!(md["model"].contains(".dbn") && md["config"].contains("[monitor]"));
    println!(
        "incident file {} with {} ticks",
        file.display(),
        rec.ticks.len()
    );
}

#[test]
fn a_plant_killed_with_sigkill_gives_a_stale_input_alarm_and_a_halt() {
    let mut rig = start("stale");
    let node = ipc::create_node("e2e-stale").unwrap();
    let sub = alarms(&rig, &node);
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Approach, "moving");
    let plant = rig.plant.take().unwrap();
    plant.signal(libc::SIGKILL);
    drop(plant);
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut stale = None;
    while stale.is_none() && Instant::now() < deadline {
        while let Some(a) = sub.receive().unwrap() {
            if a.kind == AlarmKind::StaleInput as u32 && a.state == AlarmState::Raised as u32 {
                stale = Some(*a);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(stale.is_some(), "stale-input alarm");
    // The delegator sees a degraded heartbeat: the dead-man halts the motion under way.
    let status = wait_status(&rig, "HALTED", Duration::from_secs(10)).expect("halted");
    assert!(
        status.contains("NOT VOUCHING")
            || status.contains("dead-man")
            || status.contains("StaleInput"),
        "{status}"
    );
}

#[test]
fn a_killed_monitor_makes_the_delegator_halt_through_the_dead_man() {
    // A short dead-man window: in lockstep a whole task takes well under a second of wall time.
    let mut rig = start_with("deadman", 100, &[]);
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Approach, "moving");
    let monitor = rig.monitor.take().unwrap();
    monitor.signal(libc::SIGKILL);
    drop(monitor);
    let status = wait_status(&rig, "HALTED", Duration::from_secs(10)).expect("halted");
    assert!(status.contains("dead-man"), "{status}");
    // And a new task is refused while the monitor is gone.
    let out = ctl(&rig, &["ack", "--resume"]);
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::Refused.code()),
        "resume refused without a monitor"
    );
}

#[test]
fn nan_samples_on_the_topic_give_an_invalid_sample_alarm_and_the_monitor_keeps_running() {
    let rig = start("nan");
    let node = ipc::create_node("e2e-nan").unwrap();
    let sub = alarms(&rig, &node);
    let status = sabir_e2e::subscribe::<MonitorStatus>(&node, &rig.prefix, Topic::Status);
    // The robot's interface publishes one sample with NaN in a joint position (the plant's
    // corrupt-sample fault: what a broken driver sends).
    inject(
        &rig,
        &[
            "--kind",
            "corrupt-sample",
            "--corruption",
            "nan",
            "--motor",
            "2",
        ],
    );
    let invalid = wait_alarm(&sub, AlarmKind::InvalidSample, Duration::from_secs(10));
    assert!(invalid.is_some(), "invalid-sample alarm");
    // The monitor keeps scoring: its status counts go on rising and count the refused sample.
    std::thread::sleep(Duration::from_millis(200));
    let a = newest_status(&status).expect("status");
    std::thread::sleep(Duration::from_millis(300));
    let b = newest_status(&status).expect("status");
    assert!(b.samples_seen > a.samples_seen, "still scoring");
    assert!(b.invalid_samples >= 1);
    // A sample of another protocol version: the model does not describe it, a critical
    // model-mismatch alarm (the monitor cannot vouch for data it cannot read).
    inject(
        &rig,
        &[
            "--kind",
            "corrupt-sample",
            "--corruption",
            "foreign-version",
        ],
    );
    let mismatch = wait_alarm(&sub, AlarmKind::ModelMismatch, Duration::from_secs(10))
        .expect("model-mismatch alarm");
    assert_eq!(mismatch.severity, sabir_protocol::Severity::Critical as u32);
    assert_eq!(mismatch.score, 1.0, "one foreign sample counted");
    let mut rig = rig;
    assert!(rig.monitor.as_mut().unwrap().is_running());
}

#[test]
fn a_restarted_monitor_rejoins_without_restarting_the_others() {
    let mut rig = start("rejoin");
    let monitor = rig.monitor.take().unwrap();
    monitor.signal(libc::SIGKILL);
    drop(monitor);
    wait_status(&rig, "NOT VOUCHING", Duration::from_secs(10)).expect("the delegator noticed");
    let c = rig.config.to_str().unwrap().to_owned();
    rig.monitor = Some(Daemon::start(
        "monitor",
        &["run", "--config", &c, "--model", model().to_str().unwrap()],
    ));
    // The new monitor is another publisher: the delegator does not trust it on its own.
    wait_status(&rig, "a new monitor publishes", Duration::from_secs(20))
        .expect("the delegator sees the new monitor and waits for an operator");
    let out = insert_output(&rig);
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::Refused.code()),
        "no motion before the operator accepts the new monitor"
    );
    let out = ctl(&rig, &["ack", "--accept-monitor"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    wait_status(&rig, "monitor alive", Duration::from_secs(20)).expect("heartbeat back");
    assert!(rig.plant.as_mut().unwrap().is_running());
    // Motion is allowed again with the new monitor: a task is accepted and runs.
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    let done = probe.wait_for(Duration::from_secs(120), |r| {
        r.completed_tasks == 1 || r.state == 2
    });
    let r = done.expect("the task ended");
    assert_eq!(
        r.state,
        0,
        "completed with the new monitor, not halted: {}",
        r.message()
    );
}

/// `controller inject-sweep ARGS` on the rig, arming a sweep for a phase; panics unless armed.
fn arm_sweep(rig: &Rig, args: &[&str]) {
    let mut all = vec!["inject-sweep"];
    all.extend_from_slice(args);
    let out = ctl(rig, &all);
    let reply = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && reply.contains("armed"),
        "{reply}{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The default bump sweep (a corrupted approach waypoint), armed before the task for 60 % of the
/// way through its approach: it lands there however long the request takes (in lockstep the
/// plant runs several times faster than real time, so a sweep injected "now" once the approach
/// is seen can land late). The bump pushes the needle into the tissue before insertion; the
/// one-step models barely see a bump mid-approach (docs/results.md, `sweep-bump`), the contact
/// check does, and names needle and tissue.
#[test]
fn a_sweep_before_insertion_gives_a_detection_alarm_and_the_delegator_halts() {
    let rig = start_with("sweep", 600, &["--fault-allow-sweep"]);
    let node = ipc::create_node("e2e-sweep").unwrap();
    let sub = alarms(&rig, &node);
    let plans = sabir_e2e::subscribe::<PlannedMotion>(&node, &rig.prefix, Topic::Plan);
    arm_sweep(&rig, &["--into", "approach", "--at-progress", "0.6"]);
    insert(&rig);
    let period_s = sabir_config::load_or_default(None)
        .unwrap()
        .config
        .clock
        .period_ns as f64
        * 1e-9;
    let deadline = Instant::now() + Duration::from_secs(60);
    let approach = loop {
        if let Some(p) = std::iter::from_fn(|| plans.receive().unwrap().map(|p| *p))
            .find(|p| p.motion_kind == MotionKind::Approach as u32)
        {
            break p;
        }
        assert!(Instant::now() < deadline, "the approach never started");
        std::thread::sleep(Duration::from_millis(1));
    };
    // Where the controller places it: 60 % of the way through the approach's reference.
    let length = (approach.duration_s / period_s).round();
    let onset = approach.start_tick + (0.6 * length).round() as u64;
    let a = first_raised(&sub, Duration::from_secs(20)).expect("an alarm");
    assert_eq!(a.kind, AlarmKind::Detection as u32);
    assert_eq!(a.cause, Cause::NeedleTissue as u32, "{a:?}");
    assert!(
        a.header.tick + 20 >= onset,
        "not before the sweep (the Cartesian loop looks one outer period, 20 ticks, ahead)"
    );
    let probe = ControlProbe::connect(&rig.prefix);
    let halted = probe
        .wait_for(Duration::from_secs(10), |r| r.state == 2)
        .expect("the delegator halted");
    assert!(halted.phase == 0 && halted.halt_alarm_id == a.alarm_id);
    println!(
        "sweep (lockstep): approach ticks {}..{}, onset tick {onset}, alarm tick {} ({:+} ticks), halt tick {}",
        approach.start_tick,
        approach.start_tick + length as u64,
        a.header.tick,
        a.header.tick as i64 - onset as i64,
        halted.halt_tick
    );
}

/// The paper's sweep: a drift term in the Cartesian loop makes the tip stray from its planned
/// path during the approach, aimed to graze the surface 3 mm off the planned entry point as the
/// approach ends. The monitor's lookahead predictor foresees it, the delegator halts on the
/// prediction alarm, and the plant's ground truth shows the needle never touched the tissue.
#[test]
fn a_stray_before_insertion_is_predicted_and_the_needle_stops_before_it_grazes() {
    let rig = start_configured(
        "stray",
        600,
        &["--fault-allow-sweep"],
        "lookahead-prediction = true",
    );
    let node = ipc::create_node("e2e-stray").unwrap();
    let sub = alarms(&rig, &node);
    let plans = sabir_e2e::subscribe::<PlannedMotion>(&node, &rig.prefix, Topic::Plan);
    let truth = sabir_e2e::subscribe::<PlantTruth>(&node, &rig.prefix, Topic::Truth);
    let defaults = sabir_config::load_or_default(None).unwrap().config;
    let face = defaults.plant.tissue.outer.min[0];
    let period_s = defaults.clock.period_ns as f64 * 1e-9;
    // Closest approach to the surface plane, and any touch, over every truth sample.
    let mut closest = f64::INFINITY;
    let mut touched = false;
    let watch = |closest: &mut f64, touched: &mut bool| {
        while let Some(t) = truth.receive().unwrap() {
            *closest = closest.min(face - t.tip_position[0]);
            *touched |= t.punctured != 0
                || t.inserted_length.iter().any(|&l| l > 0.0)
                || t.contact_force.iter().any(|&f| f > 0.0);
        }
    };
    // As the lab stages it (the controller aims a drift without a duration at the approach's
    // end): 0.5 mm past the surface along the axis and 3 mm sideways by then. Armed before the
    // task for the approach's first tick, so it lands in the approach whatever the latency.
    arm_sweep(&rig, &["--drift", "--into", "approach"]);
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    let deadline = Instant::now() + Duration::from_secs(60);
    // The approach's plan: its start and duration say when the graze is due.
    let approach = loop {
        watch(&mut closest, &mut touched);
        if let Some(p) = std::iter::from_fn(|| plans.receive().unwrap().map(|p| *p))
            .find(|p| p.motion_kind == MotionKind::Approach as u32)
        {
            break p;
        }
        assert!(Instant::now() < deadline, "the approach never started");
        std::thread::sleep(Duration::from_millis(1));
    };
    let approach_end = approach.start_tick + (approach.duration_s / period_s) as u64;
    assert!(
        first_raised(&sub, Duration::from_millis(1)).is_none(),
        "no alarm before the stray"
    );
    let onset = approach.start_tick;
    let deadline = Instant::now() + Duration::from_secs(20);
    let a = loop {
        watch(&mut closest, &mut touched);
        if let Some(a) = first_raised(&sub, Duration::from_millis(1)) {
            break a;
        }
        assert!(Instant::now() < deadline, "no alarm");
    };
    assert_eq!(a.kind, AlarmKind::Prediction as u32, "{a:?}");
    assert!(a.header.tick >= onset, "not before the stray");
    assert!(a.horizon_ticks > 0 && a.lead_time_s > 0.0, "{a:?}");
    assert!(
        a.predicted_deviation_mm.is_finite() && a.predicted_deviation_mm > 0.0,
        "the alarm says how far off the plan the tip is predicted: {a:?}"
    );
    assert!(a.contributor_count > 0, "the alarm names what drives it");
    let halted = probe
        .wait_for(Duration::from_secs(10), |r| r.state == 2)
        .expect("the delegator halted");
    assert_eq!(halted.halt_alarm_id, a.alarm_id);
    // Two more seconds of simulated time: still no touch.
    let until = halted.halt_tick + 4000;
    let deadline = Instant::now() + Duration::from_secs(30);
    while probe.status().expect("status").ticks_seen < until {
        watch(&mut closest, &mut touched);
        assert!(Instant::now() < deadline, "the plant stopped");
        std::thread::sleep(Duration::from_millis(1));
    }
    watch(&mut closest, &mut touched);
    let names = sabir_protocol::schema::state_schema();
    let drivers: Vec<&str> = a.contributor_index[..a.contributor_count as usize]
        .iter()
        .map(|&i| names[i as usize].name.as_str())
        .collect();
    println!(
        "stray (lockstep): drift from tick {onset}, aimed at the approach end {approach_end}; prediction alarm at tick {} (+{} ticks; horizon {} ticks, driven by {drivers:?}), halt tick {}; closest tip-to-surface distance {closest:.2} mm",
        a.header.tick,
        a.header.tick - onset,
        a.horizon_ticks,
        halted.halt_tick
    );
    assert!(!touched, "the needle touched the tissue");
    assert!(
        halted.halt_tick < approach_end,
        "halted before the graze was due"
    );
    // The prediction alarm wrote its incident file, as every raised alarm does.
    let dir = incident_dir(&rig.prefix);
    let wanted = format!("incident-prediction-tick{}-", a.header.tick);
    let deadline = Instant::now() + Duration::from_secs(20);
    while !std::fs::read_dir(&dir).is_ok_and(|d| {
        d.flatten().any(|f| {
            let name = f.file_name().to_string_lossy().into_owned();
            name.starts_with(&wanted) && name.ends_with(".mcap")
        })
    }) {
        assert!(
            Instant::now() < deadline,
            "no incident file {wanted}*.mcap in {}",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn an_out_of_workspace_target_gives_a_detection_alarm_and_the_delegator_halts() {
    // The controller runs with its workspace check removed (the paper's software fault) and is
    // asked to move beyond the robot's kinematic reach.
    let rig = start_with("oow", 600, &["--fault-skip-workspace-check"]);
    let node = ipc::create_node("e2e-oow").unwrap();
    let sub = alarms(&rig, &node);
    let probe = ControlProbe::connect(&rig.prefix);
    let before = probe.status().expect("status").ticks_seen;
    let out = ctl(
        &rig,
        &["task", "move", "--pose", "165", "30", "10", "0", "0"],
    );
    assert!(
        out.status.success(),
        "the illegal target is accepted with the check removed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // First, at the task's first tick, the target outside the model's training envelope: a
    // warning (the default envelope severity) naming a task parameter and the bound it crossed.
    let outside = first_raised(&sub, Duration::from_secs(20)).expect("an alarm");
    assert_eq!(
        (outside.kind, outside.severity),
        (
            AlarmKind::OutsideEnvelope as u32,
            sabir_protocol::Severity::Warning as u32
        ),
        "{outside:?}"
    );
    let parameter = &sabir_protocol::schema::state_schema()[outside.contributor_index[0] as usize];
    assert_eq!(parameter.group, sabir_protocol::schema::Group::Parameter);
    assert!(outside.score > outside.threshold, "{outside:?}");
    // Then the detection, on which the delegator halts (a warning does not halt by default).
    let a = first_raised(&sub, Duration::from_secs(20)).expect("a detection");
    assert_eq!(a.kind, AlarmKind::Detection as u32, "{a:?}");
    let halted = probe
        .wait_for(Duration::from_secs(10), |r| r.state == 2)
        .expect("the delegator halted");
    assert_eq!(halted.halt_alarm_id, a.alarm_id);
    println!(
        "out-of-workspace (lockstep): task submitted near tick {before}; {} = {:.1} outside the training envelope (bound {:.1}) at tick {} (+{} ticks); detection alarm tick {} (+{} ticks), halt tick {}",
        parameter.name,
        outside.score,
        outside.threshold,
        outside.header.tick,
        outside.header.tick.saturating_sub(before),
        a.header.tick,
        a.header.tick.saturating_sub(before),
        halted.halt_tick
    );
}

#[test]
fn a_monitor_killed_while_writing_an_incident_leaves_no_corrupt_file_and_the_next_one_cleans_up() {
    // A long flight recorder makes the incident file big enough to kill the monitor mid-write.
    let mut rig = start_configured("midwrite", 600, &[], "recorder-seconds = 60.0");
    let node = ipc::create_node("e2e-midwrite").unwrap();
    let sub = alarms(&rig, &node);
    let probe = ControlProbe::connect(&rig.prefix);
    // Let the ring fill with some 25 s of simulated state (lockstep runs faster than real time).
    let filled = probe.wait_for(Duration::from_secs(120), |r| r.ticks_seen > 50_000);
    assert!(filled.is_some(), "the rig ran");
    let plant = rig.plant.take().unwrap();
    plant.signal(libc::SIGKILL);
    drop(plant);
    // The stale-input alarm writes the ring at once; kill the monitor while that file is written.
    let dir = incident_dir(&rig.prefix);
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut stale = false;
    while !stale && Instant::now() < deadline {
        while let Some(a) = sub.receive().unwrap() {
            stale |= a.kind == AlarmKind::StaleInput as u32;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(stale, "stale-input alarm");
    let files = |suffix: &str| -> Vec<PathBuf> {
        std::fs::read_dir(&dir)
            .map(|d| {
                d.flatten()
                    .map(|e| e.path())
                    .filter(|p| p.to_string_lossy().ends_with(suffix))
                    .collect()
            })
            .unwrap_or_default()
    };
    let deadline = Instant::now() + Duration::from_secs(5);
    while files(".partial").is_empty() && files(".mcap").is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(1));
    }
    let monitor = rig.monitor.take().unwrap();
    monitor.signal(libc::SIGKILL);
    drop(monitor);
    let partial = files(".partial");
    assert!(
        !partial.is_empty(),
        "the monitor was killed after the write finished, so this run proves nothing: {:?}",
        files(".mcap")
    );
    // Nothing under a final name is half a file: every .mcap reads whole.
    for f in files(".mcap") {
        models::recording::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
    // A new monitor removes the unfinished file and says so.
    let c = rig.config.to_str().unwrap().to_owned();
    let restarted = Daemon::start(
        "monitor",
        &["run", "--config", &c, "--model", model().to_str().unwrap()],
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while !files(".partial").is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(files(".partial").is_empty(), "the unfinished file is gone");
    println!(
        "killed mid-write: {} unfinished file(s) left, removed by the next monitor; {} complete file(s)",
        partial.len(),
        files(".mcap").len()
    );
    rig.monitor = Some(restarted);
}

#[test]
fn a_monitor_that_is_not_armed_stops_motion_like_a_missing_one() {
    // Overload is a warning (no halt of its own), but an overloaded monitor cannot vouch for the
    // robot: it disarms, and the delegator treats it like a missing heartbeat. The latch is kept
    // for the rest of the test (clear-after-ticks is large). The overload limit, 800 ms, is far
    // above what a loaded CI machine makes of normal scoring.
    let mut rig = start_configured(
        "unarmed",
        600,
        &[],
        "overload-ms = 800\nclear-after-ticks = 10000000",
    );
    let node = ipc::create_node("e2e-unarmed").unwrap();
    let heartbeats = sabir_e2e::subscribe::<Heartbeat>(&node, &rig.prefix, Topic::MonitorHeartbeat);
    let alarm_sub = alarms(&rig, &node);
    // The monitor pauses while samples queue for it; then the controller (and so the lockstep
    // plant) pauses too. When the monitor resumes, the newest sample it finds was published
    // 1.5 s ago: it is overloaded, it scores late. (The stopped controller's dead-man counts
    // only its awake time, so its own pause is not a missing heartbeat.)
    let monitor = rig.monitor.as_ref().unwrap();
    monitor.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(30));
    rig._controller.signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1500));
    monitor.signal(libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(50));
    rig._controller.signal(libc::SIGCONT);
    let started = Instant::now();
    let mut unarmed = None;
    while unarmed.is_none() && started.elapsed() < Duration::from_secs(10) {
        while let Some(hb) = heartbeats.receive().unwrap() {
            if hb.armed == 0 {
                unarmed = Some(*hb);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let hb = unarmed.expect("the monitor's heartbeat says it is not armed");
    assert_eq!(hb.health, Health::Degraded as u32);
    assert!(!hb.vouches());
    let mut overload = false;
    while let Some(a) = alarm_sub.receive().unwrap() {
        overload |=
            a.kind == AlarmKind::MonitorOverload as u32 && a.state == AlarmState::Raised as u32;
    }
    assert!(overload, "an overload alarm was raised");
    // The delegator refuses motion although the monitor's heartbeat keeps arriving.
    let status = wait_status(&rig, "NOT VOUCHING", Duration::from_secs(5)).expect("not vouching");
    assert!(!status.contains("HALTED"), "no alarm halted it: {status}");
    let out = ctl(
        &rig,
        &["task", "insert", "--entry", "95", "0", "0", "--depth", "16"],
    );
    assert_eq!(
        out.status.code(),
        Some(sabir_protocol::exit::Exit::Refused.code()),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("not armed"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(rig.monitor.as_mut().unwrap().is_running());
}

#[test]
fn a_forged_tick_jump_is_an_invalid_sample_and_the_real_stream_keeps_being_used() {
    let rig = start("tickjump");
    let node = ipc::create_node("e2e-tickjump").unwrap();
    let sub = alarms(&rig, &node);
    let status = sabir_e2e::subscribe::<MonitorStatus>(&node, &rig.prefix, Topic::Status);
    let probe = ControlProbe::connect(&rig.prefix);
    let before = probe.status().expect("the delegator answers");
    // One hardware sample a million ticks ahead (the plant's corrupt-sample fault), then a
    // sample 500 ticks back: neither becomes anyone's clock.
    inject(
        &rig,
        &[
            "--kind",
            "corrupt-sample",
            "--corruption",
            "tick-ahead",
            "--magnitude",
            "1000000",
        ],
    );
    let invalid = wait_alarm(&sub, AlarmKind::InvalidSample, Duration::from_secs(10))
        .expect("an invalid-sample alarm for the tick jump");
    let real_tick = probe.status().expect("the delegator answers").header.tick;
    assert!(
        invalid.header.tick < real_tick + 1_000,
        "the alarm is published at the real clock ({} vs {real_tick}), not the forged one",
        invalid.header.tick
    );
    inject(
        &rig,
        &[
            "--kind",
            "corrupt-sample",
            "--corruption",
            "tick-behind",
            "--magnitude",
            "500",
        ],
    );
    // Both keep using the real stream: the monitor scores on, counts no million lost samples,
    // and the controller keeps stepping real ticks.
    std::thread::sleep(Duration::from_millis(300));
    let a = newest_status(&status).expect("status");
    std::thread::sleep(Duration::from_millis(300));
    let b = newest_status(&status).expect("status");
    assert!(b.samples_seen > a.samples_seen, "still scoring");
    assert!(b.samples_lost < 100_000, "{} lost", b.samples_lost);
    assert!(
        b.invalid_samples >= 2,
        "both forged samples refused: {}",
        b.invalid_samples
    );
    assert!(
        b.header.tick < real_tick + 100_000,
        "the monitor's clock stays real"
    );
    let after = probe.status().expect("the delegator answers");
    assert!(
        after.ticks_seen > before.ticks_seen,
        "the controller keeps stepping"
    );
    assert!(
        after.header.tick < real_tick + 100_000,
        "the controller's clock stays real"
    );
}
