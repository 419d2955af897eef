//! Online prediction with the model's lookahead predictor: at a point (every
//! [`crate::tip_lookahead::POINT_STRIDE`] ticks with a plan in force and a motion in progress;
//! the lab scores idle points too, so its calibration covers a superset) each horizon's score is
//! compared with that horizon's calibrated threshold; the shortest horizon at or above its
//! threshold is the predicted time to the event, and the features that drive its score name the
//! variables of the alarm. A few hundred multiply-adds, no allocation: it runs on the scoring
//! loop itself, no worker thread.

use models::DbnModel;
use models::compiled_lookahead::CompiledLookahead;
use models::lookahead::Lookahead;
use sabir_protocol::schema::intermediate as im;
use sabir_protocol::schema::{HARDWARE_LEN, SW_FORCE, SW_INTERMEDIATE, SW_PHASE, SW_TIP_POSE};
use sabir_protocol::{ALARM_CONTRIBUTORS, PlannedMotion, Severity};

use crate::predictor::Prediction;
use crate::scorer::PredictionInput;
use crate::tip_lookahead::{self, FeatureSet, HORIZONS, MAX_FEATURES, PlanReference};

/// Why a model's lookahead cannot be used online.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ForesightError {
    /// The model's lookahead was fitted on features this build does not compute.
    #[error(
        "the model's lookahead predictor uses feature set `{0}`, which this monitor does not compute (retrain the model)"
    )]
    UnknownFeatureSet(String),
    /// Its horizons differ from this build's.
    #[error(
        "the model's lookahead predictor has horizons {0:?} ticks; this monitor uses {HORIZONS:?}"
    )]
    Horizons(Vec<u32>),
    /// No horizon has a calibrated threshold.
    #[error("the model's lookahead predictor has no calibrated prediction threshold")]
    NotCalibrated,
}

/// One point's prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Assessment {
    /// Score per horizon, nats.
    pub scores: [f64; HORIZONS.len()],
    /// The horizon reported: the shortest at or above its threshold, else the one closest to it.
    pub horizon: usize,
    /// Whether that horizon is at or above its threshold.
    pub flagged: bool,
    /// The predicted tip deviation from the reference at that horizon, mm.
    pub predicted_deviation_mm: f64,
    /// State-vector indices of the variables that drive the score most, with their share
    /// (`|w·x|/σ` summed over axes), largest first; `contributor_count` are meaningful.
    pub contributors: [(u16, f64); ALARM_CONTRIBUTORS],
    /// How many entries of `contributors` are meaningful.
    pub contributor_count: usize,
}

/// One prediction point as the monitor feeds it to its prediction alarm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// What the prediction alarm's latch gets: the reported horizon's score against its
    /// threshold, or (no motion in progress) a score below any threshold, so that a raised
    /// alarm clears once its condition has been gone long enough.
    pub input: PredictionInput,
    /// For the status stream: the score and the predicted lead, if a prediction was made.
    pub prediction: Option<Prediction>,
}

/// The state-vector variable each feature of the full set comes from (the rate of the tip's
/// deviation is named by the tip).
fn source_variable(feature: usize) -> u16 {
    let i = feature % 3;
    let v = match feature / 3 {
        0 | 1 => HARDWARE_LEN + SW_TIP_POSE + i,
        2 => HARDWARE_LEN + SW_INTERMEDIATE + im::CARTESIAN_COMMAND + i,
        _ => HARDWARE_LEN + SW_FORCE + i,
    };
    v as u16
}

/// The lookahead predictor of a model, ready to assess points.
#[derive(Debug, Clone)]
pub struct Foresight {
    /// The predictor's fits, packed for the per-point work (bit-identical to the model's).
    look: CompiledLookahead,
    set: FeatureSet,
    thresholds: [f64; HORIZONS.len()],
    /// The plan the cached reference is of (task, motion index), and the reference.
    reference: Option<((u64, u32), PlanReference)>,
    period_s: f64,
    x: [f64; MAX_FEATURES],
}

impl Foresight {
    /// The predictor of `model` at its calibrated thresholds; `None` when the model has none.
    pub fn of_model(model: &DbnModel) -> Result<Option<Self>, ForesightError> {
        match &model.lookahead {
            None => Ok(None),
            Some(look) => Self::new(look, model.tick_period_ns as f64 * 1e-9).map(Some),
        }
    }

