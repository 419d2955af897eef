//! The monitor's pure core: joins nothing and knows no IPC. It takes one state vector per tick,
//! scores the transition from the state `lag` ticks earlier with the model, keeps the smoothed
//! NLL, and decides alarms: detection (smoothed score at or above the threshold, a group's
//! CUSUM of its excess NLL beyond the group's threshold, [`models::group_cusum`], or a joint's
//! encoder parting from its tachometer, [`models::rate_check`]; explained by
//! [`crate::explanation`] either way), invalid samples (non-finite or absurd values, ticks going backwards
//! or jumping ahead) and task parameters outside the model's training envelope
//! ([`models::envelope`]). Alarms are latched per kind: one
//! event gives one `Raised`, `Updated` every `alarm_update_ticks`, and `Cleared` when the
//! condition has been gone for `clear_after_ticks`. After construction nothing allocates.

use models::DbnModel;
use models::compiled::CompiledModel;
use models::envelope::{Envelope, Violation};
use models::group_cusum::{GroupCrossing, GroupCusum};
use models::rate_check::{RateCheck, RateCheckState, RateCrossing};
use models::relation_check::{RelationCheck, RelationCheckState, RelationCrossing};
use models::schema::Group;
use models::smoothing::Smoother;
use sabir_config::MonitorConfig;
use sabir_protocol::{ALARM_CONTRIBUTORS, AlarmKind, AlarmState, Cause, MAX_TICK_STEP, Severity};

use crate::contact_check::{ContactBreach, ContactCheck};
use crate::explanation::{Explanation, WindowedExcess, explain};

pub use crate::arming::{ScorerError, arming_threshold};

