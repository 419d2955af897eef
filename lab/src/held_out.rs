//! The held-out normal runs of `models train`: where they come from, and what scoring them one
//! at a time says about a trained model (each run's maximum smoothed score and lookahead score
//! per horizon, for the thresholds, and a random sample of transitions, for r²).

use std::path::PathBuf;

use models::DbnModel;
use models::calibration::group_excess_series;
use models::calibration::trajectory_maximum;
use models::group_cusum::GroupDefinition;
use models::parallel::parallel_map;
use models::rate_check::{RatePair, run_maxima};
use models::relation_check::FittedRelation;
use models::stream::TransitionSample;
use monitor::tip_lookahead::{FeatureSet, HORIZONS};
use sabir_config::LoadedConfig;

use crate::batch::simulate_runs;
use crate::dataset_dir;
use crate::error::CliError;
use crate::events::specs;
use crate::lookahead;

/// Rows of a typical normal run, for choosing sampling strides before the runs exist.
pub(crate) const ROWS_PER_RUN: usize = 20_000;

/// Where the held-out normal runs come from; they are scored one at a time once the model exists.
pub(crate) enum HeldOut {
    /// Simulated: `count` normal runs from `seed`.
    Simulated {
        /// How many.
        count: usize,
        /// Their seed.
        seed: u64,
    },
    /// Read from a dataset directory.
    Recorded {
        /// The dataset directory.
        dir: PathBuf,
        /// Its held-out runs.
        entries: Vec<dataset_dir::RunEntry>,
    },
}

impl HeldOut {
    pub(crate) fn count(&self) -> usize {
        match self {
            HeldOut::Simulated { count, .. } => *count,
            HeldOut::Recorded { entries, .. } => entries.len(),
        }
    }
}

/// What the held-out runs say about a model: each run's maximum smoothed score (for the
/// threshold) and about 20,000 random transitions (for r²).
pub(crate) fn held_out_pass(
    m: &DbnModel,
    held: &HeldOut,
    loaded: &LoadedConfig,
    window: usize,
    threads: usize,
    groups: &[GroupDefinition],
    checks: &GuardedChecks,
) -> Result<HeldOutFigures, CliError> {
    let n = held.count();
    let stride = (n * ROWS_PER_RUN).div_ceil(20_000).max(1);
    type Slot = (f64, TransitionSample, Vec<f32>, Vec<f64>, Vec<f64>);
    let slots: Vec<std::sync::Mutex<Option<Slot>>> =
        (0..n).map(|_| std::sync::Mutex::new(None)).collect();
    let look_slots: Vec<std::sync::Mutex<Option<[f64; HORIZONS.len()]>>> =
        (0..n).map(|_| std::sync::Mutex::new(None)).collect();
    let period_s = loaded.config.clock.period_ns as f64 * 1e-9;
    let set = FeatureSet::for_kind(m.kind);
    let take = |i: usize, t: &models::Trajectory| {
        let max = trajectory_maximum(m, t, window);
        let sample = TransitionSample::of_trajectory(t, m.lag(), stride, i as u64);
        let series = if groups.is_empty() {
            Vec::new()
        } else {
            group_excess_series(m, groups, t, window)
        };
        let rate_maxima = run_maxima(&checks.pairs, checks.window, checks.period_s, t);
        let relation_maxima =
            models::relation_check::run_maxima(&checks.relations, checks.relation_window, t);
        *slots[i].lock().expect("no poison") =
            Some((max, sample, series, rate_maxima, relation_maxima));
    };
    match held {
        HeldOut::Simulated { count, seed } => {
            simulate_runs(
                &loaded.config,
                &specs(*count, &[], *seed),
                threads,
                "held-out runs",
                |i, run| {
                    take(i, &run.trajectory);
                    if let Some(look) = &m.lookahead {
                        *look_slots[i].lock().expect("no poison") =
                            Some(lookahead::run_maxima(look, set, &run, period_s));
                    }
                },
            )?;
        }
        HeldOut::Recorded { dir, entries } => {
            let results = parallel_map(entries.len(), threads, &|k| {
                dataset_dir::read_run(dir, &entries[k]).map(|t| take(k, &t))
            });
            results.into_iter().collect::<Result<Vec<()>, _>>()?;
        }
    }
    let mut maxima = Vec::with_capacity(n);
    let mut sample = TransitionSample::new(m.width());
    let mut group_series = Vec::with_capacity(n);
    let mut rate_maxima = Vec::with_capacity(n);
    let mut relation_maxima = Vec::with_capacity(n);
    for s in slots {
        if let Some((max, part, series, rates, relations)) = s.into_inner().expect("no poison") {
            maxima.push(max);
            sample.append(&part);
            group_series.push(series);
            rate_maxima.push(rates);
            relation_maxima.push(relations);
        }
    }
    let lookahead_maxima = look_slots
        .into_iter()
        .filter_map(|s| s.into_inner().expect("no poison"))
        .collect();
    Ok(HeldOutFigures {
        maxima,
        sample,
        lookahead_maxima,
        group_series,
        rate_maxima,
        relation_maxima,
    })
}

/// The rate checks and the relation checks the held-out runs calibrate (no pairs, no
/// relations: none).
pub(crate) struct GuardedChecks {
    /// The pairs.
    pub(crate) pairs: Vec<RatePair>,
    /// Window, transitions.
    pub(crate) window: usize,
    /// Seconds per transition.
    pub(crate) period_s: f64,
    /// The relations, fitted on the training runs.
    pub(crate) relations: Vec<FittedRelation>,
    /// The relation checks' window, states.
    pub(crate) relation_window: usize,
}

/// What the held-out runs say about a model.
pub(crate) struct HeldOutFigures {
    /// Each run's maximum smoothed score.
    pub(crate) maxima: Vec<f64>,
    /// About 20,000 random transitions.
    pub(crate) sample: TransitionSample,
    /// Each run's maximum lookahead score per horizon (simulated runs of a model with one).
    pub(crate) lookahead_maxima: Vec<[f64; HORIZONS.len()]>,
    /// Each run's per-transition group excess sums (empty without groups), in run order.
    pub(crate) group_series: Vec<Vec<f32>>,
    /// Each run's largest rate-check residual per pair, in run order.
    pub(crate) rate_maxima: Vec<Vec<f64>>,
    /// Each run's largest relation-check window mean per relation, in run order.
    pub(crate) relation_maxima: Vec<Vec<f64>>,
}
