//! Online prediction with the model's lookahead predictor: at a point (every
//! [`crate::tip_lookahead::POINT_STRIDE`] ticks with a plan in force) each horizon's score is
//! compared with that horizon's calibrated threshold; the shortest horizon at or above its
//! threshold is the predicted time to the event, and the features that drive its score name the
//! variables of the alarm. A few hundred multiply-adds, no allocation: it runs on the scoring
//! loop itself, no worker thread.

use models::DbnModel;
use models::lookahead::Lookahead;
use sabir_protocol::schema::intermediate as im;
use sabir_protocol::schema::{HARDWARE_LEN, SW_FORCE, SW_INTERMEDIATE, SW_TIP_POSE};
use sabir_protocol::{ALARM_CONTRIBUTORS, PlannedMotion};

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
    look: Lookahead,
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
        let Some(look) = &model.lookahead else {
            return Ok(None);
        };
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
        Ok(Some(Self {
            look: look.clone(),
            set,
            thresholds,
            reference: None,
            period_s: model.tick_period_ns as f64 * 1e-9,
            x: [0.0; MAX_FEATURES],
        }))
    }

    /// The calibrated threshold per horizon (∞ where a horizon has none).
    pub fn thresholds(&self) -> &[f64; HORIZONS.len()] {
        &self.thresholds
    }

    /// Assesses state `state` of tick `tick` under the plan in force. No allocation.
    pub fn assess(&mut self, tick: u64, state: &[f64], plan: &PlannedMotion) -> Assessment {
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
        Assessment {
            scores,
            horizon,
            flagged: flagged.is_some(),
            predicted_deviation_mm: e.iter().map(|v| v * v).sum::<f64>().sqrt(),
            contributors,
            contributor_count: count,
        }
    }
}
