//! A trained DBN: one CPD per modeled child, scoring of transitions (total and per-variable NLL),
//! one-step prediction and k-step mean rollouts, allocation-free after construction.

use serde::{Deserialize, Serialize};

use crate::linear::LinearGaussian;
use crate::schema::{Group, Schema};
use crate::structure::Round;
use crate::tree::ModelTree;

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

/// The CPD of one variable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Cpd {
    /// One linear-Gaussian.
    Linear(LinearGaussian),
    /// A regression tree with linear-Gaussian leaves.
    Tree(ModelTree),
}

impl Cpd {
    /// The predicted mean given the earlier state and the later slice's values computed so far
    /// (a tree's splits and leaves read the earlier slice only).
    #[inline]
    pub fn mean(&self, prev: &[f64], next: &[f64]) -> f64 {
        match self {
            Cpd::Linear(l) => l.mean_given(prev, next),
            Cpd::Tree(t) => t.leaf(prev).mean(prev),
        }
    }

    /// Negative log-likelihood of `y` given both slices.
    #[inline]
    pub fn nll(&self, prev: &[f64], next: &[f64], y: f64) -> f64 {
        match self {
            Cpd::Linear(l) => l.nll_given(prev, next, y),
            Cpd::Tree(t) => t.leaf(prev).nll(prev, y),
        }
    }

    /// The NLL of `y` given both slices, and its excess over what the CPD expects of normal
    /// operation ([`LinearGaussian::nll_and_excess_about`]).
    #[inline]
    pub fn nll_and_excess(&self, prev: &[f64], next: &[f64], y: f64) -> (f64, f64) {
        match self {
            Cpd::Linear(l) => l.nll_and_excess_about(l.mean_given(prev, next), y),
            Cpd::Tree(t) => {
                let leaf = t.leaf(prev);
                leaf.nll_and_excess_about(leaf.mean(prev), y)
            }
        }
    }

    /// The predicted mean and standard deviation given both slices.
    #[inline]
    pub fn mean_sigma(&self, prev: &[f64], next: &[f64]) -> (f64, f64) {
        match self {
            Cpd::Linear(l) => (l.mean_given(prev, next), l.sigma),
            Cpd::Tree(t) => {
                let l = t.leaf(prev);
                (l.mean(prev), l.sigma)
            }
        }
    }

    /// Whether it conditions on a variable of the later slice (state width `n`).
    pub fn has_later_parent(&self, n: usize) -> bool {
        match self {
            Cpd::Linear(l) => l.has_later_parent(n),
            Cpd::Tree(_) => false,
        }
    }

    /// The linear-Gaussian, if this is one.
    pub fn linear(&self) -> Option<&LinearGaussian> {
        match self {
            Cpd::Linear(l) => Some(l),
            Cpd::Tree(_) => None,
        }
    }

    /// Number of leaves (1 for a linear-Gaussian).
    pub fn leaves(&self) -> usize {
        match self {
            Cpd::Linear(_) => 1,
            Cpd::Tree(t) => t.leaves(),
        }
    }
}

/// Distinct values up to which a variable counts as discrete for tree splits.
pub const DISCRETE_LEVELS: usize = 32;

