//! Labeled closed-loop runs: normal insert tasks and the adverse and anomalous (A&A) events of
//! the paper (encoder failure, sweep, out-of-workspace target) plus the plant's extra faults,
//! simulated in parallel with their ground truth.
//!
//! How each event is staged and where its onset is (the row from which a point is positive):
//!
//! | kind | staging | onset | end |
//! |---|---|---|---|
//! | `encoder` | a random motor's encoder freezes at a tick uniform in 0.5–7.5 s after the task starts | first row the plant reports the fault active | end of run (2 s after onset) |
//! | `sweep` | the paper's staging: a drift term in the controller's Cartesian loop makes the tip stray from the planned path, starting 1–4 s before the graze (uniform, but no earlier than the task's submission, so a longer draw starts with the task, 3.1–3.5 s before the graze with the default task), and it touches the surface 2–4 mm from the planned entry point just before the insertion would reach it | the graze: the first row the needle touches the tissue more than 1 mm off the planned insertion line, from the plant's ground truth (the cause, the stray's first effect, is `cause`) | end of run (2 s after the approach ends) |
//! | `sweep-bump` | the earlier staging, kept for comparison: a half-sine bump of the approach reference (onset uniform in 0.7–0.9 s after the approach starts; 0.6 s, 8 mm along the axis, 3 mm sideways), no precursor | the bump's first tick | its last tick + 1 |
//! | `oow` | an insert task whose entry point is beyond kinematic reach (x 150–170 mm, \|y\| ≤ 30, \|z\| ≤ 10) with the delegator's workspace check removed (the paper's "target out of workspace") | the row the illegal target enters the controller (its first plan: "input at runtime", as the paper puts it) | end of run |
//! | `slip` | a random motor's tendon slips 0.5 rad (motor side) | fault active | end of run (2 s after onset) |
//! | `saturation` | a random motor's amplifier saturates at 0.5 % of its voltage limit (0.12 V: an insertion's commands are mostly below 0.5 V, so at 20 % the fault never acts) | first row at which the reduced limit cut a command; none if it never did (the run is then the same as without the fault, and all its points are negatives) | end of run (2 s after the fault starts) |
//! | `noise` | a random motor's encoder and current get extra noise (2 mrad) for 0.5 s | fault active | fault over |
//! | `encoder-zero` | as `encoder`, but the reading drops to the home angle instead of freezing | fault active | end of run (2 s after onset) |
//!
//! Normal runs are insert tasks from [`random_insert_task`] recorded from 0.2 s idling at home
//! before the task to 0.2 s after it ends. Every run is deterministic in its seed.

use crate::simulation::{PlantFault, Scenario, TickRecord, random_insert_task, run_scenario};
use controller::{InsertTask, SweepFault, Task};
use models::Trajectory;
use sabir_config::SabirConfig;
use sabir_protocol::schema::STATE_LEN;
use sabir_protocol::{Cause, FaultKind, PlannedMotion};
use serde::{Deserialize, Serialize};
use sim_plant::rng::Rng;

use crate::state::state_row;
pub use crate::sweep_staging::GRAZE_OFF_ENTRY;
use crate::sweep_staging::{approach_of, off_entry_line, stray_before_graze, touches_tissue};

pub use crate::run_error::RunError;
pub use crate::run_layout::{AFTER_ONSET, IDLE_AFTER, IDLE_BEFORE};

/// The saturation runs' reduced voltage limit, as a fraction of the limit.
pub const SATURATION_LEVEL: f64 = 0.005;

/// What a run contains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunKind {
    /// A normal insert task.
    Normal,
    /// An encoder failure (the paper's first event).
    Encoder,
    /// A sweep before insertion (the paper's second event).
    Sweep,
    /// An out-of-workspace target (the paper's third event).
    Oow,
    /// A tendon slip (a plant fault the paper did not have).
    Slip,
    /// An amplifier saturation (a plant fault the paper did not have).
    Saturation,
    /// A noise burst (a plant fault the paper did not have).
    Noise,
    /// An encoder failure that drops the reading (the count register resets, so the reading
    /// jumps to the home angle) instead of freezing it: the paper's "position is lost".
    #[serde(rename = "encoder-zero")]
    EncoderZero,
    /// The sweep as staged before the paper's (a half-sine bump of the approach reference whose
    /// onset is its first tick, with no precursor): kept for comparison.
    #[serde(rename = "sweep-bump")]
    SweepBump,
}

