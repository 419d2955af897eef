//! The paper's two software-side events have their signatures: a sweep makes the estimated depth
//! non-zero before insertion; the out-of-workspace target reaches the motion layer only with the
//! fault-injection switch on, and then the motion layer fails its inverse kinematics. A sweep
//! armed for a phase starts in that phase, at the progress asked, whenever the phase begins.

use controller::proxy::RobotProxy;
use controller::{
    Controller, InjectedFault, InsertTask, Refusal, SweepFault, SweepOnset, SweepRequest,
    SweepRequestError, SweepScheduled, Task,
};
use sabir_lab::in_process::InProcessProxy;
use sabir_lab::simulation::{Scenario, run_scenario};
use sabir_protocol::MotionKind;
use sabir_protocol::schema::{self, intermediate as im};

fn task() -> InsertTask {
    InsertTask {
        entry: [95.0, 0.0, 0.0],
        yaw: 0.0,
        pitch: 0.0,
        depth: 16.0,
    }
}

/// The largest force- and geometry-based depths seen before the insert phase, and the tick the
/// approach started.
fn depths_before_insertion(sweep: Option<SweepFault>) -> (f64, f64, u64) {
    let config = sabir_config::load_or_default(None).unwrap().config;
    let scenario = Scenario {
        task: Task::Insert(task()),
        plant_faults: vec![],
        sweep,
        seed: 3,
        max_ticks: 40_000,
        stop_after: Some(MotionKind::Approach),
        idle_before: 0,
        idle_after: 0,
    };
    let (mut force, mut geometry) = (0.0f64, 0.0f64);
    let mut approach_start = None;
    run_scenario(&config, &scenario, |rec| {
        let phase = rec.software[schema::SW_PHASE];
        if phase == MotionKind::Approach as u32 as f64 && approach_start.is_none() {
            approach_start = Some(rec.tick);
        }
        if phase < MotionKind::Insert as u32 as f64 {
            force = force.max(rec.software[schema::SW_DEPTH_FORCE]);
            geometry = geometry.max(rec.software[schema::SW_DEPTH_GEOMETRY]);
        }
    })
    .unwrap();
    (force, geometry, approach_start.unwrap())
}

#[test]
fn a_sweep_makes_the_estimated_depth_non_zero_before_insertion() {
    let (force, geometry, approach) = depths_before_insertion(None);
    assert_eq!(force, 0.0, "normal approach: no depth from forces");
    assert_eq!(geometry, 0.0, "normal approach: no geometric depth");
    // The approach takes about 2.7 s (13 mm at 5 mm/s); perturb its second half so the tip
    // strays onto the surface before the approach ends.
    let (force, geometry, _) = depths_before_insertion(Some(SweepFault::at(approach + 3600)));
    assert!(force > 0.3, "depth from forces {force} mm");
    assert!(geometry > 0.3, "geometric depth {geometry} mm");
}

#[test]
fn an_out_of_workspace_target_reaches_the_motion_layer_only_with_the_switch_on() {
    let mut config = sabir_config::load_or_default(None).unwrap().config;
    let illegal = Task::Move([165.0, 30.0, 10.0, 0.0, 0.0]);
    let mut c = Controller::at_home(&config).unwrap();
    c.set_monitor_alive(true);
    assert!(matches!(
        c.submit(&illegal),
        Err(Refusal::Unreachable { .. })
    ));
    config.controller.skip_workspace_check = true;
    let scenario = Scenario {
        task: illegal,
        plant_faults: vec![],
        sweep: None,
        seed: 1,
        max_ticks: 12_000,
        stop_after: None,
        idle_before: 0,
        idle_after: 0,
    };
    let mut ik_failures = 0;
    let mut max_speed = 0.0f64;
    let outcome = run_scenario(&config, &scenario, |rec| {
        ik_failures += usize::from(rec.software[schema::SW_INTERMEDIATE + im::IK_FAILED] == 1.0);
        for j in 0..5 {
            max_speed = max_speed.max(rec.hardware.joint_speed[j].abs());
        }
    })
    .unwrap();
    assert!(
        ik_failures > 10,
        "inverse kinematics failed {ik_failures} times, ended at {:?}",
        outcome.final_truth.needle.tip
    );
    // What the plant then does is what it produces, not a script; here it drives joints fast.
    assert!(max_speed > 1.0, "joint speed reached {max_speed} rad/s");
    assert!(outcome.ticks > 0);
}

/// One tick of a run: the tick, the joint references, the phase, and the tick the motion in
/// progress ends.
type TickRecord = (u64, [f64; 5], Option<MotionKind>, Option<u64>);

/// Runs an insert task on the in-process plant for `ticks` ticks, with `sweep` requested before
/// the task is submitted.
fn joint_references_with(sweep: Option<SweepRequest>, ticks: u64) -> Vec<TickRecord> {
    let mut config = sabir_config::load_or_default(None).unwrap().config;
    config.controller.sweep_injection = true;
    let mut c = Controller::at_home(&config).unwrap();
    c.set_monitor_alive(true);
    let mut plant =
        InProcessProxy::new(sim_plant::Plant::new(&config.plant, config.clock.period_ns).unwrap());
    if let Some(request) = sweep {
        assert_eq!(
            c.request_sweep(request),
            Ok(SweepScheduled::Armed {
                kind: MotionKind::Approach,
                progress: 0.5
            })
        );
    }
    c.submit(&Task::Insert(task())).unwrap();
    let mut out = Vec::new();
    for _ in 0..ticks {
        let hw = plant.read().unwrap().unwrap();
        let cmd = c.step(&hw, None);
        let i = schema::SW_INTERMEDIATE + im::JOINT_REFERENCE;
        let reference = c.software()[i..i + 5].try_into().unwrap();
        out.push((
            hw.tick,
            reference,
            c.status().phase,
            c.motion_end().map(|m| m.1),
        ));
        plant.command(hw.tick, &cmd).unwrap();
    }
    out
}

