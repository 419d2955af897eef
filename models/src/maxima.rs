//! Thresholds from per-run maxima of normal runs: the split-conformal order statistic, or, where
//! the runs are too few for the bound asked, the exponential-tail extrapolation
//! ([`crate::tail`]). Used for the smoothed NLL's threshold ([`crate::calibration`]) and the
//! per-group CUSUMs' ([`crate::group_cusum`]); and the largest of them, which the guarded
//! checks ([`crate::rate_check`], [`crate::relation_check`]) put their thresholds above.

use crate::calibrated::Calibration;

/// The largest of entry `k` over `maxima` (one entry per run), at least 0; NaN when any run's
/// entry is NaN or missing, so that a broken run cannot calibrate a threshold. By the order
/// statistics alone, a new normal run exceeds the largest of `n` runs' maxima with probability
/// at most `1/(n+1)`.
pub(crate) fn largest_of(maxima: &[Vec<f64>], k: usize) -> f64 {
    maxima
        .iter()
        .map(|m| m.get(k).copied().unwrap_or(f64::NAN))
        .fold(0.0_f64, |a, b| {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        })
}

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

#[cfg(test)]
mod tests {
    #[test]
    fn the_largest_of_the_runs_is_nan_when_any_run_is_broken() {
        let runs = vec![vec![1.0, 2.0], vec![3.0, 0.5]];
        assert_eq!(super::largest_of(&runs, 0), 3.0);
        assert_eq!(super::largest_of(&runs, 1), 2.0);
        assert!(super::largest_of(&runs, 2).is_nan(), "a missing entry");
        assert!(super::largest_of(&[vec![f64::NAN], vec![1.0]], 0).is_nan());
    }
}
