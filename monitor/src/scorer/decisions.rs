//! The alarm decisions of the kinds other than detection: task parameters outside the
//! training envelope, invalid input, predictions, and the conditions the daemon observes
//! (model mismatch, overload). Each is latched ([`super::latch`]) into raise, update and clear.

use sabir_protocol::{ALARM_CONTRIBUTORS, AlarmKind, Cause, Severity};

use super::{AlarmEvent, PredictionInput, Scorer};

impl Scorer {
    /// Checks the task parameters of `state` against the model's training envelope: an
    /// `OutsideEnvelope` alarm (at `monitor.envelope-severity`) names the parameter furthest
    /// outside, its value (`score`) and the bound it crossed (`threshold`); it clears once the
    /// parameters are back inside (or no task runs) for `clear_after_ticks`. No allocation.
    pub(super) fn envelope_decision(&mut self, tick: u64, state: &[f64]) -> Option<AlarmEvent> {
        let violation = self.envelope.as_ref()?.check(state);
        if violation.is_some() {
            self.last_violation = violation;
        }
        let (st, id, onset) = self.outside.step(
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

    pub(super) fn invalid_decision(
        &mut self,
        invalid: bool,
        decision_tick: u64,
    ) -> Option<AlarmEvent> {
        let latched = self.invalid.step(
            &mut self.next_alarm_id,
            invalid,
            decision_tick,
            self.update_ticks,
            self.clear_ticks,
        )?;
        Some(AlarmEvent::unexplained(
            AlarmKind::InvalidSample,
            Severity::Critical,
            latched,
            decision_tick,
            f64::NAN,
            f64::NAN,
        ))
    }

    /// Feeds a prediction result (of the point `p.tick`); returns the prediction alarm
    /// decision, latched like the others.
    pub fn prediction(&mut self, p: &PredictionInput) -> Option<AlarmEvent> {
        let above = p.score >= p.threshold;
        let (state, id, onset) = self.prediction.step(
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
        let latched = latch.step(
            &mut self.next_alarm_id,
            holds,
            tick,
            self.update_ticks,
            self.clear_ticks,
        )?;
        Some(AlarmEvent::unexplained(
            kind, severity, latched, tick, score, threshold,
        ))
    }
}