    /// The predictor `look` at its calibrated thresholds, at `period_s` seconds per tick.
    pub fn new(look: &Lookahead, period_s: f64) -> Result<Self, ForesightError> {
        let set = FeatureSet::from_name(&look.feature_set)
            .filter(|s| s.count() == look.features.len())
            .ok_or_else(|| ForesightError::UnknownFeatureSet(look.feature_set.clone()))?;
        if look.horizons != HORIZONS {
            return Err(ForesightError::Horizons(look.horizons.clone()));
        }
        let thresholds: [f64; HORIZONS.len()] = std::array::from_fn(|h| {
            look.calibration[h]
                .as_ref()
                .map_or(f64::INFINITY, |c| c.threshold)
        });
        if thresholds.iter().all(|t| t.is_infinite()) {
            return Err(ForesightError::NotCalibrated);
        }
        Ok(Self {
            look: CompiledLookahead::new(look),
            set,
            thresholds,
            reference: None,
            period_s,
            x: [0.0; MAX_FEATURES],
        })
    }

    /// The calibrated threshold per horizon (∞ where a horizon has none).
    pub fn thresholds(&self) -> &[f64; HORIZONS.len()] {
        &self.thresholds
    }

    /// The prediction point of state `state` at tick `tick` under the plan in force, for an
    /// alarm of `severity`.
    pub fn point(
        &mut self,
        tick: u64,
        state: &[f64],
        plan: &PlannedMotion,
        severity: Severity,
    ) -> Point {
        match self.assess(tick, state, plan) {
            Some(a) => {
                let horizon = HORIZONS[a.horizon] as usize;
                let lead = a.flagged.then_some(horizon);
                let score = a.scores[a.horizon];
                Point {
                    input: PredictionInput {
                        tick,
                        score,
                        threshold: self.thresholds[a.horizon],
                        horizon_ticks: horizon,
                        lead_ticks: lead,
                        severity,
                        contributors: a.contributors,
                        contributor_count: a.contributor_count,
                        predicted_deviation_mm: a.predicted_deviation_mm,
                    },
                    prediction: Some(Prediction {
                        score,
                        first_exceeding_step: lead,
                    }),
                }
            }
            None => Point {
                input: PredictionInput {
                    tick,
                    score: f64::NEG_INFINITY,
                    threshold: f64::INFINITY,
                    horizon_ticks: 0,
                    lead_ticks: None,
                    severity,
                    contributors: [(0, 0.0); ALARM_CONTRIBUTORS],
                    contributor_count: 0,
                    predicted_deviation_mm: f64::NAN,
                },
                prediction: None,
            },
        }
    }