impl RunKind {
    /// Every kind, normal first, then the paper's events, then the extra faults.
    pub const ALL: [RunKind; 9] = [
        RunKind::Normal,
        RunKind::Encoder,
        RunKind::Sweep,
        RunKind::Oow,
        RunKind::Slip,
        RunKind::Saturation,
        RunKind::Noise,
        RunKind::EncoderZero,
        RunKind::SweepBump,
    ];

    /// The name used on the command line and in manifests.
    pub fn name(self) -> &'static str {
        match self {
            RunKind::Normal => "normal",
            RunKind::Encoder => "encoder",
            RunKind::Sweep => "sweep",
            RunKind::Oow => "oow",
            RunKind::Slip => "slip",
            RunKind::Saturation => "saturation",
            RunKind::Noise => "noise",
            RunKind::EncoderZero => "encoder-zero",
            RunKind::SweepBump => "sweep-bump",
        }
    }

    /// The kind of a name.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether this is one of the paper's three events.
    pub fn is_paper_event(self) -> bool {
        matches!(self, RunKind::Encoder | RunKind::Sweep | RunKind::Oow)
    }
}

/// One run to simulate: its kind and seed decide everything else.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunSpec {
    /// What it contains.
    pub kind: RunKind,
    /// Its seed.
    pub seed: u64,
}

/// Names of the ground-truth values recorded per row.
pub const TRUTH_NAMES: [&str; 10] = [
    "true_tip_x",
    "true_tip_y",
    "true_tip_z",
    "true_joint_front1",
    "true_joint_front2",
    "true_joint_rear1",
    "true_joint_rear2",
    "true_joint_tilt",
    "punctured_blocks",
    "active_faults",
];

/// A simulated run with its labels.
#[derive(Debug, Clone, PartialEq)]
pub struct LabeledRun {
    /// What was asked for.
    pub spec: RunSpec,
    /// The state vectors, one row per tick.
    pub trajectory: Trajectory,
    /// Tick of the first row.
    pub first_tick: u64,
    /// Ground truth per row ([`TRUTH_NAMES`]).
    pub truth: Vec<[f64; TRUTH_NAMES.len()]>,
    /// First row of the event (`None` for normal runs, or an event that never took effect).
    pub onset: Option<usize>,
    /// First row after the event (rows `onset..end` are positive).
    pub end: Option<usize>,
    /// First row at which the event's cause acts, when it precedes the onset (a sweep's stray
    /// starts before its graze); otherwise the onset.
    pub cause: Option<usize>,
    /// Motor the fault acts on, if any.
    pub motor: Option<usize>,
    /// Whether the task completed.
    pub completed: bool,
    /// The motions the controller planned: (row it started on, plan), in order.
    pub plans: Vec<(usize, PlannedMotion)>,
}

impl LabeledRun {
    /// What a detection of this run's event should name: the faulted motor (encoder, dropped
    /// encoder, slip, saturation, noise), needle and tissue (a sweep), the kinematics (an
    /// out-of-workspace target); `None` for a normal run.
    pub fn expected_cause(&self) -> Option<Cause> {
        match self.spec.kind {
            RunKind::Sweep | RunKind::SweepBump => Some(Cause::NeedleTissue),
            RunKind::Oow => Some(Cause::Kinematics),
            RunKind::Normal => None,
            _ => self.motor.and_then(Cause::motor),
        }
    }

    /// The plan in force at `row`: the last one started at or before it.
    pub fn plan_at(&self, row: usize) -> Option<&PlannedMotion> {
        let i = self.plans.partition_point(|(r, _)| *r <= row);
        i.checked_sub(1).map(|i| &self.plans[i].1)
    }
}

/// Specs for `normal` normal runs and `events` of each kind, seeds derived from `seed`.
pub fn specs(normal: usize, events: &[(RunKind, usize)], seed: u64) -> Vec<RunSpec> {
    let mut rng = Rng::new(seed, 0x5EC5);
    let mut out: Vec<RunSpec> = (0..normal)
        .map(|_| RunSpec {
            kind: RunKind::Normal,
            seed: rng.next_u64(),
        })
        .collect();
    for &(kind, count) in events {
        for _ in 0..count {
            out.push(RunSpec {
                kind,
                seed: rng.next_u64(),
            });
        }
    }
    out
}

