//! ROC curves, AUC, thresholds at a false-positive rate, and time to detect.
//!
//! Definitions (method.md §5):
//! - A point is flagged when its score is **at or above** the threshold θ.
//! - The ROC has one point per distinct score value taken as θ (descending), plus (0, 0) and
//!   (1, 1); tied scores move together, so a tie between positives and negatives is a diagonal
//!   segment. The AUC is the trapezoidal area, which equals P(s₊ > s₋) + ½ P(s₊ = s₋).
//! - θ at FPR α is the smallest distinct score whose FPR = |{negatives ≥ θ}| / |negatives| is
//!   at most α (a tie group that would push the FPR over α is left out whole); with no such
//!   score, θ = +∞ (nothing flagged).
//! - Time to detect: the number of ticks from the onset to the first point in `[onset, end)` at
//!   or above θ; an event with no such point is not detected.

/// A ROC curve and its area.
#[derive(Debug, Clone, PartialEq)]
pub struct Roc {
    /// (FPR, TPR) from (0, 0) to (1, 1).
    pub points: Vec<(f64, f64)>,
    /// Area under the curve.
    pub auc: f64,
    /// Positives and negatives it was computed from.
    pub counts: (usize, usize),
}

/// Sorts scores descending (NaN last) for the functions below.
pub fn sort_descending(scores: &mut [f64]) {
    scores.sort_by(|a, b| b.total_cmp(a));
}

/// The ROC of positives `pos` against negatives `neg`, both sorted descending.
pub fn roc(pos: &[f64], neg: &[f64]) -> Roc {
    let (np, nn) = (pos.len(), neg.len());
    let mut points = vec![(0.0, 0.0)];
    let (mut i, mut j) = (0usize, 0usize);
    let mut auc = 0.0;
    let (mut fpr0, mut tpr0) = (0.0, 0.0);
    while i < np || j < nn {
        let next = match (pos.get(i), neg.get(j)) {
            (Some(&a), Some(&b)) => {
                if a.total_cmp(&b).is_ge() {
                    a
                } else {
                    b
                }
            }
            (Some(&a), None) => a,
            (None, Some(&b)) => b,
            (None, None) => unreachable!(),
        };
        while i < np && pos[i].total_cmp(&next).is_eq() {
            i += 1;
        }
        while j < nn && neg[j].total_cmp(&next).is_eq() {
            j += 1;
        }
        let tpr = if np > 0 { i as f64 / np as f64 } else { 0.0 };
        let fpr = if nn > 0 { j as f64 / nn as f64 } else { 0.0 };
        auc += (fpr - fpr0) * (tpr + tpr0) / 2.0;
        points.push((fpr, tpr));
        (fpr0, tpr0) = (fpr, tpr);
    }
    if points.last() != Some(&(1.0, 1.0)) {
        auc += (1.0 - fpr0) * (1.0 + tpr0) / 2.0;
        points.push((1.0, 1.0));
    }
    Roc {
        points,
        auc,
        counts: (np, nn),
    }
}

/// θ at false-positive rate `alpha` for negatives sorted descending (definition above).
pub fn threshold_at_fpr(neg: &[f64], alpha: f64) -> f64 {
    let n = neg.len();
    if n == 0 {
        return f64::NEG_INFINITY;
    }
    let mut theta = f64::INFINITY;
    let mut j = 0usize;
    while j < n {
        let v = neg[j];
        let mut k = j;
        while k < n && neg[k].total_cmp(&v).is_eq() {
            k += 1;
        }
        if k as f64 / n as f64 > alpha {
            break;
        }
        theta = v;
        j = k;
    }
    theta
}

/// Ticks from `onset` to the first score at or above `theta` in `scores[onset..end]`.
pub fn time_to_detect(scores: &[f64], onset: usize, end: usize, theta: f64) -> Option<usize> {
    scores
        .get(onset..end.min(scores.len()))?
        .iter()
        .position(|&s| s >= theta)
}

