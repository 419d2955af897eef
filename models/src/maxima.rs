//! Thresholds from per-run maxima of normal runs: the split-conformal order statistic, or, where
//! the runs are too few for the bound asked, the exponential-tail extrapolation
//! ([`crate::tail`]). Used for the smoothed NLL's threshold ([`crate::calibration`]) and the
//! per-group CUSUMs' ([`crate::group_cusum`]).

use crate::calibrated::Calibration;

/// Calibrates a threshold from the per-run maxima of held-out normal runs (computed as they
/// were simulated or read, see [`crate::calibration::trajectory_maximum`]).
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
