//! What the scorer hands out: alarm decisions ready to publish, what one tick did, and the
//! counters of the status stream; and what it takes in from the predictor.

use sabir_protocol::{ALARM_CONTRIBUTORS, AlarmKind, AlarmState, Cause, Severity};

/// An alarm decision, ready to publish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmEvent {
    /// Same id for the raised, updated and cleared publications of one alarm.
    pub alarm_id: u64,
    /// Kind.
    pub kind: AlarmKind,
    /// Severity.
    pub severity: Severity,
    /// Raised, updated or cleared.
    pub state: AlarmState,
    /// Tick of this decision.
    pub tick: u64,
    /// Tick at which the condition first held.
    pub onset_tick: u64,
    /// Score.
    pub score: f64,
    /// Threshold.
    pub threshold: f64,
    /// Top contributing variables (state-vector index, nats), largest first: for a detection,
    /// each variable's mean excess NLL over the smoothing window ([`crate::explanation`]).
    pub contributors: [(u16, f64); ALARM_CONTRIBUTORS],
    /// Valid contributors.
    pub contributor_count: usize,
    /// The motor or subsystem a detection points at ([`Cause::Unexplained`] for other kinds).
    pub cause: Cause,
    /// Prediction horizon in ticks (0 unless a prediction).
    pub horizon_ticks: u32,
    /// Expected time to the predicted event, s (NaN unless a prediction).
    pub lead_time_s: f64,
    /// The tip's predicted distance from its plan at the horizon, mm (NaN unless the
    /// lookahead's prediction).
    pub predicted_deviation_mm: f64,
}

/// What a latch decided: the publication's state, the alarm's id and its onset tick.
pub type Latched = (AlarmState, u64, u64);

impl AlarmEvent {
    /// An alarm that names no variable and no cause and predicts nothing (an invalid sample,
    /// stale input, a model mismatch, an overload): `latched` says which publication of which
    /// alarm it is, `tick` when it was decided, `score` and `threshold` what it reports.
    pub fn unexplained(
        kind: AlarmKind,
        severity: Severity,
        (state, alarm_id, onset_tick): Latched,
        tick: u64,
        score: f64,
        threshold: f64,
    ) -> Self {
        Self {
            alarm_id,
            kind,
            severity,
            state,
            tick,
            onset_tick,
            score,
            threshold,
            contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
            contributor_count: 0,
            cause: Cause::Unexplained,
            horizon_ticks: 0,
            lead_time_s: f64::NAN,
            predicted_deviation_mm: f64::NAN,
        }
    }
}

/// A prediction to latch into the prediction alarm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictionInput {
    /// The point's tick.
    pub tick: u64,
    /// Its score, nats.
    pub score: f64,
    /// The threshold it is compared with.
    pub threshold: f64,
    /// The horizon the score is of, ticks.
    pub horizon_ticks: usize,
    /// Predicted ticks to the event, if it is predicted.
    pub lead_ticks: Option<usize>,
    /// The alarm's severity (`monitor.prediction-severity`).
    pub severity: Severity,
    /// Variables that drive it (state index, share), largest first.
    pub contributors: [(u16, f64); ALARM_CONTRIBUTORS],
    /// Meaningful entries of `contributors`.
    pub contributor_count: usize,
    /// The tip's predicted distance from its plan at the horizon, mm (NaN if not estimated).
    pub predicted_deviation_mm: f64,
}

/// What one tick did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickResult {
    /// The transition's NLL, if scored.
    pub nll: Option<f64>,
    /// The smoothed NLL after it.
    pub smoothed: f64,
    /// Up to three alarm decisions (detection, invalid sample, task parameters outside the
    /// training envelope).
    pub alarms: [Option<AlarmEvent>; 3],
}

/// Counters for the status stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// States accepted.
    pub seen: u64,
    /// Ticks without an accepted state between accepted ones (never received, or refused).
    pub lost: u64,
    /// States refused.
    pub invalid: u64,
}
