//! Deployable thresholds from normal data alone. The paper's per-point FPR of 0.06 would mean a
//! false alarm every few milliseconds at 2 kHz; instead the threshold bounds the probability that
//! a whole normal run raises any alarm.
//!
//! Method (split conformal on per-run maxima): score each held-out normal trajectory (never used
//! for training) with the smoothed NLL, skipping the first `window − 1` transitions (the window is
//! not full yet), and take its maximum `M_i`. With `m` maxima, the threshold is the
//! `⌈(m+1)(1−β)⌉`-th smallest; then, if runs are exchangeable, a new normal run exceeds it with
//! probability at most β. When `m` is too small for that order statistic, the largest maximum is
//! used and the bound is reported as not guaranteed ([`calibrate_maxima`]), or the threshold is
//! extrapolated from the maxima's upper tail ([`calibrate_maxima_with_tail`], [`crate::tail`]).

use crate::data::{Dataset, Trajectory};
use crate::model::DbnModel;
use crate::smoothing::Smoother;

pub use crate::calibrated::Calibration;

/// The maximum smoothed NLL of one trajectory (after the window fills).
pub fn trajectory_maximum(model: &DbnModel, trajectory: &Trajectory, window: usize) -> f64 {
    let mut per = vec![0.0; model.width()];
    let mut s = Smoother::new(window);
    let mut max = f64::NEG_INFINITY;
    for (x, y) in trajectory.transitions(model.lag()) {
        let m = s.push(model.score(x, y, &mut per));
        if s.is_warm() {
            max = max.max(m);
        }
    }
    max
}

/// The maximum smoothed NLL of each trajectory (after the window fills).
pub fn run_maxima(model: &DbnModel, data: &Dataset, window: usize) -> Vec<f64> {
    data.trajectories
        .iter()
        .map(|t| trajectory_maximum(model, t, window))
        .collect()
}

/// Calibrates a threshold on held-out normal trajectories.
pub fn calibrate(
    model: &DbnModel,
    held_out: &Dataset,
    window: usize,
    beta: f64,
    source: &str,
) -> Calibration {
    calibrate_maxima(run_maxima(model, held_out, window), window, beta, source)
}

/// Calibrates a threshold from the per-run maxima of held-out normal runs (computed as they
/// were simulated or read, see [`trajectory_maximum`]).
pub fn calibrate_maxima(maxima: Vec<f64>, window: usize, beta: f64, source: &str) -> Calibration {
    let mut maxima: Vec<f64> = maxima.into_iter().filter(|m| m.is_finite()).collect();
    maxima.sort_by(f64::total_cmp);
    let m = maxima.len();
    let rank = ((m as f64 + 1.0) * (1.0 - beta)).ceil() as usize;
    let (threshold, bound_holds) = if m > 0 && rank >= 1 && rank <= m {
        (maxima[rank - 1], true)
    } else {
        (maxima.last().copied().unwrap_or(f64::INFINITY), false)
    };
    Calibration {
        threshold,
        beta,
        bound_holds,
        window,
        runs: m,
        maxima,
        source: source.to_owned(),
        tail: None,
    }
}

/// As [`calibrate_maxima`], but when the maxima are too few for β the threshold is the fitted
/// upper tail's quantile at β (never below the largest maximum) instead of the largest maximum.
/// Falls back to the largest maximum when no tail can be fitted (fewer than 11 maxima).
pub fn calibrate_maxima_with_tail(
    maxima: Vec<f64>,
    window: usize,
    beta: f64,
    source: &str,
) -> Calibration {
    let mut c = calibrate_maxima(maxima, window, beta, source);
    if !c.bound_holds
        && let Some((threshold, fit)) = crate::tail::extrapolate(&c.maxima, beta)
    {
        c.threshold = threshold;
        c.tail = Some(fit);
    }
    c
}
