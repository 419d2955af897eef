//! Training a [`DbnModel`]: Sparse Candidate parent selection with linear-Gaussian CPDs on the
//! data's sufficient statistics, then model trees grown (with the oracle where it can fill a
//! node) for the variables a linear CPD explains poorly.

use crate::data::Dataset;
use crate::envelope::EnvelopeBuilder;
use crate::linear::Standardized;
use crate::model::{Cpd, DISCRETE_LEVELS, DbnModel, ModelKind, RoundRecord, TrainingManifest};
use crate::moments::Moments;
use crate::parallel::parallel_map;
use crate::schema::{Group, Schema};
use crate::stream::{TrainingInput, TransitionSample};
use crate::structure::{SearchSettings, sparse_candidate};
use crate::tree::{ModelTree, Oracle, Rows, TreeSettings, grow_tree};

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
        let mut model =
            Self::train_on_moments(&data.schema, &m, data.trajectories.len(), kind, settings)?;
        model.envelope = EnvelopeBuilder::of_dataset(data);
        Ok(model)
    }

    /// Trains on streamed input (see [`crate::stream`]); `input.lag` must be `kind`'s lag.
    pub fn train_on(
        input: &TrainingInput,
        kind: ModelKind,
        settings: &SearchSettings,
    ) -> Result<Self, TrainError> {
        assert_eq!(input.lag, kind.lag(), "training input of another lag");
        let mut model = Self::train_on_moments(
            &input.schema,
            &input.moments,
            input.trajectories,
            kind,
            settings,
        )?;
        model.envelope = input.envelope.clone();
        Ok(model)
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
            envelope: None,
            group_cusum: None,
            rate_check: None,
            relation_check: None,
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
}
