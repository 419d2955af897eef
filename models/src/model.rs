//! A trained DBN: one CPD per modeled child, scoring of transitions (total and per-variable NLL),
//! one-step prediction and k-step mean rollouts, allocation-free after construction.

use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::linear::{LinearGaussian, Standardized};
use crate::moments::Moments;
use crate::parallel::parallel_map;
use crate::schema::{Group, Schema};
use crate::stream::{TrainingInput, TransitionSample};
use crate::structure::{Round, SearchSettings, sparse_candidate};
use crate::tree::{ModelTree, Oracle, Rows, TreeSettings, grow_tree};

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

/// Which variables get trees, on how much data, on how many threads.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeGrowth {
    /// How each tree grows.
    pub tree: TreeSettings,
    /// A variable whose linear training r² is below this gets a tree (1: all, 0: none).
    pub r2_below: f64,
    /// Transitions a tree is grown on (and pruned on), at most.
    pub max_rows: usize,
    /// Worker threads.
    pub threads: usize,
}

/// Makes the oracle of one variable's tree (the argument is the variable's index).
pub type OracleFactory<'a> = dyn Fn(usize) -> Box<dyn Oracle + Send> + Sync + 'a;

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
        let m = Moments::of_dataset_parallel(data, kind.lag(), settings.threads);
        Self::train_on_moments(&data.schema, &m, data.trajectories.len(), kind, settings)
    }

    /// Trains on streamed input (see [`crate::stream`]); `input.lag` must be `kind`'s lag.
    pub fn train_on(
        input: &TrainingInput,
        kind: ModelKind,
        settings: &SearchSettings,
    ) -> Result<Self, TrainError> {
        assert_eq!(input.lag, kind.lag(), "training input of another lag");
        Self::train_on_moments(
            &input.schema,
            &input.moments,
            input.trajectories,
            kind,
            settings,
        )
    }

    fn train_on_moments(
        schema: &Schema,
        m: &Moments,
        trajectories: usize,
        kind: ModelKind,
        settings: &SearchSettings,
    ) -> Result<Self, TrainError> {
        let lag = kind.lag();
        if m.count == 0 {
            return Err(TrainError::NoData { lag });
        }
        let s = Standardized::with_ridge(m, settings.ridge);
        let n = schema.len();
        let vars = &schema.variables;
        let child_vars: Vec<usize> = (0..n).filter(|&i| kind.predicts(vars[i].group)).collect();
        let allowed: Vec<usize> = (0..n).filter(|&i| kind.uses(vars[i].group)).collect();
        let children: Vec<usize> = child_vars.iter().map(|i| n + i).collect();
        // Intra-slice edges: software children may also condition on the later slice's
        // hardware children, which depend on the earlier slice only (so the graph stays acyclic
        // and the hardware is computed first).
        let mut with_next_hardware = allowed.clone();
        if settings.intra_slice {
            with_next_hardware.extend(
                child_vars
                    .iter()
                    .filter(|&&i| vars[i].group == Group::Hardware)
                    .map(|&i| n + i),
            );
        }
        let pools: Vec<&[usize]> = child_vars
            .iter()
            .map(|&i| {
                if vars[i].group == Group::Software {
                    with_next_hardware.as_slice()
                } else {
                    allowed.as_slice()
                }
            })
            .collect();
        let (parents, candidates_found, rounds) =
            sparse_candidate(&s, &children, &child_vars, &pools, settings);
        let mut cpds = vec![None; n];
        let mut candidates = vec![Vec::new(); n];
        for (k, &i) in child_vars.iter().enumerate() {
            let cpd = s
                .fit(n + i, &parents[k])
                .ok_or_else(|| TrainError::Singular(vars[i].name.clone()))?;
            cpds[i] = Some(Cpd::Linear(cpd));
            candidates[i] = candidates_found[k].iter().map(|&c| c as u16).collect();
        }
        Ok(Self {
            kind,
            schema: schema.clone(),
            cpds,
            candidates,
            rounds: rounds.iter().map(RoundRecord::from).collect(),
            training_transitions: m.count as u64,
            manifest: TrainingManifest {
                trajectories: trajectories as u64,
                ..TrainingManifest::default()
            },
            calibration: None,
            tick_period_ns: 0,
            lookahead: None,
        })
    }

    /// Replaces the linear-Gaussian CPD of every variable whose training r² is below
    /// `growth.r2_below` by a model tree, grown on up to `growth.max_rows` transitions of the
    /// sample `data` (its split variables: the variable's Sparse Candidate candidates and
    /// parents, and every discrete variable; its leaves: linear, each on its own parents),
    /// pruned on up to `max_rows` transitions of the sample `validation` (trajectories not in
    /// `data`). A tree pruned back to one leaf keeps the linear CPD: the data decide which
    /// variables get trees. Trees grow on `threads` threads, one variable at a time each;
    /// `oracle(i)` makes variable `i`'s oracle (its own stream, so the result does not depend on
    /// the thread count). Returns the number of trees kept.
    pub fn grow_trees(
        &mut self,
        data: &TransitionSample,
        validation: &TransitionSample,
        growth: &TreeGrowth,
        oracle: Option<&OracleFactory<'_>>,
    ) -> usize {
        let TreeGrowth {
            tree: settings,
            r2_below,
            max_rows,
            threads,
        } = growth;
        let (r2_below, max_rows, threads) = (*r2_below, *max_rows, *threads);
        let discrete = self.discrete_variables(data, DISCRETE_LEVELS);
        let todo: Vec<usize> = (0..self.cpds.len())
            .filter(|&i| match &self.cpds[i] {
                // Trees split on the earlier slice: a CPD with intra-slice edges stays linear.
                Some(Cpd::Linear(lin)) => {
                    lin.train_r2 < r2_below
                        && !lin.parents.is_empty()
                        && !lin.has_later_parent(self.width())
                }
                _ => false,
            })
            .collect();
        let this = &*self;
        let grow_one = |k: usize| -> Option<ModelTree> {
            let i = todo[k];
            let Some(Cpd::Linear(lin)) = &this.cpds[i] else {
                return None;
            };
            let parents: Vec<usize> = lin.parents.iter().map(|&p| p as usize).collect();
            // Earlier-slice candidates only (trees read the earlier slice).
            let n = this.width();
            let mut split: Vec<usize> = this.candidates[i]
                .iter()
                .map(|&c| c as usize)
                .filter(|&c| c < n)
                .collect();
            split.extend(parents.iter().copied());
            split.extend(discrete.iter().copied());
            split.sort_unstable();
            split.dedup();
            let mut rows = Rows::new(split.clone());
            let stride = data.len().div_ceil(max_rows.max(1)).max(1);
            for (x, y) in data.iter().step_by(stride) {
                rows.push(x, y[i]);
            }
            let vstride = validation.len().div_ceil(max_rows.max(1)).max(1);
            let held: Vec<(Vec<f64>, f64)> = validation
                .iter()
                .step_by(vstride)
                .map(|(x, y)| (x.to_vec(), y[i]))
                .collect();
            let mut own_oracle = oracle.map(|make| make(i));
            let oracle_now: Option<&mut dyn Oracle> = match own_oracle.as_mut() {
                Some(o) => Some(&mut **o),
                None => None,
            };
            let grown = grow_tree(rows, i, &parents, &split, &held, settings, oracle_now);
            (grown.tree.leaves() > 1).then_some(grown.tree)
        };
        let grown = parallel_map(todo.len(), threads, &grow_one);
        let mut kept = 0;
        for (k, tree) in grown.into_iter().enumerate() {
            if let Some(tree) = tree {
                self.cpds[todo[k]] = Some(Cpd::Tree(tree));
                kept += 1;
            }
        }
        kept
    }

    /// The variables this model may condition on that vary but take at most `levels` distinct
    /// values in the earlier states of `sample`: flags, phases, counters. Every tree may test
    /// them, whatever their Sparse Candidate score, because a regime switch (a control phase, a
    /// task stage) changes a variable's dynamics without correlating with its value linearly.
    pub fn discrete_variables(&self, sample: &TransitionSample, levels: usize) -> Vec<usize> {
        let n = self.width();
        let mut seen: Vec<Vec<f64>> = vec![Vec::new(); n];
        let mut too_many = vec![false; n];
        for (x, _) in sample.iter() {
            for j in 0..n {
                if too_many[j] {
                    continue;
                }
                let v = x[j];
                if !seen[j].iter().any(|s| s.to_bits() == v.to_bits()) {
                    seen[j].push(v);
                    too_many[j] = seen[j].len() > levels;
                }
            }
        }
        (0..n)
            .filter(|&j| {
                self.kind.uses(self.schema.variables[j].group) && !too_many[j] && seen[j].len() > 1
            })
            .collect()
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
                Some(c) => c.nll(prev, next, next[i]),
                None => 0.0,
            };
            per_var[i] = term;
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
