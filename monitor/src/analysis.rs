//! The monitor's one scoring path: what happens to a state vector once it exists, whether it
//! came live over iceoryx2 (`monitor run`) or from a recording (`monitor replay`). The
//! [`Scorer`] scores it and decides detection, invalid-sample and envelope alarms; the
//! lookahead predictor ([`Foresight`]) assesses it under the plan in force every
//! [`POINT_STRIDE`] ticks and the prediction alarm is latched; the flight recorder keeps it and
//! says when an incident file is due. What only the live daemon can see (stale input, overload,
//! samples of another protocol, refused publishers) stays in `daemon/run.rs`.
//!
//! After construction [`Analysis::step`] allocates nothing, except the one incident snapshot an
//! alarm hands off.

use models::DbnModel;
use sabir_config::MonitorConfig;
use sabir_protocol::{AlarmState, PlannedMotion, Severity};
use tracing::warn;

use crate::foresight::{Foresight, ForesightError};
use crate::predictor::Prediction;
use crate::recorder::{FlightRecorder, IncidentSnapshot};
use crate::scorer::{AlarmEvent, Scorer, ScorerError};
use crate::tip_lookahead::POINT_STRIDE;

/// Why an analysis cannot start: the model cannot be armed, or its lookahead predictor cannot
/// be used while prediction is on.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The scorer refuses the model as configured (uncalibrated, non-finite threshold, ...).
    #[error(transparent)]
    Scorer(#[from] ScorerError),
    /// Prediction is on but the model's lookahead predictor cannot be used.
    #[error("{0} (or set monitor.lookahead-prediction = false)")]
    Foresight(#[from] ForesightError),
}

/// What one state did.
#[derive(Debug, Default)]
pub struct Step {
    /// The transition's NLL, if it was scored.
    pub nll: Option<f64>,
    /// The smoothed NLL after it.
    pub smoothed: f64,
    /// Whether the state was accepted (an invalid one is alarmed but is not input: it neither
    /// advances the clock nor counts as fresh).
    pub accepted: bool,
    /// Alarm decisions: detection, invalid sample, outside the envelope, prediction.
    pub alarms: [Option<AlarmEvent>; 4],
    /// The lookahead's prediction at this state and the threshold of the horizon it reports,
    /// if it made one.
    pub prediction: Option<(Prediction, f64)>,
    /// An incident file due now: hand it to the writer.
    pub incident: Option<IncidentSnapshot>,
}

/// The scorer, the lookahead predictor, the plan in force and the flight recorder.
pub struct Analysis {
    scorer: Scorer,
    foresight: Option<Foresight>,
    prediction_severity: Severity,
    plan: Option<PlannedMotion>,
    recorder: Option<FlightRecorder>,
    newest_tick: u64,
}

impl Analysis {
    /// The analysis of `model` with the settings of `config` at a tick period of `period_ns`:
    /// detection always (refused unless it can be armed), the lookahead predictor when
    /// `monitor.lookahead-prediction` is on and the model has one, and a flight recorder of the
    /// configured length when `recorder` is set. Alarm ids start at `first_alarm_id`.
    pub fn new(
        model: DbnModel,
        config: &MonitorConfig,
        period_ns: u64,
        first_alarm_id: u64,
        recorder: bool,
    ) -> Result<Self, AnalysisError> {
        let foresight = if config.lookahead_prediction {
            Foresight::of_model(&model)
        } else {
            Ok(None)
        };
        // Detection's refusals first (an uncalibrated model says so), then prediction's.
        let scorer = Scorer::new(model, config, period_ns, first_alarm_id)?;
        let foresight = foresight?;
        let width = scorer.model().width();
        Ok(Self {
            scorer,
            foresight,
            prediction_severity: config.prediction_severity,
            plan: None,
            recorder: recorder.then(|| {
                FlightRecorder::new(width, config.recorder_ticks, config.incident_post_ticks)
            }),
            newest_tick: 0,
        })
    }

    /// The scorer (its threshold, counters, latches).
    pub fn scorer(&self) -> &Scorer {
        &self.scorer
    }

    /// The scorer, for the conditions only the live daemon observes.
    pub fn scorer_mut(&mut self) -> &mut Scorer {
        &mut self.scorer
    }

    /// Whether the lookahead predictor runs.
    pub fn predicts(&self) -> bool {
        self.foresight.is_some()
    }

    /// The plan in force.
    pub fn plan(&self) -> Option<&PlannedMotion> {
        self.plan.as_ref()
    }

    /// Puts `plan` in force from the next state on.
    pub fn set_plan(&mut self, plan: PlannedMotion) {
        self.plan = Some(plan);
    }

    /// The newest accepted tick (0 before any).
    pub fn newest_tick(&self) -> u64 {
        self.newest_tick
    }

    /// Says that the plant held an earlier motor command over the period before the next state
    /// ([`Scorer::note_held_command`]).
    pub fn note_held_command(&mut self) {
        self.scorer.note_held_command();
    }

    /// Processes the state vector of `tick`. No allocation but a due incident's snapshot.
    pub fn step(&mut self, tick: u64, state: &[f64]) -> Step {
        let r = self.scorer.process(tick, state);
        let accepted = self.scorer.last_tick() == Some(tick);
        if accepted {
            self.newest_tick = tick;
        }
        let mut step = Step {
            nll: r.nll,
            smoothed: r.smoothed,
            accepted,
            alarms: [r.alarms[0], r.alarms[1], r.alarms[2], None],
            prediction: None,
            incident: None,
        };
        if accepted
            && tick.is_multiple_of(POINT_STRIDE as u64)
            && let (Some(f), Some(plan)) = (&mut self.foresight, &self.plan)
        {
            let point = f.point(tick, state, plan, self.prediction_severity);
            step.prediction = point.prediction.map(|p| (p, point.input.threshold));
            if let Some(e) = self.scorer.prediction(&point.input) {
                if e.state == AlarmState::Raised {
                    warn!(
                        tick,
                        horizon_ticks = point.input.horizon_ticks,
                        predicted_deviation_mm = point.input.predicted_deviation_mm,
                        "prediction: the tip is predicted to leave its planned path"
                    );
                }
                step.alarms[3] = Some(e);
            }
        }
        if let Some(rec) = &mut self.recorder {
            rec.record(
                tick,
                state,
                r.nll.unwrap_or(f64::NAN),
                r.smoothed,
                self.scorer.per_variable(),
            );
            for e in step.alarms.iter().flatten() {
                if e.state == AlarmState::Raised {
                    rec.alarm(e);
                }
            }
            step.incident = rec.due(self.newest_tick);
        }
        step
    }

    /// Notes an alarm raised outside [`Self::step`] (stale input) and, since no more ticks may
    /// come to close it, returns the incident the recorder holds now.
    pub fn incident_now(&mut self, alarm: &AlarmEvent) -> Option<IncidentSnapshot> {
        let rec = self.recorder.as_mut()?;
        rec.alarm(alarm);
        rec.due(u64::MAX)
    }

    /// The incident still pending at the end of the input, if any.
    pub fn finish(&mut self) -> Option<IncidentSnapshot> {
        self.recorder.as_mut()?.due(u64::MAX)
    }
}