/// Keeps at most `max` points of a curve (always the first and last), for plotting.
pub fn thin(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 2 {
        return points.to_vec();
    }
    let step = (points.len() - 1) as f64 / (max - 1) as f64;
    (0..max)
        .map(|k| points[((k as f64 * step).round() as usize).min(points.len() - 1)])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted(v: &[f64]) -> Vec<f64> {
        let mut v = v.to_vec();
        sort_descending(&mut v);
        v
    }

    #[test]
    fn roc_and_auc_match_a_hand_computed_case_with_ties() {
        // Positives 0.9, 0.8, 0.5; negatives 0.8, 0.3, 0.2, 0.1.
        // θ = 0.9: TPR 1/3, FPR 0; θ = 0.8 (a tie): TPR 2/3, FPR 1/4; θ = 0.5: 1, 1/4;
        // then FPR 2/4, 3/4, 1 at TPR 1.
        let r = roc(&sorted(&[0.5, 0.9, 0.8]), &sorted(&[0.1, 0.8, 0.2, 0.3]));
        let want = [
            (0.0, 0.0),
            (0.0, 1.0 / 3.0),
            (0.25, 2.0 / 3.0),
            (0.25, 1.0),
            (0.5, 1.0),
            (0.75, 1.0),
            (1.0, 1.0),
        ];
        assert_eq!(r.points.len(), want.len(), "{:?}", r.points);
        for (a, b) in r.points.iter().zip(want) {
            assert!(
                (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12,
                "{a:?} vs {b:?}"
            );
        }
        // P(s+ > s-) + ½ P(=): pairs 3×4 = 12; 0.9 beats 4, 0.8 beats 3 and ties 1, 0.5 beats 3:
        // (4 + 3 + 0.5 + 3) / 12 = 10.5 / 12.
        assert!((r.auc - 10.5 / 12.0).abs() < 1e-12, "{}", r.auc);
        assert_eq!(r.counts, (3, 4));
    }

    #[test]
    fn separable_and_identical_scores_give_one_and_one_half() {
        assert_eq!(roc(&sorted(&[3.0, 2.0]), &sorted(&[1.0, 0.0])).auc, 1.0);
        let r = roc(&[1.0, 1.0], &[1.0, 1.0, 1.0]);
        assert!((r.auc - 0.5).abs() < 1e-12);
        assert_eq!(r.points, vec![(0.0, 0.0), (1.0, 1.0)]);
    }

    #[test]
    fn the_threshold_at_an_fpr_leaves_out_a_tie_group_that_would_exceed_it() {
        // Ten negatives: 9, 8, 8, 7, then six below.
        let neg = sorted(&[9.0, 8.0, 8.0, 7.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(threshold_at_fpr(&neg, 0.1), 9.0, "FPR 0.1 exactly");
        assert_eq!(threshold_at_fpr(&neg, 0.2), 9.0, "8 would make it 0.3");
        assert_eq!(threshold_at_fpr(&neg, 0.3), 8.0);
        assert_eq!(
            threshold_at_fpr(&neg, 0.05),
            f64::INFINITY,
            "nothing flagged"
        );
        assert_eq!(threshold_at_fpr(&neg, 1.0), 0.0);
    }

    #[test]
    fn time_to_detect_counts_from_the_onset_and_only_within_the_event() {
        let s = [0.0, 5.0, 0.0, 1.0, 2.0, 6.0, 0.0, 9.0];
        assert_eq!(
            time_to_detect(&s, 2, 7, 5.0),
            Some(3),
            "tick 5 is 3 after onset 2"
        );
        assert_eq!(
            time_to_detect(&s, 2, 5, 5.0),
            None,
            "the 5.0 before onset does not count"
        );
        assert_eq!(time_to_detect(&s, 2, 100, 8.5), Some(5));
        assert_eq!(time_to_detect(&s, 9, 12, 0.0), None);
    }

    #[test]
    fn thinning_keeps_the_ends() {
        let pts: Vec<(f64, f64)> = (0..101).map(|i| (i as f64, 0.0)).collect();
        let t = thin(&pts, 11);
        assert_eq!(t.len(), 11);
        assert_eq!(t[0], (0.0, 0.0));
        assert_eq!(t[10], (100.0, 0.0));
    }
}
