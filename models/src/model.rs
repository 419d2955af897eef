//! A trained DBN: one CPD per modeled child, scoring of transitions (total and per-variable NLL),
//! one-step prediction and k-step mean rollouts, allocation-free after construction.

use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::linear::{LinearGaussian, Standardized};
use crate::moments::Moments;
use crate::schema::{Group, Schema};
use crate::structure::{Round, SearchSettings, sparse_candidate};

/// Which of the paper's three models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ModelKind {
    /// All variables, `Pr(S_{t+1} | S_t)`.
    Hs,
    /// All variables, `Pr(S_{t+10} | S_t)`.
    Hs10,
    /// Parameters and hardware only, `Pr(S_{t+1} | S_t)`.
    HwOnly,
}

impl ModelKind {
    /// Ticks between the two slices.
    pub fn lag(self) -> usize {
        match self {
            ModelKind::Hs10 => 10,
            _ => 1,
        }
    }

    /// Whether variables of `group` are predicted (children).
    pub fn predicts(self, group: Group) -> bool {
        !matches!(
            (self, group),
            (_, Group::Parameter) | (ModelKind::HwOnly, Group::Software)
        )
    }

    /// Whether variables of `group` may be parents.
    pub fn uses(self, group: Group) -> bool {
        !(self == ModelKind::HwOnly && group == Group::Software)
    }

    /// Short name (`hs`, `hs10`, `hwonly`).
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Hs => "hs",
            ModelKind::Hs10 => "hs10",
            ModelKind::HwOnly => "hwonly",
        }
    }
}

/// A trained model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbnModel {
    /// Which model.
    pub kind: ModelKind,
    /// The schema it was trained on.
    pub schema: Schema,
    /// One CPD per variable; `None` for variables the model does not predict.
    pub cpds: Vec<Option<LinearGaussian>>,
    /// The Sparse Candidate rounds of training.
    pub rounds: Vec<RoundRecord>,
    /// Transitions it was trained on.
    pub training_transitions: u64,
    /// Where the training data came from.
    pub manifest: TrainingManifest,
    /// The deployable threshold, once calibrated.
    pub calibration: Option<crate::calibration::Calibration>,
}

/// A description of the training data, stored in the model file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainingManifest {
    /// `simulation` or a recordings directory.
    pub source: String,
    /// Trajectories used.
    pub trajectories: u64,
    /// Seed of the simulated data (0 for recordings).
    pub seed: u64,
    /// Free text (the command line, the configuration's origin).
    pub note: String,
}

/// A training round as stored in the model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoundRecord {
    /// Round number.
    pub round: u32,
    /// Total log-likelihood.
    pub log_likelihood: f64,
    /// Children whose parents changed.
    pub changed: u32,
}

impl From<&Round> for RoundRecord {
    fn from(r: &Round) -> Self {
        Self {
            round: r.round as u32,
            log_likelihood: r.log_likelihood,
            changed: r.changed as u32,
        }
    }
}

/// Why training failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// There are no transitions to learn from.
    #[error("the dataset has no {lag}-step transitions")]
    NoData {
        /// The lag.
        lag: usize,
    },
    /// A CPD could not be fitted.
    #[error("the CPD of `{0}` could not be fitted (singular parents)")]
    Singular(String),
}

impl DbnModel {
    /// Trains a linear-Gaussian model of `kind` on `data` with Sparse Candidate parent selection.
    pub fn train(
        data: &Dataset,
        kind: ModelKind,
        settings: &SearchSettings,
    ) -> Result<Self, TrainError> {
        let lag = kind.lag();
        let m = Moments::of_dataset(data, lag);
        if m.count == 0 {
            return Err(TrainError::NoData { lag });
        }
        let s = Standardized::new(&m);
        let n = data.schema.len();
        let vars = &data.schema.variables;
        let child_vars: Vec<usize> = (0..n).filter(|&i| kind.predicts(vars[i].group)).collect();
        let allowed: Vec<usize> = (0..n).filter(|&i| kind.uses(vars[i].group)).collect();
        let children: Vec<usize> = child_vars.iter().map(|i| n + i).collect();
        let (parents, rounds) = sparse_candidate(&s, &children, &child_vars, &allowed, settings);
        let mut cpds = vec![None; n];
        for (k, &i) in child_vars.iter().enumerate() {
            let cpd = s
                .fit(n + i, &parents[k])
                .ok_or_else(|| TrainError::Singular(vars[i].name.clone()))?;
            cpds[i] = Some(cpd);
        }
        Ok(Self {
            kind,
            schema: data.schema.clone(),
            cpds,
            rounds: rounds.iter().map(RoundRecord::from).collect(),
            training_transitions: m.count as u64,
            manifest: TrainingManifest {
                trajectories: data.trajectories.len() as u64,
                ..TrainingManifest::default()
            },
            calibration: None,
        })
    }

    /// Ticks between the slices.
    pub fn lag(&self) -> usize {
        self.kind.lag()
    }

    /// Number of variables of the state vector.
    pub fn width(&self) -> usize {
        self.schema.len()
    }

    /// Total NLL of the transition `prev → next`; writes each variable's term into `per_var`
    /// (0 for unmodeled variables). No allocation.
    pub fn score(&self, prev: &[f64], next: &[f64], per_var: &mut [f64]) -> f64 {
        let mut total = 0.0;
        for (i, cpd) in self.cpds.iter().enumerate() {
            let term = match cpd {
                Some(c) => c.nll(prev, next[i]),
                None => 0.0,
            };
            per_var[i] = term;
            total += term;
        }
        total
    }

    /// The most likely next state (means); unmodeled variables keep their value. No allocation.
    pub fn predict(&self, prev: &[f64], out: &mut [f64]) {
        for (i, cpd) in self.cpds.iter().enumerate() {
            out[i] = match cpd {
                Some(c) => c.mean(prev),
                None => prev[i],
            };
        }
    }

    /// Rolls the means forward `steps` times from `start` (each step is one lag); writes the
    /// states into `out` (`steps × width`). `scratch` must hold one state. No allocation.
    pub fn rollout(&self, start: &[f64], steps: usize, scratch: &mut [f64], out: &mut [f64]) {
        let w = self.width();
        scratch.copy_from_slice(start);
        for k in 0..steps {
            let (done, rest) = out.split_at_mut(k * w);
            let prev: &[f64] = if k == 0 {
                scratch
            } else {
                &done[(k - 1) * w..]
            };
            self.predict(prev, &mut rest[..w]);
        }
    }
}
