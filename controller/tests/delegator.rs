//! The task delegator on the simulated plant: refusals with reasons, halts within one tick that
//! latch until acknowledged, the dead-man, and the operator's decisions.

use controller::proxy::RobotProxy;
use controller::{
    AckRefusal, AlarmInput, Controller, Decision, DelegatorState, HaltReason, InsertTask, Refusal,
    Task,
};
use sabir_config::{SabirConfig, SafeAction};
use sabir_lab::in_process::InProcessProxy;
use sabir_protocol::schema::{self, intermediate as im};
use sabir_protocol::{AlarmKind, MotionKind, Severity};
use sim_plant::Plant;

fn config() -> SabirConfig {
    sabir_config::load_or_default(None).unwrap().config
}

fn rig(config: &SabirConfig) -> (Controller, InProcessProxy) {
    let mut c = Controller::at_home(config).unwrap();
    c.set_monitor_alive(true);
    let plant = Plant::new(&config.plant, config.clock.period_ns).unwrap();
    (c, InProcessProxy::new(plant))
}

/// Runs `ticks` ticks; `alarm_at` gives an alarm to deliver at a tick. Returns the joint
/// references per tick.
fn run(
    c: &mut Controller,
    p: &mut InProcessProxy,
    ticks: u64,
    mut alarm_at: impl FnMut(u64) -> Option<AlarmInput>,
) -> Vec<(u64, [f64; 5], Option<MotionKind>)> {
    let mut out = Vec::new();
    for _ in 0..ticks {
        let hw = p.read().unwrap().unwrap();
        let alarm = alarm_at(hw.tick);
        let cmd = c.step(&hw, alarm.as_ref());
        let sw = c.software();
        let i = schema::SW_INTERMEDIATE + im::JOINT_REFERENCE;
        out.push((hw.tick, sw[i..i + 5].try_into().unwrap(), c.status().phase));
        p.command(hw.tick, &cmd).unwrap();
    }
    out
}

fn insert_task() -> Task {
    Task::Insert(InsertTask {
        entry: [95.0, 1.0, -1.0],
        yaw: 0.02,
        pitch: -0.03,
        depth: 16.0,
    })
}

fn critical(tick: u64) -> AlarmInput {
    AlarmInput {
        alarm_id: 7,
        kind: AlarmKind::Detection,
        severity: Severity::Critical,
        tick,
    }
}

/// A rig halted by critical alarm 7 four seconds into the insert task, the needle in tissue.
fn halted_in_tissue(cfg: &SabirConfig) -> (Controller, InProcessProxy) {
    let (mut c, mut p) = rig(cfg);
    c.submit(&insert_task()).unwrap();
    run(&mut c, &mut p, 8000, |_| None);
    run(&mut c, &mut p, 1, |t| Some(critical(t)));
    (c, p)
}

