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
use crate::group_cusum::GroupDefinition;
use crate::model::DbnModel;
use crate::smoothing::Smoother;

pub use crate::calibrated::Calibration;
pub use crate::maxima::{calibrate_maxima, calibrate_maxima_with_tail};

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

/// Per-transition excess sums of `groups` over `trajectory` under `model`, for calibrating
/// per-group CUSUMs ([`crate::group_cusum::GroupCusum::calibrate`]): one row of `groups.len()`
/// values per transition, as `f32` (calibration keeps many runs of them), from the `window`-th
/// transition on: the CUSUMs start when the smoothed NLL's window is full, as the monitor's do
/// (a start-up transient is never accumulated).
pub fn group_excess_series(
    model: &DbnModel,
    groups: &[GroupDefinition],
    trajectory: &Trajectory,
    window: usize,
) -> Vec<f32> {
    let width = model.width();
    let mut per_var = vec![0.0; width];
    let mut excess = vec![0.0; width];
    let mut out = Vec::with_capacity(trajectory.len() * groups.len());
    for (prev, next) in trajectory
        .transitions(model.lag())
        .skip(window.saturating_sub(1))
    {
        model.score_with_excess(prev, next, &mut per_var, &mut excess);
        for g in groups {
            out.push(g.excess_of(&excess) as f32);
        }
    }
    out
}
