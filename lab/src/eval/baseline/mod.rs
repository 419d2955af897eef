//! Detectors a user could build in an afternoon, scored on the evaluation's runs beside the
//! DBNs so that the report shows where the DBN earns its keep: a ridge VAR(1) on every variable
//! ([`var1`]) and PCA reconstruction error ([`pca`]).
//!
//! Both are fitted on normal runs of their own (a seed stream neither the training of the DBNs
//! nor the test runs use), smoothed over the same window as the DBN's NLL, and given a
//! deployable threshold the same way in spirit: the largest smoothed score over further
//! held-out normal runs, so that a new normal run exceeds it with probability at most
//! `1/(n+1)` for `n` calibration runs (exchangeability).

pub mod pca;
pub mod var1;

use models::moments::Moments;
use models::{Group, Schema, Trajectory};
use sabir_config::SabirConfig;

use crate::batch::simulate_runs;
use crate::eval::scoring::RunScores;
use crate::events::{self, RunError, RunKind};
use pca::PcaSpe;
use var1::RidgeVar1;

/// The mean and `1/σ` of each of the first `width` coordinates of `moments` (the state before
/// each transition); `1/σ` is 0 for a variable constant in training, which then carries nothing.
pub(crate) fn standardization(
    moments: &Moments,
) -> (nalgebra::DVector<f64>, nalgebra::DVector<f64>) {
    let width = moments.mean.len() / 2;
    let cov = moments.covariance();
    let mean = moments.mean.rows(0, width).into_owned();
    let scale = nalgebra::DVector::from_fn(width, |j, _| {
        let s = cov[(j, j)].max(0.0).sqrt();
        if s > 1e-12 * (1.0 + mean[j].abs()) {
            1.0 / s
        } else {
            0.0
        }
    });
    (mean, scale)
}

/// Seeds of the baselines' runs are this stream XOR the evaluation's `--seed`.
const BASELINE_STREAM: u64 = 0xBA5E_11FE_0000_0000;

/// The ridge penalty of the VAR(1), on standardized inputs.
pub const VAR1_RIDGE: f64 = 1e-3;

/// The share of the standardized variance the PCA's components keep.
pub const PCA_VARIANCE_KEPT: f64 = 0.99;

/// Why a baseline could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum BaselineError {
    /// Too few transitions to fit from.
    #[error("a baseline needs at least 2 training transitions, got {0}")]
    TooFewTransitions(usize),
    /// A fit's equations have no solution.
    #[error("{0} are singular")]
    Singular(&'static str),
    /// A simulation failed.
    #[error(transparent)]
    Simulation(#[from] RunError),
}

/// One baseline detector.
#[derive(Debug, Clone, PartialEq)]
pub enum Baseline {
    /// Ridge VAR(1): the NLL of each transition.
    Var1(RidgeVar1),
    /// PCA: the SPE of each state.
    Pca(PcaSpe),
}

impl Baseline {
    /// Short name, as the report's tables and `scores.csv` give it.
    pub fn name(&self) -> &'static str {
        match self {
            Baseline::Var1(_) => "var1",
            Baseline::Pca(_) => "pca",
        }
    }

    /// What it is, in a few words.
    pub fn describe(&self) -> String {
        match self {
            Baseline::Var1(_) => format!(
                "ridge VAR(1) of every hardware and software variable on the whole previous state (λ = {VAR1_RIDGE} on standardized inputs), residual NLL"
            ),
            Baseline::Pca(p) => format!(
                "PCA of the standardized state ({} components keep {:.0} % of the variance), squared reconstruction error",
                p.components(),
                PCA_VARIANCE_KEPT * 100.0
            ),
        }
    }

    /// The point score of every row (NaN where there is none: a VAR(1)'s first row).
    pub fn point_scores(&self, run: &Trajectory) -> Vec<f64> {
        let mut out = vec![f64::NAN; run.len()];
        match self {
            Baseline::Var1(v) => {
                let mut scratch = v.scratch();
                for (t, o) in out.iter_mut().enumerate().skip(1) {
                    *o = v.score(run.row(t - 1), run.row(t), &mut scratch);
                }
            }
            Baseline::Pca(p) => {
                let mut scratch = p.scratch();
                for (t, o) in out.iter_mut().enumerate() {
                    *o = p.score(run.row(t), &mut scratch);
                }
            }
        }
        out
    }

    /// The run's scores as the evaluation's analysis reads them: the mean point score of the
    /// last `window` rows at every row from `window` on (NaN before, as for the DBN's smoothed
    /// NLL); no predictions, no deployable flags (the threshold is applied to the smoothed
    /// score).
    pub fn run_scores(&self, run: &Trajectory, window: usize) -> RunScores {
        let points = self.point_scores(run);
        let smoothed = smooth(&points, window);
        let max_smoothed = smoothed
            .iter()
            .copied()
            .filter(|v| !v.is_nan())
            .fold(f64::NEG_INFINITY, f64::max);
        RunScores {
            smoothed,
            predictions: Vec::new(),
            lookahead: Vec::new(),
            tip_errors: Default::default(),
            max_smoothed,
            deployable_flags: Vec::new(),
            margins: Vec::new(),
        }
    }
}

