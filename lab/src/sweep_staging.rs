//! The paper's sweep as the lab stages it: where a task's approach runs (from a fault-free dry
//! run), the stray a drift in the Cartesian loop makes before the graze, and the ground truth's
//! graze test (a first touch of the tissue off the planned insertion line).

use crate::simulation::{Scenario, run_scenario};
use controller::{SweepFault, Task};
use sabir_config::SabirConfig;
use sabir_protocol::MotionKind;
use sabir_protocol::schema;
use sim_plant::rng::Rng;

use crate::run_error::RunError;
use crate::run_layout::IDLE_BEFORE;

/// How far from the planned insertion line a first touch of the tissue must be to count as a
/// sweep's graze, mm (a normal insertion touches within a few hundredths of it).
pub const GRAZE_OFF_ENTRY: f64 = 1.0;

/// Where the approach runs in an insert run without faults: its first and last tick, and the
/// planned entry point (run up to the end of the approach).
pub(crate) struct Approach {
    /// First tick of the approach.
    pub(crate) start: u64,
    /// Its last tick.
    pub(crate) end: u64,
}

pub(crate) fn approach_of(
    config: &SabirConfig,
    task: &Task,
    seed: u64,
) -> Result<Approach, RunError> {
    let scenario = Scenario {
        task: *task,
        plant_faults: vec![],
        sweep: None,
        seed,
        max_ticks: 60_000,
        stop_after: Some(MotionKind::Approach),
        idle_before: IDLE_BEFORE,
        idle_after: 0,
    };
    let (mut start, mut end) = (None, None);
    run_scenario(config, &scenario, |rec| {
        if rec.software[schema::SW_PHASE] == MotionKind::Approach as u32 as f64 {
            start.get_or_insert(rec.tick);
            end = Some(rec.tick);
        }
    })
    .map_err(|source| RunError::Simulation {
        kind: "sweep",
        seed,
        source,
    })?;
    let start = start.unwrap_or(IDLE_BEFORE);
    Ok(Approach {
        start,
        end: end.unwrap_or(start),
    })
}

/// The stray before a graze (the paper's sweep): a drift term in the Cartesian loop. The graze
/// is aimed at a moment drawn in the first 0.25 s after the approach ends (the needle still
/// short of the surface, the insertion just begun); by then the drift has moved the reference
/// 0.5 mm past the surface along the axis and 2–4 mm sideways in a random direction about it,
/// so the tip touches the surface away from the planned entry point. The stray starts `lead`
/// before that moment, drawn uniformly in 1–4 s but no earlier than the task is submitted (a
/// longer lead starts with the task: with the default task that is 3.1–3.5 s before the
/// graze); the drift ramps on to 1.25 times that displacement and holds.
pub(crate) fn stray_before_graze(
    config: &SabirConfig,
    approach: &Approach,
    rng: &mut Rng,
) -> SweepFault {
    let period_s = config.clock.period_ns as f64 * 1e-9;
    let motion = &config.controller.motion;
    let into_insert_s = 0.25 * rng.uniform();
    let graze = approach.end + (into_insert_s / period_s).round() as u64;
    let gap = motion.approach_gap - motion.insert_speed * into_insert_s;
    let available_s = graze.saturating_sub(IDLE_BEFORE) as f64 * period_s;
    let lead_s = (1.0 + 3.0 * rng.uniform()).min(available_s.max(1.0));
    let lead_ticks = (lead_s / period_s).round() as u64;
    let lateral = 2.0 + 2.0 * rng.uniform();
    let angle = std::f64::consts::TAU * rng.uniform();
    SweepFault::drift_to_graze(
        graze.saturating_sub(lead_ticks),
        graze,
        gap + 0.5,
        lateral,
        angle,
    )
}

/// The needle tip's distance from the planned insertion line of `task` (0 without one), mm.
pub(crate) fn off_entry_line(task: &Task, tip: &nalgebra::Vector3<f64>) -> f64 {
    let Task::Insert(t) = task else { return 0.0 };
    let d = sim_plant::kinematics::axis_of(t.yaw, t.pitch);
    let r = tip - nalgebra::Vector3::from(t.entry);
    (r - d * r.dot(&d)).norm()
}

/// Whether the needle touches the tissue: the outer surface pushes back, or the needle is in it.
pub(crate) fn touches_tissue(truth: &sim_plant::plant::PlantTruthState) -> bool {
    truth.wrench.contact[0] > 0.0 || truth.wrench.inserted[0] > 0.0 || truth.punctured != 0
}

#[cfg(test)]
mod tests {
    use crate::events::{RunKind, RunSpec, simulate_run, specs};
    use sabir_protocol::MotionKind;

    #[test]
    fn a_sweep_strays_for_one_to_four_seconds_then_grazes_away_from_the_entry() {
        let config = sabir_config::load_or_default(None).unwrap().config;
        let period_s = config.clock.period_ns as f64 * 1e-9;
        let specs = specs(0, &[(RunKind::Sweep, 4)], 7);
        for spec in specs {
            let run = simulate_run(&config, spec).unwrap();
            let normal = simulate_run(
                &config,
                RunSpec {
                    kind: RunKind::Normal,
                    ..spec
                },
            )
            .unwrap();
            let onset = run.onset.expect("the sweep grazed");
            let cause = run.cause.unwrap();
            let lead = (onset - cause) as f64 * period_s;
            assert!((0.9..=4.0).contains(&lead), "stray to graze {lead} s");
            // Until the stray starts the run is its fault-free twin: nothing to foresee earlier.
            for row in 0..cause {
                assert_eq!(
                    run.trajectory.row(row),
                    normal.trajectory.row(row),
                    "row {row}"
                );
            }
            // The graze: off the planned entry point, the first touch of the tissue.
            assert!(
                run.truth[..onset].iter().all(|t| t[8] == 0.0),
                "punctured before"
            );
            let insertion = normal
                .plans
                .iter()
                .find(|(_, p)| p.motion_kind == MotionKind::Insert as u32)
                .map(|(_, p)| p.start_pose)
                .unwrap();
            let tip = run.truth[onset];
            let off: f64 = (1..3)
                .map(|i| (tip[i] - insertion[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            println!("stray {lead:.2} s before the graze, {off:.2} mm from the planned entry");
            assert!(off > 1.0, "grazed {off} mm from the planned entry");
        }
    }
}
