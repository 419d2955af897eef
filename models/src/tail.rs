//! Thresholds beyond the largest held-out maximum, from the upper tail of the maxima.
//!
//! A split-conformal threshold needs `1/β − 1` held-out runs; when a bound asks for more than
//! there are, the largest maximum alone is exceeded by a new normal run with probability about
//! `1/(m+1)`. Extreme-value theory gives the next step: above a high threshold `u` the excesses
//! of per-run maxima follow a generalized Pareto distribution (Pickands–Balkema–de Haan), and its
//! quantile at the asked exceedance probability is the threshold.
//!
//! The shape is taken as 0 (an exponential tail, the Gumbel domain of maxima of sums of many
//! light-tailed terms, as a run's largest smoothed NLL is): fitted freely from 40 excesses it
//! scatters by ±0.3 and its quantile 25 times beyond the data by a factor of 3 either way (the
//! test below saw 5.8 to 20.7 for a true 9.2), while the exponential scale (the mean excess)
//! gives about ±12 %. The free shape is still estimated (probability-weighted moments, Hosking &
//! Wallis, Technometrics 1987) and stored: a clearly positive one says the tail is heavier than
//! assumed, and the threshold may be exceeded more often than asked. The extrapolation rests on
//! that tail model: files say that a threshold was extrapolated, and from what.

use serde::{Deserialize, Serialize};

/// Fewest excesses a tail is fitted on.
pub const MIN_EXCESSES: usize = 10;

/// An exponential fit of the excesses over `u` (generalized Pareto with shape 0), with the free
/// shape's estimate for diagnosis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailFit {
    /// The tail's start: the largest maximum not among the excesses.
    pub u: f64,
    /// Maxima above `u` the fit used.
    pub excesses: usize,
    /// Scale σ > 0: the mean excess.
    pub scale: f64,
    /// The free shape ξ the excesses suggest (0: exponential; < 0: bounded; > 0: heavier than
    /// assumed). Not used for the threshold.
    pub shape_estimate: f64,
}

impl TailFit {
    /// The value a new run's maximum exceeds with probability `p`, of `runs` maxima fitted.
    pub fn quantile(&self, p: f64, runs: usize) -> f64 {
        // P(M > u) is estimated by the fraction of excesses; beyond u the tail is Pareto.
        let q = (p * runs as f64 / self.excesses as f64).min(1.0);
        self.u - self.scale * q.ln()
    }
}

/// Fits the tail of `sorted` maxima (ascending, finite): the top tenth of them, at least
/// [`MIN_EXCESSES`]. `None` when there are too few maxima or no spread above `u`.
pub fn fit_tail(sorted: &[f64]) -> Option<TailFit> {
    let m = sorted.len();
    let n = (m / 10).max(MIN_EXCESSES);
    if m < n + 1 {
        return None;
    }
    let u = sorted[m - n - 1];
    let y: Vec<f64> = sorted[m - n..].iter().map(|x| x - u).collect();
    // Probability-weighted moments a_s = E[Y (1 − F(Y))^s], s = 0, 1, with plotting positions.
    let nf = n as f64;
    let a0 = y.iter().sum::<f64>() / nf;
    let a1 = y
        .iter()
        .enumerate()
        .map(|(i, v)| (1.0 - (i as f64 + 1.0 - 0.35) / nf) * v)
        .sum::<f64>()
        / nf;
    if a0.is_nan() || a0 <= 0.0 {
        return None;
    }
    // a0 − 2 a1 → 0 is an ever more sharply bounded tail: report shapes below −1 (uniform
    // excesses) as −1 rather than divide by ~0.
    let d = (a0 - 2.0 * a1).max(a0 / 3.0);
    // Hosking's k = −ξ: k = a0 / (a0 − 2 a1) − 2.
    let shape_estimate = 2.0 - a0 / d;
    (a0.is_finite() && shape_estimate.is_finite()).then_some(TailFit {
        u,
        excesses: n,
        scale: a0,
        shape_estimate,
    })
}

/// The threshold a new run's maximum exceeds with probability `p`, from `sorted` maxima whose
/// largest does not reach that far: the fitted tail's quantile, never below the largest maximum.
pub fn extrapolate(sorted: &[f64], p: f64) -> Option<(f64, TailFit)> {
    let fit = fit_tail(sorted)?;
    let largest = *sorted.last()?;
    let threshold = fit.quantile(p, sorted.len()).max(largest);
    threshold.is_finite().then_some((threshold, fit))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic uniforms in (0, 1) (SplitMix64).
    fn uniforms(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = s;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                z ^= z >> 31;
                ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            })
            .collect()
    }

    fn sorted(mut v: Vec<f64>) -> Vec<f64> {
        v.sort_by(f64::total_cmp);
        v
    }

    #[test]
    fn an_exponential_tail_extrapolates_to_its_true_quantile() {
        // Exp(1): P(X > x) = e^-x, so the 1e-4 quantile is ln 1e4 = 9.21.
        let mut estimates: Vec<f64> = (1..=20)
            .map(|seed| {
                let x = sorted(uniforms(400, seed).iter().map(|u| -u.ln()).collect());
                let (t, fit) = extrapolate(&x, 1e-4).unwrap();
                assert!(t >= *x.last().unwrap());
                assert_eq!(fit.excesses, 40);
                t
            })
            .collect();
        estimates.sort_by(f64::total_cmp);
        let median = (estimates[9] + estimates[10]) / 2.0;
        assert!((8.5..10.0).contains(&median), "median {median}, true 9.21");
        assert!(
            estimates[0] > 6.5 && estimates[19] < 13.0,
            "{estimates:?} around 9.21"
        );
    }

    #[test]
    fn a_gumbel_tail_of_maxima_is_exceeded_about_as_often_as_asked() {
        // Maxima of normal runs behave like Gumbel variables: fit on 400, count exceedances of
        // the 1e-3 threshold in 100 000 fresh draws.
        let gumbel = |u: f64| -(-u.ln()).ln();
        let x = sorted(uniforms(400, 7).into_iter().map(gumbel).collect());
        let (t, _) = extrapolate(&x, 1e-3).unwrap();
        let fresh = uniforms(100_000, 99);
        let over = fresh.into_iter().map(gumbel).filter(|&v| v > t).count();
        assert!(
            (20..=400).contains(&over),
            "{over} of 100000 above, 100 asked"
        );
    }

    #[test]
    fn too_few_maxima_or_no_spread_fit_nothing() {
        assert!(fit_tail(&[1.0; 5]).is_none());
        assert!(fit_tail(&[2.0; 100]).is_none());
    }

    #[test]
    fn a_bounded_tail_is_recognized_and_never_falls_below_the_largest_maximum() {
        let x = sorted(uniforms(400, 3));
        let (t, fit) = extrapolate(&x, 1e-5).unwrap();
        assert!(
            fit.shape_estimate < -0.5,
            "uniform: a bounded tail, shape {}",
            fit.shape_estimate
        );
        // Assumed exponential: conservative for a bounded tail.
        assert!(t >= *x.last().unwrap() && t < 1.5, "{t}");
    }
}
