//! What the lookahead predictor ([`models::lookahead`]) sees of SABiR: the needle tip's deviation
//! from its planned reference now, `k` ticks ahead the target, and the features it is predicted
//! from. Shared by training (the lab) and the monitor, so both compute the same numbers.
//!
//! The reference is the planned motion in force (the controller publishes each when it starts);
//! at tick `t` it is the plan's pose `t − start_tick` ticks after its start (its end pose once it
//! ended). A deviation is `tip − reference` in x, y, z (mm), the tip from the forward kinematics
//! of the encoders. Features at `t`, per set:
//!
//! | set | features |
//! |---|---|
//! | `sabir-tip-v1-full` (HS, HS10) | deviation (3); its rate: the tip's speed from the Jacobian and the joint speeds minus the reference's (3, mm/s); the Cartesian loop's command minus the reference (3: a command that leaves the plan, as a drift term does, shows here first); the estimated tissue force (3, N) |
//! | `sabir-tip-v1-hardware` (HWOnly) | deviation and its rate only (functions of the encoder and speed readings) |
//!
//! The context is the motion phase at `t` (its code, 0 idle … 8 move): each phase has its own
//! dynamics and spread (an insertion deviates under tissue forces, an approach does not).

use models::ModelKind;
use sabir_protocol::PlannedMotion;
use sabir_protocol::schema::intermediate as im;
use sabir_protocol::schema::{HARDWARE_LEN, SW_FORCE, SW_INTERMEDIATE, SW_PHASE, SW_TIP_POSE};
use sabir_protocol::trajectory::LineMotion;

/// Horizons of the lookahead, ticks (the paper's k = 100, 1000, 2000 steps of one tick).
pub const HORIZONS: [u32; 3] = [100, 1000, 2000];

/// Ticks between two prediction points, in training, calibration and online alike (a per-run
/// maximum depends on how densely a run is scored).
pub const POINT_STRIDE: usize = 10;

/// Contexts: motion phase codes 0..=8.
pub const CONTEXTS: usize = 9;

/// Targets: the tip deviation's x, y, z.
pub const TARGETS: [&str; 3] = ["tip_deviation_x", "tip_deviation_y", "tip_deviation_z"];

/// Most features of any set.
pub const MAX_FEATURES: usize = 12;

/// Which features a model's lookahead uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureSet {
    /// Hardware and software (HS, HS10).
    Full,
    /// What the hardware readings give alone (HWOnly).
    Hardware,
}

const FULL_NAMES: [&str; MAX_FEATURES] = [
    "tip_deviation_x",
    "tip_deviation_y",
    "tip_deviation_z",
    "tip_deviation_rate_x",
    "tip_deviation_rate_y",
    "tip_deviation_rate_z",
    "command_deviation_x",
    "command_deviation_y",
    "command_deviation_z",
    "force_x",
    "force_y",
    "force_z",
];

impl FeatureSet {
    /// The set a model kind uses (HWOnly sees no software state).
    pub fn for_kind(kind: ModelKind) -> Self {
        match kind {
            ModelKind::HwOnly => FeatureSet::Hardware,
            _ => FeatureSet::Full,
        }
    }

    /// The name stored in the model file.
    pub fn name(self) -> &'static str {
        match self {
            FeatureSet::Full => "sabir-tip-v1-full",
            FeatureSet::Hardware => "sabir-tip-v1-hardware",
        }
    }

    /// The set a stored name stands for.
    pub fn from_name(name: &str) -> Option<Self> {
        [FeatureSet::Full, FeatureSet::Hardware]
            .into_iter()
            .find(|s| s.name() == name)
    }

    /// Number of features.
    pub fn count(self) -> usize {
        match self {
            FeatureSet::Full => 12,
            FeatureSet::Hardware => 6,
        }
    }

    /// Feature names, in order.
    pub fn names(self) -> Vec<String> {
        FULL_NAMES[..self.count()]
            .iter()
            .map(|s| (*s).to_owned())
            .collect()
    }
}

/// A planned motion prepared for evaluating its reference at any tick (no allocation).
#[derive(Debug, Clone, Copy)]
pub struct PlanReference {
    line: LineMotion,
    start_tick: u64,
    period_s: f64,
}

impl PlanReference {
    /// The reference of `plan` at `period_s` seconds per tick.
    pub fn new(plan: &PlannedMotion, period_s: f64) -> Self {
        Self {
            line: LineMotion::from_plan(plan),
            start_tick: plan.start_tick,
            period_s,
        }
    }

    fn at_time(&self, t: f64) -> [f64; 3] {
        let p = self.line.pose_at(t.max(0.0));
        [p[0], p[1], p[2]]
    }

    /// The reference tip position at `tick`, mm.
    pub fn position(&self, tick: u64) -> [f64; 3] {
        self.at_time(tick.saturating_sub(self.start_tick) as f64 * self.period_s)
    }

    /// The reference tip velocity at `tick`, mm/s (central difference over ±1 ms).
    pub fn velocity(&self, tick: u64) -> [f64; 3] {
        let t = tick.saturating_sub(self.start_tick) as f64 * self.period_s;
        let dt = 1e-3;
        let (a, b) = (self.at_time(t - dt), self.at_time(t + dt));
        let span = t + dt - (t - dt).max(0.0);
        std::array::from_fn(|i| (b[i] - a[i]) / span)
    }
}

/// The tip's deviation from `reference` in state `row` of `tick`, mm.
pub fn deviation(row: &[f64], reference: &PlanReference, tick: u64) -> [f64; 3] {
    let r = reference.position(tick);
    std::array::from_fn(|i| row[HARDWARE_LEN + SW_TIP_POSE + i] - r[i])
}

/// The context of state `row`: its motion phase code ([`CONTEXTS`] for an unknown one).
pub fn context(row: &[f64]) -> usize {
    let phase = row[HARDWARE_LEN + SW_PHASE];
    if phase >= 0.0 && phase < CONTEXTS as f64 {
        phase as usize
    } else {
        CONTEXTS
    }
}

/// The features of `set` for state `row` of `tick` under `reference`, into `out[..set.count()]`.
pub fn features(
    set: FeatureSet,
    row: &[f64],
    reference: &PlanReference,
    tick: u64,
    out: &mut [f64],
) {
    let r = reference.position(tick);
    let e: [f64; 3] = std::array::from_fn(|i| row[HARDWARE_LEN + SW_TIP_POSE + i] - r[i]);
    let v_ref = reference.velocity(tick);
    let jacobian = HARDWARE_LEN + SW_INTERMEDIATE + im::JACOBIAN;
    let speeds = &row[5..10];
    for i in 0..3 {
        out[i] = e[i];
        let tip_speed: f64 = (0..5).map(|j| row[jacobian + i * 5 + j] * speeds[j]).sum();
        out[3 + i] = tip_speed - v_ref[i];
    }
    if set == FeatureSet::Full {
        let command = HARDWARE_LEN + SW_INTERMEDIATE + im::CARTESIAN_COMMAND;
        for i in 0..3 {
            out[6 + i] = row[command + i] - r[i];
            out[9 + i] = row[HARDWARE_LEN + SW_FORCE + i];
        }
    }
}
