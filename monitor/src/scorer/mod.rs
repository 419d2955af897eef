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
//!
//! One type, in parts: `outputs` what it hands out (alarm decisions, a tick's result,
//! counters), `latch` the raise / update / clear state machine every alarm kind shares,
//! `detection` the detection condition's statistics, their margin and the raised alarm's
//! cause, `decisions` the alarms of the other kinds.

mod decisions;
mod detection;
mod latch;
mod outputs;

use models::DbnModel;
use models::compiled::CompiledModel;
use models::envelope::{Envelope, Violation};
use models::group_cusum::{GroupCrossing, GroupCusum};
use models::rate_check::{RateCheck, RateCheckState, RateCrossing};
use models::relation_check::{RelationCheck, RelationCheckState, RelationCrossing};
use models::schema::Group;
use models::smoothing::Smoother;
use sabir_config::MonitorConfig;
use sabir_protocol::{AlarmKind, AlarmState, MAX_TICK_STEP, Severity};

use crate::contact_check::{ContactBreach, ContactCheck};
use crate::explanation::{Explanation, WindowedExcess, explain};
use latch::Latch;

pub use crate::arming::{ScorerError, arming_threshold};
pub use outputs::{AlarmEvent, Counters, Latched, PredictionInput, TickResult};

/// Values beyond this magnitude are refused as invalid (no SABiR variable comes near it).
pub const ABSURD: f64 = 1e9;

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
        if let Some((st, id, onset)) = self.detection.step(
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
                self.explain_raise();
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

    /// The newest accepted state, from the history.
    pub(super) fn last_state(&self) -> Option<&[f64]> {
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
        if self.detection.is_active() {
            b |= 1 << AlarmKind::Detection as u32;
        }
        if self.invalid.is_active() {
            b |= 1 << AlarmKind::InvalidSample as u32;
        }
        if self.prediction.is_active() {
            b |= 1 << AlarmKind::Prediction as u32;
        }
        if self.mismatch.is_active() {
            b |= 1 << AlarmKind::ModelMismatch as u32;
        }
        if self.overload.is_active() {
            b |= 1 << AlarmKind::MonitorOverload as u32;
        }
        if self.outside.is_active() {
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
}
