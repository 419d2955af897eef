//! What a count of runs can carry: a detection rate's 95 % interval (Wilson's score interval,
//! which stays inside [0, 1] and is honest at 0 of n and n of n), and delay quantiles.

/// The 95 % Wilson score interval of `k` successes in `n` trials, as fractions; `(NaN, NaN)` when
/// `n` is 0.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// `k/n [lo–hi %]`: a count with its 95 % interval.
pub fn count_with_interval(k: usize, n: usize) -> String {
    if n == 0 {
        return "0/0".into();
    }
    let (lo, hi) = wilson(k, n);
    format!("{k}/{n} [{:.0}–{:.0} %]", lo * 100.0, hi * 100.0)
}

/// The `q`-quantile of `v` (linear interpolation between order statistics; NaN when empty).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos.fract());
    if i + 1 < s.len() {
        s[i] + frac * (s[i + 1] - s[i])
    } else {
        s[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_the_textbook_values_and_stay_in_range() {
        // 0 of 20: [0, 16.1 %]; 20 of 20: [83.9 %, 100 %]; 17 of 20: [64.0 %, 94.8 %].
        let close = |a: f64, b: f64| (a - b).abs() < 1e-3;
        let (lo, hi) = wilson(0, 20);
        assert!(close(lo, 0.0) && close(hi, 0.1611), "{lo} {hi}");
        let (lo, hi) = wilson(20, 20);
        assert!(close(lo, 0.8389) && close(hi, 1.0), "{lo} {hi}");
        let (lo, hi) = wilson(17, 20);
        assert!(close(lo, 0.6396) && close(hi, 0.9476), "{lo} {hi}");
        // 0 of 400 false alarms: at most 0.95 %.
        assert!(close(wilson(0, 400).1, 0.00951));
        assert!(wilson(0, 0).0.is_nan());
        assert_eq!(count_with_interval(17, 20), "17/20 [64–95 %]");
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [5.0, 1.0, 3.0, f64::NAN, 2.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.9), 4.6);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