/// The paper's A&A proportion: 1.25 % of a dataset's trajectories.
pub const PAPER_EVENT_FRACTION: f64 = 0.0125;

/// The default event mix for `normal` normal trajectories: `round(N·0.0125/0.9875)` events so
/// that they are 1.25 % of all trajectories, dealt in turn to encoder, sweep and out-of-workspace.
pub fn default_event_mix(normal: usize) -> Vec<(RunKind, usize)> {
    let total =
        (normal as f64 * PAPER_EVENT_FRACTION / (1.0 - PAPER_EVENT_FRACTION)).round() as usize;
    let kinds = [RunKind::Encoder, RunKind::Sweep, RunKind::Oow];
    kinds
        .iter()
        .enumerate()
        .map(|(i, &k)| (k, total / 3 + usize::from(i < total % 3)))
        .collect()
}

fn truth_row(rec: &TickRecord<'_>) -> [f64; TRUTH_NAMES.len()] {
    let t = rec.truth;
    let tip = t.needle.tip;
    let q = t.joint_angle;
    [
        tip.x,
        tip.y,
        tip.z,
        q[0],
        q[1],
        q[2],
        q[3],
        q[4],
        f64::from(t.punctured),
        f64::from(t.active_faults),
    ]
}

/// Simulates one run.
pub fn simulate_run(config: &SabirConfig, spec: RunSpec) -> Result<LabeledRun, RunError> {
    let mut rng = Rng::new(spec.seed, 0x0E7E);
    let plant_seed = rng.next_u64();
    let insert = Task::Insert(random_insert_task(config, &mut rng));
    let motor = (rng.uniform() * 5.0).floor().min(4.0) as u32;
    let onset_at = |rng: &mut Rng| IDLE_BEFORE + 1000 + (rng.uniform() * 14_000.0) as u64;
    let mut scenario = Scenario {
        task: insert,
        plant_faults: vec![],
        sweep: None,
        seed: plant_seed,
        max_ticks: 60_000,
        stop_after: None,
        idle_before: IDLE_BEFORE,
        idle_after: IDLE_AFTER,
    };
    let mut run_config = None;
    let mut uses_motor = true;
    let plant_fault = |kind: FaultKind, magnitude: f64, onset: u64, duration: u64| {
        PlantFault::new(kind, motor, 0, magnitude, onset, duration)
    };
    match spec.kind {
        RunKind::Normal => uses_motor = false,
        RunKind::Encoder
        | RunKind::EncoderZero
        | RunKind::Slip
        | RunKind::Saturation
        | RunKind::Noise => {
            let onset = onset_at(&mut rng);
            let fault = match spec.kind {
                RunKind::Encoder => PlantFault::encoder(motor, onset),
                // Mode 1: the reading drops to the home angle.
                RunKind::EncoderZero => {
                    PlantFault::new(FaultKind::EncoderFailure, motor, 1, 0.0, onset, 0)
                }
                RunKind::Slip => plant_fault(FaultKind::TendonSlip, 0.5, onset, 0),
                RunKind::Saturation => {
                    plant_fault(FaultKind::TorqueSaturation, SATURATION_LEVEL, onset, 0)
                }
                _ => plant_fault(FaultKind::NoiseBurst, 2e-3, onset, 1000),
            };
            scenario.plant_faults.push(fault);
            scenario.max_ticks = onset + AFTER_ONSET;
        }
        RunKind::Sweep => {
            uses_motor = false;
            let approach = approach_of(config, &insert, plant_seed)?;
            scenario.sweep = Some(stray_before_graze(config, &approach, &mut rng));
            scenario.max_ticks = approach.end + 500 + AFTER_ONSET;
        }
        RunKind::SweepBump => {
            uses_motor = false;
            let start = approach_of(config, &insert, plant_seed)?.start;
            let offset = 1400 + (rng.uniform() * 400.0) as u64;
            scenario.sweep = Some(SweepFault::at(start + offset));
        }
        RunKind::Oow => {
            uses_motor = false;
            let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
            scenario.task = Task::Insert(InsertTask {
                entry: [u(150.0, 170.0), u(-30.0, 30.0), u(-10.0, 10.0)],
                ..random_insert_task(config, &mut rng)
            });
            scenario.max_ticks = IDLE_BEFORE + 8000;
            let mut c = config.clone();
            c.controller.skip_workspace_check = true;
            run_config = Some(c);
        }
    }
    let cfg = run_config.as_ref().unwrap_or(config);
    let mut trajectory = Trajectory::new(STATE_LEN);
    let mut truth = Vec::new();
    let mut first_tick = None;
    let (mut onset, mut end) = (None, None);
    let mut row = [0.0; STATE_LEN];
    let mut plans = Vec::new();
    // The first row the model library refused (a non-finite value): the run fails with it.
    let mut refused: Option<(u64, String)> = None;
    let mut cause = None;
    let outcome = run_scenario(cfg, &scenario, |rec| {
        if refused.is_some() {
            return;
        }
        let r = truth.len();
        if let Some(p) = rec.new_plan {
            plans.push((r, p));
        }
        first_tick.get_or_insert(rec.tick);
        state_row(rec, &mut row);
        if let Err(e) = trajectory.push(&row) {
            refused = Some((rec.tick, e.to_string()));
            return;
        }
        truth.push(truth_row(rec));
        let active = match spec.kind {
            RunKind::Normal => false,
            // The graze: the first touch of the tissue (the surface pushes back, or the needle
            // is in it) away from the planned entry point.
            RunKind::Sweep => {
                onset.is_some()
                    || (touches_tissue(rec.truth)
                        && off_entry_line(&scenario.task, &rec.truth.needle.tip) > GRAZE_OFF_ENTRY)
            }
            RunKind::SweepBump => scenario.sweep.is_some_and(|s| {
                rec.tick >= s.onset_tick && rec.tick < s.onset_tick + s.duration_ticks
            }),
            RunKind::Oow => !plans.is_empty(),
            // A saturation acts only once a command reaches its reduced limit.
            RunKind::Saturation => rec.truth.fault_limited != 0 || onset.is_some(),
            _ => rec.truth.active_faults != 0,
        };
        if active && onset.is_none() {
            onset = Some(r);
        }
        // The Cartesian loop plans one outer period ahead: the stray acts that much earlier.
        let ahead = rec.tick + cfg.controller.outer_period_ticks as u64;
        if cause.is_none() && scenario.sweep.is_some_and(|s| s.shape(ahead) > 0.0) {
            cause = Some(r);
        }
        if !active && onset.is_some() && end.is_none() {
            end = Some(r);
        }
    })
    .map_err(|source| RunError::Simulation {
        kind: spec.kind.name(),
        seed: spec.seed,
        source,
    })?;
    if let Some((tick, detail)) = refused {
        return Err(RunError::NotFinite {
            kind: spec.kind.name(),
            seed: spec.seed,
            tick,
            detail,
        });
    }
    let rows = truth.len();
    Ok(LabeledRun {
        spec,
        trajectory,
        first_tick: first_tick.unwrap_or(0),
        truth,
        onset,
        end: onset.map(|_| end.unwrap_or(rows)),
        cause: onset.map(|o| cause.map_or(o, |c| c.min(o))),
        motor: uses_motor.then_some(motor as usize),
        completed: outcome.completed,
        plans,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_mix_is_the_papers_proportion() {
        let mix = default_event_mix(400);
        let total: usize = mix.iter().map(|m| m.1).sum();
        assert_eq!(total, 5);
        let fraction = total as f64 / (400 + total) as f64;
        assert!(
            (fraction - PAPER_EVENT_FRACTION).abs() < 0.001,
            "{fraction}"
        );
        assert_eq!(mix[0], (RunKind::Encoder, 2));
        assert_eq!(mix[2], (RunKind::Oow, 1));
        assert!(default_event_mix(10).iter().all(|m| m.1 == 0));
    }

    #[test]
    fn kinds_round_trip_through_their_names() {
        for k in RunKind::ALL {
            assert_eq!(RunKind::parse(k.name()), Some(k));
        }
        assert_eq!(RunKind::parse("bogus"), None);
    }
}