/// The mean of the last `window` points at each row from `window` on; NaN before (the
/// monitor's own smoother, `models::smoothing`, over the points from row 1: a VAR(1) has none at
/// row 0, and no full window from row `window` on reaches back to it).
fn smooth(points: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut smoother = models::smoothing::Smoother::new(window);
    (0..points.len())
        .map(|t| {
            if t == 0 {
                return f64::NAN;
            }
            let mean = smoother.push(points[t]);
            if t < window { f64::NAN } else { mean }
        })
        .collect()
}

/// A baseline with its deployable threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedBaseline {
    /// The detector.
    pub baseline: Baseline,
    /// The largest smoothed score over the calibration runs.
    pub threshold: f64,
    /// Normal runs it was fitted on.
    pub training_runs: usize,
    /// Normal runs its threshold was calibrated on.
    pub calibration_runs: usize,
}

/// Fits both baselines on `runs` simulated normal runs and calibrates their thresholds on
/// `runs` more, at smoothing `window`, the runs drawn from `seed`'s baseline stream.
pub fn fit(
    config: &SabirConfig,
    schema: &Schema,
    runs: usize,
    window: usize,
    seed: u64,
    threads: usize,
) -> Result<Vec<FittedBaseline>, BaselineError> {
    let specs = events::specs(2 * runs, &[], seed ^ BASELINE_STREAM);
    let (training, calibration) = specs.split_at(runs);
    // Each run's moments by its index, merged in run order: the sums (and so the fits and
    // every baseline score) are the same whichever thread finished first.
    let parts: std::sync::Mutex<Vec<(usize, Moments)>> = std::sync::Mutex::new(Vec::new());
    simulate_runs(
        config,
        training,
        threads,
        "baseline training runs",
        |i, run| {
            debug_assert_eq!(run.spec.kind, RunKind::Normal);
            let m = Moments::of_trajectory(&run.trajectory, 1);
            parts.lock().expect("no poison").push((i, m));
        },
    )?;
    let mut parts = parts.into_inner().expect("no poison");
    parts.sort_unstable_by_key(|(i, _)| *i);
    let mut moments = Moments::empty(schema.len());
    for (_, p) in &parts {
        moments.merge(p);
    }
    let mut outputs = schema.indices(Group::Hardware);
    outputs.extend(schema.indices(Group::Software));
    outputs.sort_unstable();
    let baselines = [
        Baseline::Var1(RidgeVar1::fit(&moments, &outputs, VAR1_RIDGE)?),
        Baseline::Pca(PcaSpe::fit(&moments, PCA_VARIANCE_KEPT)?),
    ];
    let maxima = std::sync::Mutex::new(vec![f64::NEG_INFINITY; baselines.len()]);
    simulate_runs(
        config,
        calibration,
        threads,
        "baseline calibration runs",
        |_, run| {
            let peaks: Vec<f64> = baselines
                .iter()
                .map(|b| b.run_scores(&run.trajectory, window).max_smoothed)
                .collect();
            let mut m = maxima.lock().expect("no poison");
            for (acc, p) in m.iter_mut().zip(peaks) {
                *acc = acc.max(p);
            }
        },
    )?;
    let maxima = maxima.into_inner().expect("no poison");
    Ok(baselines
        .into_iter()
        .zip(maxima)
        .map(|(baseline, threshold)| FittedBaseline {
            baseline,
            threshold,
            training_runs: runs,
            calibration_runs: runs,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_starts_with_a_full_window() {
        let s = smooth(&[f64::NAN, 1.0, 2.0, 3.0, 4.0], 2);
        assert!(s[0].is_nan() && s[1].is_nan());
        assert_eq!(&s[2..], &[1.5, 2.5, 3.5]);
    }
}