#[test]
fn a_sweep_armed_for_the_approach_starts_halfway_through_it() {
    let armed = SweepRequest::bump(SweepOnset::IntoMotion {
        kind: MotionKind::Approach,
        progress: 0.5,
    });
    let ticks = 16_000;
    let plain = joint_references_with(None, ticks);
    let swept = joint_references_with(Some(armed), ticks);
    let (start, end) = plain
        .iter()
        .find(|r| r.2 == Some(MotionKind::Approach))
        .map(|r| (r.0, r.3.unwrap()))
        .expect("the approach started");
    let onset = start + ((end - start) as f64 * 0.5).round() as u64;
    let config = sabir_config::load_or_default(None).unwrap().config;
    let outer = config.controller.outer_period_ticks as u64;
    let first_difference = plain
        .iter()
        .zip(&swept)
        .find(|(a, b)| a.1 != b.1)
        .map(|(a, _)| a.0)
        .expect("the sweep changed the references");
    // The Cartesian loop ramps the joint references towards the pose one outer period ahead, so
    // they part at the last outer tick before the onset.
    assert!(
        (onset - outer..onset).contains(&first_difference),
        "approach {start}..{end}: references part at tick {first_difference}, armed for {onset}"
    );
}

/// Steps the controller on the in-process plant until `done` holds or `max_ticks` pass; returns
/// the ticks stepped.
fn step_until(
    c: &mut Controller,
    plant: &mut InProcessProxy,
    max_ticks: u64,
    mut done: impl FnMut(&Controller) -> bool,
) -> u64 {
    for n in 0..max_ticks {
        if done(c) {
            return n;
        }
        let hw = plant.read().unwrap().unwrap();
        let cmd = c.step(&hw, None);
        plant.command(hw.tick, &cmd).unwrap();
    }
    panic!("not done after {max_ticks} ticks: {:?}", c.status());
}

#[test]
fn operators_inject_faults_only_where_the_rig_allows_and_a_task_runs() {
    let mut config = sabir_config::load_or_default(None).unwrap().config;
    let into_approach = SweepRequest::bump(SweepOnset::IntoMotion {
        kind: MotionKind::Approach,
        progress: 0.5,
    });
    // Off by default: every request is refused, and the status says it is off.
    let mut c = Controller::at_home(&config).unwrap();
    assert!(!config.controller.sweep_injection, "off by default");
    assert_eq!(
        c.request_sweep(into_approach),
        Err(SweepRequestError::Disabled)
    );
    assert_eq!(c.status().fault, InjectedFault::Off);

    config.controller.sweep_injection = true;
    let mut c = Controller::at_home(&config).unwrap();
    c.set_monitor_alive(true);
    let mut plant =
        InProcessProxy::new(sim_plant::Plant::new(&config.plant, config.clock.period_ns).unwrap());
    assert_eq!(c.status().fault, InjectedFault::Ready);
    // At a tick while idle, it would move a robot that has nothing to do.
    let now = SweepRequest::bump(SweepOnset::AtTick(10));
    assert_eq!(c.request_sweep(now), Err(SweepRequestError::NoTask));
    // Armed while idle, it waits for the next task's approach.
    c.request_sweep(into_approach).unwrap();
    assert_eq!(
        c.status().fault,
        InjectedFault::Armed {
            kind: MotionKind::Approach
        }
    );
    c.submit(&Task::Insert(task())).unwrap();
    step_until(&mut c, &mut plant, 20_000, |c| {
        c.status().phase == Some(MotionKind::Approach)
    });
    step_until(&mut c, &mut plant, 20_000, |c| {
        matches!(c.status().fault, InjectedFault::Scheduled { .. })
    });
    // A halt clears it: after acknowledging, nothing injected is left to move the needle.
    assert!(c.operator_stop());
    assert_eq!(c.status().fault, InjectedFault::Ready);

    // A sweep armed for a motion the task never reaches is dropped when the task ends.
    let mut c = Controller::at_home(&config).unwrap();
    c.set_monitor_alive(true);
    let mut plant =
        InProcessProxy::new(sim_plant::Plant::new(&config.plant, config.clock.period_ns).unwrap());
    c.submit(&Task::Move([95.0, 0.0, 5.0, 0.0, 0.0])).unwrap();
    c.request_sweep(SweepRequest::bump(SweepOnset::IntoMotion {
        kind: MotionKind::Insert,
        progress: 0.5,
    }))
    .unwrap();
    step_until(&mut c, &mut plant, 40_000, |c| {
        c.status().completed_tasks == 1
    });
    assert_eq!(c.status().fault, InjectedFault::Ready, "{:?}", c.status());
}