/// A trained model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DbnModel {
    /// Which model.
    pub kind: ModelKind,
    /// The schema it was trained on.
    pub schema: Schema,
    /// One CPD per variable; `None` for variables the model does not predict.
    pub cpds: Vec<Option<Cpd>>,
    /// Sparse Candidate's final candidate set per variable (the trees' split variables).
    pub candidates: Vec<Vec<u16>>,
    /// The Sparse Candidate rounds of training.
    pub rounds: Vec<RoundRecord>,
    /// Transitions it was trained on.
    pub training_transitions: u64,
    /// Where the training data came from.
    pub manifest: TrainingManifest,
    /// The deployable threshold, once calibrated.
    pub calibration: Option<crate::calibrated::Calibration>,
    /// The sampling period of the data it was trained on, ns (one tick; HS10's lag is ten). A
    /// monitor running at another period cannot use it. 0 only before training sets it.
    pub tick_period_ns: u64,
    /// Direct k-step prediction of the tip's deviation from its reference, with its per-horizon
    /// thresholds, when trained ([`crate::lookahead`]; the monitor's predictor).
    pub lookahead: Option<crate::lookahead::Lookahead>,
    /// The task parameters' ranges in the training data ([`crate::envelope`]; `None` in a
    /// file of format 4, which predates it).
    pub envelope: Option<crate::envelope::Envelope>,
    /// Per-group CUSUM detection beside the smoothed NLL, when calibrated
    /// ([`crate::group_cusum`]; `None` in files of format 5 and older).
    pub group_cusum: Option<crate::group_cusum::GroupCusum>,
    /// Rate checks (a quantity against its measured rate) beside the model, when calibrated
    /// ([`crate::rate_check`]; `None` in files of format 6 and older).
    pub rate_check: Option<crate::rate_check::RateCheck>,
    /// Relation checks (a measured variable against a linear relation fitted on normal data)
    /// beside the model, when calibrated ([`crate::relation_check`]; `None` in files of format
    /// 7 and older).
    pub relation_check: Option<crate::relation_check::RelationCheck>,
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

impl DbnModel {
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
                Some(c) => c.nll(prev, next, next[i]),
                None => 0.0,
            };
            per_var[i] = term;
            total += term;
        }
        total
    }

    /// As [`Self::score`], and writes each variable's excess over what its CPD expects of
    /// normal operation into `excess` (`r²/2 - 1/2` with the residual `r` in σ, capped as the
    /// NLL is; 0 for unmodeled variables): zero on average where the model fits, the
    /// per-variable evidence a detection's explanation sums over its window. No allocation.
    pub fn score_with_excess(
        &self,
        prev: &[f64],
        next: &[f64],
        per_var: &mut [f64],
        excess: &mut [f64],
    ) -> f64 {
        let mut total = 0.0;
        for (i, cpd) in self.cpds.iter().enumerate() {
            let (term, over) = match cpd {
                Some(c) => c.nll_and_excess(prev, next, next[i]),
                None => (0.0, 0.0),
            };
            per_var[i] = term;
            excess[i] = over;
            total += term;
        }
        total
    }

    /// The most likely next state (means); unmodeled variables keep their value. Variables
    /// without later-slice parents first, then those conditioned on them (intra-slice edges
    /// point from the former to the latter only). No allocation.
    pub fn predict(&self, prev: &[f64], out: &mut [f64]) {
        let n = prev.len();
        for (i, cpd) in self.cpds.iter().enumerate() {
            match cpd {
                Some(c) if c.has_later_parent(n) => {}
                Some(c) => out[i] = c.mean(prev, out),
                None => out[i] = prev[i],
            }
        }
        for (i, cpd) in self.cpds.iter().enumerate() {
            if let Some(c) = cpd
                && c.has_later_parent(n)
            {
                out[i] = c.mean(prev, out);
            }
        }
    }

    /// Rolls the means forward `steps` times from `start` (each step is one lag); writes the
    /// states into `out` (`steps × width`). `scratch` must hold one state. No allocation.
    pub fn rollout(&self, start: &[f64], steps: usize, scratch: &mut [f64], out: &mut [f64]) {
        roll_forward(start, steps, scratch, out, |prev, next| {
            self.predict(prev, next)
        });
    }
}

/// Applies `step` (earlier state → later state) `steps` times from `start`, writing the states
/// into `out` (`steps × width`); `scratch` holds the start. The one rollout loop of the trained
/// and the packed model. No allocation.
pub(crate) fn roll_forward(
    start: &[f64],
    steps: usize,
    scratch: &mut [f64],
    out: &mut [f64],
    step: impl Fn(&[f64], &mut [f64]),
) {
    let w = start.len();
    scratch.copy_from_slice(start);
    for k in 0..steps {
        let (done, rest) = out.split_at_mut(k * w);
        let prev: &[f64] = if k == 0 {
            scratch
        } else {
            &done[(k - 1) * w..]
        };
        step(prev, &mut rest[..w]);
    }
}