/// Values beyond this magnitude are refused as invalid (no SABiR variable comes near it).
pub const ABSURD: f64 = 1e9;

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

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Latch {
    active: Option<(u64, u64)>,
    last_publish: u64,
    below_since: Option<u64>,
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

/// The scorer.
#[derive(Debug, Clone)]
pub struct Scorer {
    model: DbnModel,
    /// The model's CPDs packed for the per-tick scoring (cold caches cost a third as much).
    packed: CompiledModel,
    threshold: f64,
    period_s: f64,
    /// Which variables the model predicts (the others' NLL terms are always 0).
    predicted: Vec<bool>,
    severity: Severity,
    update_ticks: u64,
    clear_ticks: u64,
    width: usize,
    lag: usize,
    history: Vec<f64>,
    history_tick: Vec<Option<u64>>,
    per_var: Vec<f64>,
    excess: Vec<f64>,
    window_excess: WindowedExcess,
    detection_why: Explanation,
    smoother: Smoother,
    last_tick: Option<u64>,
    next_alarm_id: u64,
    detection: Latch,
    invalid: Latch,
    prediction: Latch,
    mismatch: Latch,
    overload: Latch,
    envelope: Option<Envelope>,
    envelope_severity: Severity,
    outside: Latch,
    last_violation: Option<Violation>,
    cusum: Option<GroupCusum>,
    cusum_state: Vec<f64>,
    cusum_crossing: Option<GroupCrossing>,
    /// Transitions the CUSUMs wait after a task boundary before they accumulate again.
    cusum_hold: usize,
    /// The model's task-parameter variables: a change of any is a task boundary.
    parameter_vars: Vec<usize>,
    /// The smoothing window, transitions.
    window: usize,
    /// The model's rate checks and their running residuals, when on.
    rate: Option<(RateCheck, RateCheckState)>,
    rate_crossing: Option<RateCrossing>,
    /// The model's relation checks (each motor's drive) and their running means, when on.
    relation: Option<(RelationCheck, RelationCheckState)>,
    relation_crossing: Option<RelationCrossing>,
    /// The next state's plant held an earlier motor command ([`Scorer::note_held_command`]).
    command_held: bool,
    /// The contact check, when on and the model has the software state.
    contact: Option<ContactCheck>,
    contact_breach: Option<ContactBreach>,
    counters: Counters,
}

/// What a scorer is built with besides its model.
struct Settings {
    threshold: f64,
    period_ns: u64,
    window: usize,
    severity: Severity,
    update_ticks: u64,
    clear_ticks: u64,
    first_alarm_id: u64,
    /// Check the model's envelope, at this severity.
    envelope: Option<Severity>,
    /// Run the model's per-group CUSUMs.
    cusum: bool,
    /// Run the model's rate checks.
    rate_check: bool,
    /// Run the model's relation checks.
    relation_check: bool,
    /// The contact check's depth tolerance, mm (0: off), and its distance from the line.
    contact_check_mm: f64,
    contact_off_line_mm: f64,
}

impl Scorer {
    /// A scorer for `model` with the settings of `config` (its threshold overrides the model's)
    /// at a tick period of `period_ns`; refused unless it can be armed ([`arming_threshold`]).
    pub fn new(
        model: DbnModel,
        config: &MonitorConfig,
        period_ns: u64,
        first_alarm_id: u64,
    ) -> Result<Self, ScorerError> {
        let threshold = arming_threshold(&model, config, period_ns)?;
        Ok(Self::build(
            model,
            Settings {
                threshold,
                period_ns,
                window: config.window,
                severity: config.detection_severity,
                update_ticks: config.alarm_update_ticks,
                clear_ticks: config.clear_after_ticks,
                first_alarm_id,
                envelope: Some(config.envelope_severity),
                cusum: config.group_cusum,
                rate_check: config.rate_check,
                relation_check: config.drive_check,
                contact_check_mm: config.contact_check_mm,
                contact_off_line_mm: config.contact_off_line_mm,
            },
        ))
    }

    /// A scorer of `model` with a `window`-transition smoother that decides no detection (its
    /// threshold is +∞) and checks no envelope: the evaluation's scoring of simulated runs, which
    /// draws its own thresholds from the ROC, through the same scoring and smoothing code as the
    /// daemon. The daemon never builds one ([`Scorer::new`] refuses what cannot alarm).
    pub fn for_evaluation(model: DbnModel, window: usize) -> Self {
        let period_ns = model.tick_period_ns;
        Self::build(
            model,
            Settings {
                threshold: f64::INFINITY,
                period_ns,
                window,
                severity: Severity::Critical,
                update_ticks: u64::MAX,
                clear_ticks: u64::MAX,
                first_alarm_id: 1,
                envelope: None,
                cusum: false,
                rate_check: false,
                relation_check: false,
                contact_check_mm: 0.0,
                contact_off_line_mm: f64::INFINITY,
            },
        )
    }

    fn build(model: DbnModel, s: Settings) -> Self {
        let width = model.width();
        let lag = model.lag();
        let cusum = model.group_cusum.clone().filter(|_| s.cusum);
        Self {
            threshold: s.threshold,
            period_s: s.period_ns as f64 * 1e-9,
            predicted: model.cpds.iter().map(Option::is_some).collect(),
            severity: s.severity,
            update_ticks: s.update_ticks,
            clear_ticks: s.clear_ticks,
            width,
            lag,
            history: vec![0.0; width * (lag + 1)],
            history_tick: vec![None; lag + 1],
            per_var: vec![0.0; width],
            excess: vec![0.0; width],
            window_excess: WindowedExcess::new(width, s.window),
            detection_why: explain(&[], &[]),
            smoother: Smoother::new(s.window),
            last_tick: None,
            next_alarm_id: s.first_alarm_id,
            detection: Latch::default(),
            invalid: Latch::default(),
            prediction: Latch::default(),
            mismatch: Latch::default(),
            overload: Latch::default(),
            envelope: s.envelope.and(model.envelope.clone()),
            envelope_severity: s.envelope.unwrap_or(Severity::Warning),
            outside: Latch::default(),
            last_violation: None,
            cusum_state: vec![0.0; cusum.as_ref().map_or(0, |c| c.groups.len())],
            cusum,
            cusum_crossing: None,
            cusum_hold: 0,
            parameter_vars: model
                .schema
                .variables
                .iter()
                .enumerate()
                .filter(|(_, v)| v.group == Group::Parameter)
                .map(|(i, _)| i)
                .collect(),
            window: s.window,
            rate: model.rate_check.clone().filter(|_| s.rate_check).map(|c| {
                let state = RateCheckState::new(&c);
                (c, state)
            }),
            rate_crossing: None,
            relation: model
                .relation_check
                .clone()
                .filter(|_| s.relation_check)
                .map(|c| {
                    let state = RelationCheckState::new(&c);
                    (c, state)
                }),
            relation_crossing: None,
            command_held: false,
            contact: ContactCheck::for_model(&model, s.contact_check_mm, s.contact_off_line_mm),
            contact_breach: None,
            counters: Counters::default(),
            packed: CompiledModel::new(&model),
            model,
        }
    }

    /// What the detection condition holds for this model and configuration, for the start-up
    /// log: the smoothed NLL always, then each armed check.
    pub fn detectors(&self) -> Vec<&'static str> {
        let mut d = vec!["smoothed NLL"];
        if self.cusum.is_some() {
            d.push("per-group CUSUMs");
        }
        if self.rate.is_some() {
            d.push("rate checks");
        }
        if self.relation.is_some() {
            d.push("drive checks");
        }
        if self.contact.is_some() {
            d.push("contact check");
        }
        d
    }

    /// The group whose CUSUM is beyond its threshold after the last transition, if any
    /// ([`models::group_cusum`]; never for a model without them).
    pub fn cusum_crossing(&self) -> Option<GroupCrossing> {
        self.cusum_crossing
    }

    /// The rate check beyond its threshold after the last state, if any
    /// ([`models::rate_check`]; never for a model without them).
    pub fn rate_crossing(&self) -> Option<RateCrossing> {
        self.rate_crossing
    }

    /// The relation check (a motor's drive) beyond its threshold after the last state, if any
    /// ([`models::relation_check`]; never for a model without them).
    pub fn relation_crossing(&self) -> Option<RelationCrossing> {
        self.relation_crossing
    }

    /// Says that the plant held an earlier motor command over the period before the next state
    /// (its hardware sample's `applied_command_tick` is not the tick before: the command was
    /// late). The drive checks leave that state's residual out: the current follows a voltage
    /// other than the one the state holds. For the next [`Scorer::process`] only.
    pub fn note_held_command(&mut self) {
        self.command_held = true;
    }

    /// The contact check beyond its tolerance at the last state, if any
    /// ([`crate::contact_check`]; never when it is off or the model has no software state).
    pub fn contact_breach(&self) -> Option<ContactBreach> {
        self.contact_breach
    }

    /// Whether the detection condition holds after the last state: the smoothed NLL at or
    /// above its threshold (window full), a group's CUSUM, a rate check or a relation check
    /// beyond its threshold, or the needle in the tissue before insertion or off its planned line. What
    /// the latch raises, updates and clears on.
    pub fn detection_condition(&self) -> bool {
        (self.smoother.is_warm() && self.smoother.mean() >= self.threshold)
            || self.cusum_crossing.is_some()
            || self.rate_crossing.is_some()
            || self.relation_crossing.is_some()
            || self.contact_breach.is_some()
    }

    /// How far the detection condition is from holding after the last state, on one scale
    /// for every statistic it reads: 1 at each one's threshold, the largest of them (the
    /// condition holds exactly when this is at least 1, ties at a threshold aside). NaN before
    /// the window is full. What a ROC of the monitor's whole detector ranks: scaling every
    /// threshold by one factor.
    ///
    /// The CUSUMs, rate checks, drive checks and the contact check are each their statistic
    /// over its threshold. The smoothed NLL has no zero to divide by (it is a log density), so
    /// it is measured from the window's expected NLL `E` (the smoothed NLL less the window's
    /// summed excess, [`Self::window_excess`]): `(smoothed − E) / (threshold − E)`, which is 1
    /// at the threshold and 0 where the window scores as the model expects. No allocation.
    pub fn detection_margin(&mut self) -> f64 {
        if !self.smoother.is_warm() {
            return f64::NAN;
        }
        let smoothed = self.smoother.mean();
        let excess: f64 = self.window_excess.means().iter().sum();
        let expected = smoothed - excess;
        let room = self.threshold - expected;
        let mut margin = if room > 0.0 {
            excess / room
        } else if smoothed >= self.threshold {
            f64::INFINITY
        } else {
            0.0
        };
        if let Some(c) = &self.cusum {
            margin = margin.max(c.largest_ratio(&self.cusum_state));
        }
        if let Some((check, state)) = &self.rate {
            margin = margin.max(state.largest_ratio(check));
        }
        if let Some((check, state)) = &self.relation {
            margin = margin.max(state.largest_ratio(check));
        }
        if let (Some(c), Some(state)) = (&self.contact, self.last_state()) {
            margin = margin.max(c.ratio(state));
        }
        margin
    }

    /// The newest accepted state, from the history.
    fn last_state(&self) -> Option<&[f64]> {
        let tick = self.last_tick?;
        let slot = (tick % (self.lag as u64 + 1)) as usize;
        Some(&self.history[slot * self.width..(slot + 1) * self.width])
    }

    /// Whether the smoothing window is full (a detection can be decided).
    pub fn is_warm(&self) -> bool {
        self.smoother.is_warm()
    }

    /// The threshold in use.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// The current smoothed score.
    pub fn smoothed(&self) -> f64 {
        self.smoother.mean()
    }

    /// The newest accepted tick: the monitor's clock (invalid samples never move it).
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// Counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The kinds latched now, one bit per kind.
    pub fn active_bits(&self) -> u32 {
        let mut b = 0;
        if self.detection.active.is_some() {
            b |= 1 << AlarmKind::Detection as u32;
        }
        if self.invalid.active.is_some() {
            b |= 1 << AlarmKind::InvalidSample as u32;
        }
        if self.prediction.active.is_some() {
            b |= 1 << AlarmKind::Prediction as u32;
        }
        if self.mismatch.active.is_some() {
            b |= 1 << AlarmKind::ModelMismatch as u32;
        }
        if self.overload.active.is_some() {
            b |= 1 << AlarmKind::MonitorOverload as u32;
        }
        if self.outside.active.is_some() {
            b |= 1 << AlarmKind::OutsideEnvelope as u32;
        }
        b
    }

    /// The per-variable NLL terms of the last scored transition.
    pub fn per_variable(&self) -> &[f64] {
        &self.per_var
    }

    /// The model.
    pub fn model(&self) -> &DbnModel {
        &self.model
    }

    /// Each variable's mean excess NLL over the smoothing window (what a detection's
    /// explanation ranks). No allocation.
    pub fn window_excess(&mut self) -> &[f64] {
        self.window_excess.means()
    }

    fn latch(
        latch: &mut Latch,
        next_id: &mut u64,
        condition: bool,
        tick: u64,
        update_ticks: u64,
        clear_ticks: u64,
    ) -> Option<(AlarmState, u64, u64)> {
        match (latch.active, condition) {
            (None, true) => {
                let id = *next_id;
                *next_id += 1;
                latch.active = Some((id, tick));
                latch.last_publish = tick;
                latch.below_since = None;
                Some((AlarmState::Raised, id, tick))
            }
            (Some((id, onset)), true) => {
                latch.below_since = None;
                if tick >= latch.last_publish + update_ticks {
                    latch.last_publish = tick;
                    Some((AlarmState::Updated, id, onset))
                } else {
                    None
                }
            }
            (Some((id, onset)), false) => {
                let since = *latch.below_since.get_or_insert(tick);
                if tick >= since + clear_ticks {
                    latch.active = None;
                    latch.below_since = None;
                    Some((AlarmState::Cleared, id, onset))
                } else {
                    None
                }
            }
            (None, false) => None,
        }
    }

    /// Processes the state vector of `tick`. No allocation.
    pub fn process(&mut self, tick: u64, state: &[f64]) -> TickResult {
        let mut result = TickResult {
            smoothed: self.smoother.mean(),
            ..TickResult::default()
        };
        let bad_value =
            state.len() != self.width || state.iter().any(|v| !v.is_finite() || v.abs() > ABSURD);
        let backwards = self.last_tick.is_some_and(|t| tick <= t);
        let jump = self
            .last_tick
            .is_some_and(|t| tick.saturating_sub(t) > MAX_TICK_STEP);
        let invalid = bad_value || backwards || jump;
        // An invalid sample's own tick cannot be trusted (it may be forged or garbage): the
        // decision is made at the newest accepted tick, and the alarm carries that.
        let decision_tick = if invalid {
            self.last_tick.unwrap_or(0)
        } else {
            tick
        };
        result.alarms[1] = self.invalid_decision(invalid, decision_tick);
        if invalid {
            self.counters.invalid += 1;
            self.command_held = false;
            return result;
        }
        if let Some(t) = self.last_tick {
            self.counters.lost += tick - t - 1;
        }
        // The rate checks integrate over consecutive ticks: after a gap, a new window.
        if let Some((check, state_of)) = &mut self.rate {
            if self.last_tick.is_none_or(|t| tick != t + 1) {
                state_of.reset();
            }
            self.rate_crossing = state_of.step(check, state);
        }
        // So do the relation checks (their lagged inputs and their window).
        if let Some((check, state_of)) = &mut self.relation {
            if self.last_tick.is_none_or(|t| tick != t + 1) {
                state_of.reset();
            }
            self.relation_crossing = if self.command_held {
                state_of.skip(check, state)
            } else {
                state_of.step(check, state)
            };
        }
        self.command_held = false;
        self.contact_breach = self.contact.and_then(|c| c.check(state));
        self.last_tick = Some(tick);
        self.counters.seen += 1;
        let slots = self.lag + 1;
        let slot = (tick % slots as u64) as usize;
        let prev_slot = ((tick + slots as u64 - self.lag as u64) % slots as u64) as usize;
        self.history[slot * self.width..(slot + 1) * self.width].copy_from_slice(state);
        self.history_tick[slot] = Some(tick);
        if tick >= self.lag as u64 && self.history_tick[prev_slot] == Some(tick - self.lag as u64) {
            let prev = &self.history[prev_slot * self.width..(prev_slot + 1) * self.width];
            let nll =
                self.packed
                    .score_with_excess(prev, state, &mut self.per_var, &mut self.excess);
            if nll.is_finite() {
                result.nll = Some(nll);
                result.smoothed = self.smoother.push(nll);
                self.window_excess.push(&self.excess);
                // The CUSUMs were calibrated on runs of one task each, from each run's first
                // full window on. A service runs task after task: a change of the task
                // parameters starts a new run for them (accumulators emptied, a window's
                // warm-up again), or the first transitions of every new task, which no
                // calibration run contains, would accumulate into a false alarm.
                if let Some(c) = &self.cusum {
                    let boundary = self
                        .parameter_vars
                        .iter()
                        .any(|&i| prev[i].to_bits() != state[i].to_bits());
                    if boundary {
                        self.cusum_state.fill(0.0);
                        self.cusum_crossing = None;
                        self.cusum_hold = self.window.saturating_sub(1);
                    } else if self.cusum_hold > 0 {
                        self.cusum_hold -= 1;
                    } else if self.smoother.is_warm() {
                        self.cusum_crossing = c.step(&self.excess, &mut self.cusum_state);
                    }
                }
            }
        }
        result.alarms[2] = self.envelope_decision(tick, state);
        let above = self.detection_condition();
        if let Some((st, id, onset)) = Self::latch(
            &mut self.detection,
            &mut self.next_alarm_id,
            above,
            tick,
            self.update_ticks,
            self.clear_ticks,
        ) {
            // The explanation is the window's at the raise: what crossed the threshold. Later
            // windows hold the consequences too (the controller fights the fault, the other
            // motors follow, the tissue pushes back), so updates and the clear repeat it.
            if st == AlarmState::Raised {
                // Whichever statistic raised it. Not the group whose CUSUM crossed first: the
                // kinematics' CUSUM (every encoder feeds the tip and Jacobian) often crosses
                // before the faulted motor's, and the window's excess named the faulted motor
                // in 78 of 86 motor-fault detections against 53 (docs/results.md).
                self.detection_why = explain(self.window_excess.means(), &self.predicted);
                // A task whose parameters are outside the training envelope (its alarm is
                // raised): the model has never seen where its targets take the robot, and the
                // window's excess is the motors driven there (out of reach, into their limits),
                // not a motor's fault: the kinematics...
                if self.outside.active.is_some() {
                    self.detection_why.cause = Cause::Kinematics;
                }
                // ...and the needle in the tissue before insertion or off its line is needle
                // and tissue, whatever else the window holds...
                if self.contact_breach.is_some() {
                    self.detection_why.cause = Cause::NeedleTissue;
                }
                // ...unless a motor's drive breaks its electrical relation (current against
                // voltage and speed, which no load changes): that motor...
                if let Some(c) = self.relation_crossing
                    && let Some(cause) = Cause::from_raw(c.tag)
                {
                    self.detection_why.cause = cause;
                }
                // ...unless a joint's encoder parts from its tachometer at once: the sensors
                // disagree on that motor directly, and a broken encoder moves the tip the
                // kinematics compute (off the line, into the tissue) with it.
                if let Some(c) = self.rate_crossing
                    && let Some(cause) = Cause::from_raw(c.tag)
                {
                    self.detection_why.cause = cause;
                }
            }
            let why = self.detection_why;
            result.alarms[0] = Some(AlarmEvent {
                alarm_id: id,
                kind: AlarmKind::Detection,
                severity: self.severity,
                state: st,
                tick,
                onset_tick: onset,
                score: result.smoothed,
                threshold: self.threshold,
                contributors: why.contributors,
                contributor_count: why.count,
                cause: why.cause,
                horizon_ticks: 0,
                lead_time_s: f64::NAN,
                predicted_deviation_mm: f64::NAN,
            });
        }
        result
    }

    /// Checks the task parameters of `state` against the model's training envelope: an
    /// `OutsideEnvelope` alarm (at `monitor.envelope-severity`) names the parameter furthest
    /// outside, its value (`score`) and the bound it crossed (`threshold`); it clears once the
    /// parameters are back inside (or no task runs) for `clear_after_ticks`. No allocation.
    fn envelope_decision(&mut self, tick: u64, state: &[f64]) -> Option<AlarmEvent> {
        let violation = self.envelope.as_ref()?.check(state);
        if violation.is_some() {
            self.last_violation = violation;
        }
        let (st, id, onset) = Self::latch(
            &mut self.outside,
            &mut self.next_alarm_id,
            violation.is_some(),
            tick,
            self.update_ticks,
            self.clear_ticks,
        )?;
        let v = self.last_violation?;
        let mut contributors = [(0u16, 0.0); ALARM_CONTRIBUTORS];
        contributors[0] = (v.variable, v.spans_outside);
        Some(AlarmEvent {
            alarm_id: id,
            kind: AlarmKind::OutsideEnvelope,
            severity: self.envelope_severity,
            state: st,
            tick,
            onset_tick: onset,
            score: v.value,
            threshold: v.bound,
            contributors,
            contributor_count: 1,
            cause: Cause::Plan,
            horizon_ticks: 0,
            lead_time_s: f64::NAN,
            predicted_deviation_mm: f64::NAN,
        })
    }

    /// Refuses `count` inputs that never became a state vector: samples from a publisher that is
    /// not the topic's writer, or hardware samples whose tick goes back or jumps. Counted and
    /// alarmed as an invalid sample at the newest accepted tick, like an invalid state.
    pub fn invalid_input(&mut self, count: u64) -> Option<AlarmEvent> {
        self.counters.invalid += count;
        self.invalid_decision(true, self.last_tick.unwrap_or(0))
    }

    fn invalid_decision(&mut self, invalid: bool, decision_tick: u64) -> Option<AlarmEvent> {
        let (st, id, onset) = Self::latch(
            &mut self.invalid,
            &mut self.next_alarm_id,
            invalid,
            decision_tick,
            self.update_ticks,
            self.clear_ticks,
        )?;
        Some(AlarmEvent {
            alarm_id: id,
            kind: AlarmKind::InvalidSample,
            severity: Severity::Critical,
            state: st,
            tick: decision_tick,
            onset_tick: onset,
            score: f64::NAN,
            threshold: f64::NAN,
            contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
            contributor_count: 0,
            cause: Cause::Unexplained,
            horizon_ticks: 0,
            lead_time_s: f64::NAN,
            predicted_deviation_mm: f64::NAN,
        })
    }

    /// Feeds a prediction result (of the point `p.tick`); returns the prediction alarm
    /// decision, latched like the others.
    pub fn prediction(&mut self, p: &PredictionInput) -> Option<AlarmEvent> {
        let above = p.score >= p.threshold;
        let (state, id, onset) = Self::latch(
            &mut self.prediction,
            &mut self.next_alarm_id,
            above,
            p.tick,
            self.update_ticks,
            self.clear_ticks,
        )?;
        Some(AlarmEvent {
            alarm_id: id,
            kind: AlarmKind::Prediction,
            severity: p.severity,
            state,
            tick: p.tick,
            onset_tick: onset,
            score: p.score,
            threshold: p.threshold,
            contributors: p.contributors,
            contributor_count: p.contributor_count,
            cause: Cause::Unexplained,
            horizon_ticks: p.horizon_ticks as u32,
            lead_time_s: p.lead_ticks.map_or(f64::NAN, |t| t as f64 * self.period_s),
            predicted_deviation_mm: p.predicted_deviation_mm,
        })
    }

    /// Latches a condition the daemon observes about its input or itself: `ModelMismatch`
    /// (samples of another protocol version or kind: data this model cannot be vouched for on;
    /// critical) or `MonitorOverload` (samples scored late; a warning). `score` and `threshold`
    /// are what the alarm reports (e.g. the latency and its limit in ms).
    pub fn condition(
        &mut self,
        kind: AlarmKind,
        holds: bool,
        tick: u64,
        score: f64,
        threshold: f64,
    ) -> Option<AlarmEvent> {
        let (latch, severity) = match kind {
            AlarmKind::ModelMismatch => (&mut self.mismatch, Severity::Critical),
            AlarmKind::MonitorOverload => (&mut self.overload, Severity::Warning),
            _ => return None,
        };
        let (state, id, onset) = Self::latch(
            latch,
            &mut self.next_alarm_id,
            holds,
            tick,
            self.update_ticks,
            self.clear_ticks,
        )?;
        Some(AlarmEvent {
            alarm_id: id,
            kind,
            severity,
            state,
            tick,
            onset_tick: onset,
            score,
            threshold,
            contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
            contributor_count: 0,
            cause: Cause::Unexplained,
            horizon_ticks: 0,
            lead_time_s: f64::NAN,
            predicted_deviation_mm: f64::NAN,
        })
    }
}