    /// Assesses state `state` of tick `tick` under the plan in force; `None` while no motion is
    /// in progress (phase 0: idle, or halted, when the last plan's reference no longer says
    /// what the robot does). No allocation.
    pub fn assess(&mut self, tick: u64, state: &[f64], plan: &PlannedMotion) -> Option<Assessment> {
        if state[HARDWARE_LEN + SW_PHASE] == 0.0 {
            return None;
        }
        let id = (plan.task_id, plan.motion_index);
        let reference = match &self.reference {
            Some((cached, r)) if *cached == id => *r,
            _ => {
                let r = PlanReference::new(plan, self.period_s);
                self.reference = Some((id, r));
                r
            }
        };
        let n = self.set.count();
        tip_lookahead::features(self.set, state, &reference, tick, &mut self.x);
        let x = &self.x[..n];
        let c = tip_lookahead::context(state);
        let scores: [f64; HORIZONS.len()] = std::array::from_fn(|h| self.look.score(h, c, x));
        let flagged = (0..HORIZONS.len()).find(|&h| scores[h] >= self.thresholds[h]);
        let horizon = flagged.unwrap_or_else(|| {
            (0..HORIZONS.len())
                .max_by(|&a, &b| {
                    (scores[a] - self.thresholds[a]).total_cmp(&(scores[b] - self.thresholds[b]))
                })
                .unwrap_or(0)
        });
        let mut e = [0.0; 3];
        self.look.predict(horizon, c, x, &mut e);
        let mut share = [0.0; MAX_FEATURES];
        self.look.contributions(horizon, c, x, &mut share[..n]);
        // Per state variable (two features name the tip), largest first.
        let mut by_var: [(u16, f64); MAX_FEATURES] = [(0, 0.0); MAX_FEATURES];
        let mut vars = 0;
        for (f, &s) in share[..n].iter().enumerate() {
            let v = source_variable(f);
            match by_var[..vars].iter_mut().find(|(i, _)| *i == v) {
                Some(entry) => entry.1 += s,
                None => {
                    by_var[vars] = (v, s);
                    vars += 1;
                }
            }
        }
        by_var[..vars].sort_unstable_by(|a, b| b.1.total_cmp(&a.1));
        let mut contributors = [(0u16, 0.0); ALARM_CONTRIBUTORS];
        let count = vars.min(ALARM_CONTRIBUTORS);
        contributors[..count].copy_from_slice(&by_var[..count]);
        Some(Assessment {
            scores,
            horizon,
            flagged: flagged.is_some(),
            predicted_deviation_mm: e.iter().map(|v| v * v).sum::<f64>().sqrt(),
            contributors,
            contributor_count: count,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::calibrated::Calibration;
    use models::lookahead::LookaheadFit;
    use sabir_protocol::schema::STATE_LEN;
    use sabir_protocol::{MessageHeader, MotionKind, PayloadKind};

    /// A lookahead that predicts the deviation `k` ticks ahead as twice the present one
    /// (σ 0.1 mm), with thresholds of 10 nats.
    fn lookahead() -> Lookahead {
        let set = FeatureSet::Full;
        let contexts = 9;
        let mut fits = Vec::new();
        for _ in 0..HORIZONS.len() {
            for _ in 0..=contexts {
                for j in 0..3 {
                    let mut weights = vec![0.0; set.count()];
                    weights[j] = 2.0;
                    fits.push(LookaheadFit {
                        intercept: 0.0,
                        weights,
                        sigma: 0.1,
                        samples: 1000,
                    });
                }
            }
        }
        let cal = Calibration {
            threshold: 10.0,
            beta: 0.01,
            bound_holds: false,
            window: 1,
            runs: 20,
            maxima: vec![],
            source: "test".into(),
            tail: None,
        };
        Lookahead {
            feature_set: set.name().into(),
            features: set.names(),
            targets: tip_lookahead::TARGETS.iter().map(|s| (*s).into()).collect(),
            horizons: HORIZONS.to_vec(),
            contexts: contexts as u32,
            fits,
            calibration: vec![Some(cal); HORIZONS.len()],
        }
    }

    fn plan() -> PlannedMotion {
        PlannedMotion {
            header: MessageHeader::new(PayloadKind::Plan, 0, 0, 0),
            task_id: 1,
            motion_index: 2,
            motion_kind: MotionKind::Approach as u32,
            start_tick: 0,
            start_pose: [80.0, 0.0, 0.0, 0.0, 0.0],
            end_pose: [80.0, 0.0, 0.0, 0.0, 0.0],
            max_speed: 10.0,
            max_accel: 200.0,
            max_angular_speed: 0.3,
            duration_s: 0.0,
        }
    }

    #[test]
    fn a_tip_off_its_plan_is_flagged_by_what_drives_it_and_no_motion_predicts_nothing() {
        let mut f = Foresight::new(&lookahead(), 5e-4).unwrap();
        let mut state = [0.0; STATE_LEN];
        let tip = HARDWARE_LEN + SW_TIP_POSE;
        state[HARDWARE_LEN + SW_PHASE] = MotionKind::Approach as u32 as f64;
        state[tip] = 80.0;
        let on_plan = f.assess(100, &state, &plan()).unwrap();
        assert!(!on_plan.flagged, "{on_plan:?}");
        // 0.5 mm sideways: predicted 1 mm off, (1/0.1)²/2 = 50 nats.
        state[tip + 1] = 0.5;
        let off = f.assess(110, &state, &plan()).unwrap();
        assert!(off.flagged && off.horizon == 0, "{off:?}");
        assert!((off.predicted_deviation_mm - 1.0).abs() < 1e-9);
        assert_eq!(
            off.contributors[0].0 as usize,
            tip + 1,
            "the tip's y drives it"
        );
        // Halted or idle: phase 0, nothing is predicted.
        state[HARDWARE_LEN + SW_PHASE] = 0.0;
        assert!(f.assess(120, &state, &plan()).is_none());
        // ... and the point fed to the alarm is below any threshold, so a raised alarm clears.
        let p = f.point(130, &state, &plan(), sabir_protocol::Severity::Critical);
        assert!(p.prediction.is_none() && p.input.score < p.input.threshold);
    }

    #[test]
    fn a_lookahead_of_unknown_features_or_without_thresholds_is_refused() {
        let mut l = lookahead();
        l.feature_set = "other".into();
        assert!(matches!(
            Foresight::new(&l, 5e-4),
            Err(ForesightError::UnknownFeatureSet(_))
        ));
        let mut l = lookahead();
        l.calibration = vec![None; HORIZONS.len()];
        assert!(matches!(
            Foresight::new(&l, 5e-4),
            Err(ForesightError::NotCalibrated)
        ));
    }
}