#[test]
fn bad_tasks_are_refused_with_their_reasons() {
    let cfg = config();
    let (mut c, _) = rig(&cfg);
    let mut t = InsertTask {
        entry: [95.0, 0.0, 0.0],
        yaw: 0.0,
        pitch: 0.0,
        depth: 40.0,
    };
    assert!(matches!(
        c.submit(&Task::Insert(t)),
        Err(Refusal::DepthOutOfRange { .. })
    ));
    t.depth = 15.0;
    t.entry[1] = 40.0;
    let err = c.submit(&Task::Insert(t)).unwrap_err();
    assert!(
        matches!(
            err,
            Refusal::Unreachable {
                waypoint: "ready point",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("outside the workspace"), "{err}");
    t.entry[1] = 0.0;
    t.yaw = 0.5;
    assert!(matches!(
        c.submit(&Task::Insert(t)),
        Err(Refusal::Unreachable { .. })
    ));
    t.yaw = f64::NAN;
    assert_eq!(c.submit(&Task::Insert(t)), Err(Refusal::NotFinite("yaw")));
    assert!(matches!(
        c.submit(&Task::Move([200.0, 0.0, 0.0, 0.0, 0.0])),
        Err(Refusal::Unreachable { .. })
    ));
    // A good task is accepted; a second one while it runs is refused.
    c.submit(&insert_task()).unwrap();
    assert_eq!(c.submit(&Task::Home), Err(Refusal::Busy));
}

#[test]
fn a_critical_alarm_halts_motion_within_one_tick_and_latches_until_acknowledged() {
    let cfg = config();
    let (mut c, mut p) = rig(&cfg);
    c.submit(&insert_task()).unwrap();
    // Run into the insertion, then deliver a warning (below the halt severity) and a critical.
    let trace = run(&mut c, &mut p, 7000, |_| None);
    assert_eq!(trace.last().unwrap().2, Some(MotionKind::Insert));
    let warn_tick = trace.last().unwrap().0 + 1;
    let warning = AlarmInput {
        severity: Severity::Warning,
        ..critical(warn_tick)
    };
    run(&mut c, &mut p, 1, |_| Some(warning));
    assert_eq!(
        c.status().state,
        DelegatorState::Running,
        "a warning does not halt"
    );
    let halt_tick = warn_tick + 1;
    let after = run(&mut c, &mut p, 2000, |t| {
        (t == halt_tick).then(|| critical(t))
    });
    let DelegatorState::Halted { reason, tick } = c.status().state else {
        panic!("not halted: {:?}", c.status());
    };
    assert_eq!(tick, halt_tick);
    assert!(matches!(
        reason,
        HaltReason::Alarm {
            alarm_id: 7,
            kind: AlarmKind::Detection,
            ..
        }
    ));
    // The joint references stop moving on the halt tick itself.
    let frozen = after[0].1;
    assert!(
        after
            .iter()
            .all(|(_, q, phase)| *q == frozen && phase.is_none())
    );
    // The truth: the needle stays where it was (within its settling).
    let tip = p.truth().needle.tip;
    run(&mut c, &mut p, 1000, |_| None);
    let drift = (p.truth().needle.tip - tip).norm();
    assert!(drift < 0.02, "drift {drift:.4} mm");
    // Latched: tasks are refused until acknowledged.
    assert_eq!(c.submit(&Task::Home), Err(Refusal::Halted));
    // While the alarm is raised the cause is still there: no resume, no retract; abort would
    // be allowed (it moves nothing).
    assert_eq!(
        c.acknowledge(Decision::Resume),
        Err(AckRefusal::AlarmRaised(7))
    );
    assert_eq!(
        c.acknowledge(Decision::Retract),
        Err(AckRefusal::AlarmRaised(7))
    );
    c.note_alarm(8, Severity::Critical, true);
    assert_eq!(
        c.acknowledge(Decision::Resume),
        Err(AckRefusal::AlarmRaised(7)),
        "another alarm's clear changes nothing"
    );
    c.note_alarm(7, Severity::Critical, true);
    // Resume finishes the task.
    c.acknowledge(Decision::Resume).unwrap();
    assert_eq!(c.acknowledge(Decision::Resume), Err(AckRefusal::NotHalted));
    run(&mut c, &mut p, 30_000, |_| None);
    assert_eq!(c.status().state, DelegatorState::Idle);
    assert_eq!(c.status().completed_tasks, 1);
}

#[test]
fn an_alarm_raised_while_held_blocks_resume_but_not_the_retract() {
    let cfg = config();
    let (mut c, mut p) = halted_in_tissue(&cfg);
    // Held in tissue, the monitor raises another alarm (a state it never learned).
    assert!(c.note_alarm(9, Severity::Critical, false), "a new alarm");
    // The halt's own alarm still blocks the retract.
    assert_eq!(
        c.acknowledge(Decision::Retract),
        Err(AckRefusal::AlarmRaised(7))
    );
    c.note_alarm(7, Severity::Critical, true);
    assert_eq!(
        c.acknowledge(Decision::Resume),
        Err(AckRefusal::AlarmRaised(9)),
        "no resume while any alarm is raised"
    );
    c.acknowledge(Decision::Retract).unwrap();
    // Updates of alarm 9 during the retract are not new: they do not halt it.
    assert!(!c.note_alarm(9, Severity::Critical, false));
    run(&mut c, &mut p, 12_000, |_| None);
    assert_eq!(c.status().state, DelegatorState::Idle);
    assert_eq!(p.truth().punctured, 0, "the needle is out of the tissue");
    // Alarm 9 still blocks new motion until cleared.
    assert_eq!(c.submit(&Task::Home), Err(Refusal::AlarmRaised(9)));
    c.note_alarm(9, Severity::Critical, true);
    assert!(c.submit(&Task::Home).is_ok());
}

#[test]
fn retract_and_abort_decisions_and_hold_then_retract() {
    let cfg = config();
    // Retract: back along the axis to the ready point.
    let (mut c, mut p) = rig(&cfg);
    c.submit(&insert_task()).unwrap();
    run(&mut c, &mut p, 8000, |_| None);
    run(&mut c, &mut p, 1, |t| Some(critical(t)));
    c.note_alarm(7, Severity::Critical, true);
    c.acknowledge(Decision::Retract).unwrap();
    run(&mut c, &mut p, 12_000, |_| None);
    assert_eq!(c.status().state, DelegatorState::Idle);
    let tip = p.truth().needle.tip;
    assert!(tip.x < 95.0 - 10.0, "retracted to the ready point: {tip:?}");
    assert_eq!(p.truth().punctured, 0, "the needle is out of the tissue");
    // Abort: drop the task, hold.
    let (mut c, mut p) = rig(&cfg);
    c.submit(&insert_task()).unwrap();
    run(&mut c, &mut p, 3000, |_| None);
    run(&mut c, &mut p, 1, |t| Some(critical(t)));
    c.acknowledge(Decision::Abort).unwrap();
    assert_eq!(c.status().state, DelegatorState::Idle);
    assert_eq!(c.acknowledge(Decision::Resume), Err(AckRefusal::NotHalted));
    // No new motion while the alarm is raised; after its clear, tasks are accepted.
    assert_eq!(c.submit(&Task::Home), Err(Refusal::AlarmRaised(7)));
    c.note_alarm(7, Severity::Critical, true);
    assert!(c.submit(&Task::Home).is_ok());
    // Hold-then-retract: the safe action retracts by itself after the hold time.
    let mut cfg2 = cfg.clone();
    cfg2.controller.safety.safe_action = SafeAction::HoldThenRetract;
    let (mut c, mut p) = rig(&cfg2);
    c.submit(&insert_task()).unwrap();
    run(&mut c, &mut p, 8000, |_| None);
    run(&mut c, &mut p, 1, |t| Some(critical(t)));
    let trace = run(&mut c, &mut p, 12_000, |_| None);
    assert!(
        trace
            .iter()
            .any(|(_, _, ph)| *ph == Some(MotionKind::Retract))
    );
    assert!(
        matches!(c.status().state, DelegatorState::Halted { .. }),
        "still latched"
    );
    assert_eq!(p.truth().punctured, 0, "retracted out of the tissue");
}

#[test]
fn the_dead_man_refuses_motion_and_halts_motion_under_way() {
    let cfg = config();
    let (mut c, mut p) = rig(&cfg);
    c.set_monitor_alive(false);
    assert_eq!(c.submit(&insert_task()), Err(Refusal::NoMonitor));
    c.set_monitor_alive(true);
    c.submit(&insert_task()).unwrap();
    run(&mut c, &mut p, 2000, |_| None);
    c.set_monitor_alive(false);
    run(&mut c, &mut p, 1, |_| None);
    assert!(matches!(
        c.status().state,
        DelegatorState::Halted {
            reason: HaltReason::DeadMan,
            ..
        }
    ));
    assert_eq!(c.acknowledge(Decision::Resume), Err(AckRefusal::NoMonitor));
    // Switched off in the configuration, the dead-man never blocks.
    let mut off = cfg.clone();
    off.controller.safety.deadman = false;
    let (mut c, _) = rig(&off);
    c.set_monitor_alive(false);
    assert!(c.submit(&insert_task()).is_ok());
}

#[test]
fn an_operator_stop_halts_at_once_latches_and_is_acknowledged_like_an_alarm_halt() {
    let cfg = config();
    let (mut c, mut p) = rig(&cfg);
    c.submit(&insert_task()).unwrap();
    run(&mut c, &mut p, 7000, |_| None);
    let stop_tick = c.status_tick();
    assert!(c.operator_stop());
    let DelegatorState::Halted { reason, tick } = c.status().state else {
        panic!("not halted: {:?}", c.status());
    };
    assert_eq!((reason, tick), (HaltReason::Operator, stop_tick));
    assert!(!c.operator_stop(), "a second stop changes nothing");
    // The references stop moving from the next tick on, and stay latched.
    let after = run(&mut c, &mut p, 1000, |_| None);
    assert!(
        after
            .iter()
            .all(|(_, q, ph)| *q == after[0].1 && ph.is_none())
    );
    assert_eq!(c.submit(&Task::Home), Err(Refusal::Halted));
    // No alarm is raised: resume is allowed at once and finishes the task.
    c.acknowledge(Decision::Resume).unwrap();
    run(&mut c, &mut p, 30_000, |_| None);
    assert_eq!(c.status().state, DelegatorState::Idle);
    assert_eq!(c.status().completed_tasks, 1);
    // Stopped while idle, the stop still latches: no task until acknowledged.
    assert!(c.operator_stop());
    assert_eq!(c.submit(&Task::Home), Err(Refusal::Halted));
    c.acknowledge(Decision::Abort).unwrap();
    assert!(c.submit(&Task::Home).is_ok());
}

/// A restart mid-insertion on the same robot: a controller built with `Controller::new` takes
/// over a plant whose needle is in the tissue. It never moves first: halted with reason
/// `Restarted`, its joint references are the measured angles, the tip stays within 0.1 mm for
/// 2 s; tasks and a resume are refused; the operator's retract pulls the needle out along its
/// own axis; abort alone would hold.
#[test]
fn a_new_controller_holds_what_it_measures_until_an_operator_acknowledges() {
    let cfg = config();
    let (mut old, mut p) = rig(&cfg);
    old.submit(&insert_task()).unwrap();
    let mut inside = 0.0;
    for _ in 0..40_000 {
        run(&mut old, &mut p, 100, |_| None);
        inside = p.truth().wrench.inserted[0];
        if inside >= 5.0 {
            break;
        }
    }
    assert!(inside >= 5.0, "the needle went 5 mm in ({inside:.2})");
    let before = p.truth().needle;

    let mut c = Controller::new(&cfg).unwrap();
    c.set_monitor_alive(true);
    assert!(matches!(
        c.status().state,
        DelegatorState::Halted {
            reason: HaltReason::Restarted,
            ..
        }
    ));
    assert_eq!(c.acknowledge(Decision::Abort), Err(AckRefusal::PoseUnknown));
    let measured = p.plant().reading().joint_position;
    let mut largest = 0.0f64;
    let mut first_reference = None;
    for _ in 0..40 {
        let trace = run(&mut c, &mut p, 100, |_| None);
        first_reference.get_or_insert(trace[0].1);
        largest = largest.max((p.truth().needle.tip - before.tip).norm());
    }
    assert_eq!(
        first_reference.unwrap(),
        measured,
        "it holds the measured joints"
    );
    assert!(
        largest <= 0.1,
        "the tip moved {largest:.4} mm after the restart"
    );
    assert_eq!(c.submit(&Task::Home), Err(Refusal::Halted));
    assert_eq!(
        c.acknowledge(Decision::Resume),
        Err(AckRefusal::NothingToDo)
    );
    assert!(c.start_pose().is_some());

    c.acknowledge(Decision::Retract).unwrap();
    let mut off_axis = 0.0f64;
    for _ in 0..200 {
        run(&mut c, &mut p, 100, |_| None);
        let d = p.truth().needle.tip - before.tip;
        let along = d.dot(&before.axis);
        off_axis = off_axis.max((d - before.axis * along).norm());
        if c.status().state == DelegatorState::Idle {
            break;
        }
    }
    assert_eq!(c.status().state, DelegatorState::Idle, "the retract ends");
    assert_eq!(p.truth().wrench.inserted[0], 0.0, "the needle is out");
    assert!(
        off_axis <= 0.5,
        "pulled along its axis: {off_axis:.3} mm off it"
    );
}

/// A task submitted while the encoders show the needle in tissue (a task aborted
/// mid-insertion) starts by pulling it out along its axis.
#[test]
fn a_task_with_the_needle_in_tissue_starts_with_a_retract_along_its_axis() {
    let cfg = config();
    let (mut c, mut p) = rig(&cfg);
    c.submit(&insert_task()).unwrap();
    for _ in 0..40_000 {
        run(&mut c, &mut p, 100, |_| None);
        if p.truth().wrench.inserted[0] >= 5.0 {
            break;
        }
    }
    c.operator_stop();
    c.acknowledge(Decision::Abort).unwrap();
    run(&mut c, &mut p, 10, |_| None);
    assert!(c.measured_depth() > 4.0, "{}", c.measured_depth());
    c.submit(&Task::Home).unwrap();
    let trace = run(&mut c, &mut p, 2, |_| None);
    assert_eq!(
        trace[1].2,
        Some(MotionKind::Retract),
        "the first motion is a retract"
    );
}

#[test]
fn a_replaced_monitors_alarms_block_until_its_successor_has_vouched_a_while() {
    let cfg = config();
    let (mut c, mut p) = halted_in_tissue(&cfg);
    assert!(matches!(c.status().state, DelegatorState::Halted { .. }));
    // The monitor that raised alarm 7 dies; an operator accepts a new one.
    c.set_monitor_alive(false);
    c.replace_monitor();
    assert_eq!(
        c.acknowledge(Decision::Resume),
        Err(AckRefusal::InheritedAlarms)
    );
    assert_eq!(
        c.acknowledge(Decision::Retract),
        Err(AckRefusal::InheritedAlarms),
        "the halt's alarm blocked the retract; its successor must vouch first"
    );
    // A clear with the old id comes from no one now: it does not clear the inherited alarms.
    c.note_alarm(7, Severity::Critical, true);
    assert_eq!(
        c.acknowledge(Decision::Resume),
        Err(AckRefusal::InheritedAlarms)
    );
    // The new monitor vouches, then raises an alarm of its own: the clean time starts again
    // once it is cleared.
    let ticks_per_s = (1.0 / cfg.clock.period_ns as f64 * 1e9).round() as u64;
    let vouch = |c: &mut Controller, p: &mut InProcessProxy, ticks: u64| {
        for _ in 0..ticks {
            c.set_monitor_alive(true);
            run(c, p, 1, |_| None);
        }
    };
    vouch(&mut c, &mut p, ticks_per_s * 3 / 4);
    assert!(c.note_alarm(11, Severity::Critical, false));
    vouch(&mut c, &mut p, ticks_per_s / 2);
    c.note_alarm(11, Severity::Critical, true);
    vouch(&mut c, &mut p, ticks_per_s * 3 / 4);
    assert_eq!(
        c.acknowledge(Decision::Resume),
        Err(AckRefusal::InheritedAlarms),
        "3/4 s clean since its own alarm cleared is not yet 1 s"
    );
    // A lapse of the heartbeat starts it again too.
    c.set_monitor_alive(false);
    run(&mut c, &mut p, 1, |_| None);
    vouch(&mut c, &mut p, ticks_per_s / 2);
    assert_eq!(
        c.acknowledge(Decision::Retract),
        Err(AckRefusal::InheritedAlarms)
    );
    vouch(&mut c, &mut p, ticks_per_s * 3 / 4);
    c.acknowledge(Decision::Retract).unwrap();
    for _ in 0..12_000 {
        c.set_monitor_alive(true);
        run(&mut c, &mut p, 1, |_| None);
    }
    assert_eq!(c.status().state, DelegatorState::Idle);
    assert_eq!(p.truth().punctured, 0, "the needle is out of the tissue");
}

/// The tip's largest movement, by the plant's truth, in the 3 s after an operator's stop taken
/// `after_ticks` into the first motion of `phase` of an insert task, mm.
fn stopping_distance(phase: MotionKind, after_ticks: u64) -> f64 {
    let cfg = config();
    let (mut c, mut p) = rig(&cfg);
    c.submit(&insert_task()).unwrap();
    let mut into = None;
    for _ in 0..60_000 {
        run(&mut c, &mut p, 1, |_| None);
        if c.status().phase == Some(phase) {
            let n = into.get_or_insert(0);
            *n += 1;
            if *n == after_ticks {
                break;
            }
        }
    }
    assert_eq!(into, Some(after_ticks), "{phase:?} reached");
    let at_stop = p.truth().needle.tip;
    assert!(c.operator_stop());
    let mut largest = 0.0f64;
    for _ in 0..6000 {
        run(&mut c, &mut p, 1, |_| None);
        largest = largest.max((p.truth().needle.tip - at_stop).norm());
    }
    largest
}

/// How far a halt lets a moving needle go on. Inside 0.1 mm in free space and at the 5 mm/s
/// insertion; not at the 10 mm/s retract, where the joint loops' hold at the measured angles
/// overshoots (docs/deployment.md, "Failure modes": the open defect). The retract's bound here
/// only guards against it getting worse.
#[test]
fn stopping_distance_of_a_halt_in_each_phase() {
    let approach = stopping_distance(MotionKind::Approach, 2000);
    let insert = stopping_distance(MotionKind::Insert, 2400);
    let retract = stopping_distance(MotionKind::Retract, 400);
    println!(
        "stopping distance of a halt: approach {approach:.4} mm, insert (1.2 s into it) {insert:.4} mm, retract {retract:.4} mm"
    );
    assert!(approach <= 0.1, "approach {approach:.4} mm");
    assert!(insert <= 0.1, "insert {insert:.4} mm");
    assert!(retract < 1.0, "retract {retract:.4} mm");
}
