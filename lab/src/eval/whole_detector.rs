//! The monitor's whole detector as the evaluation sees it: the detection margin
//! ([`RunScores::margins`](crate::eval::scoring::RunScores): the smoothed NLL, CUSUMs, rate,
//! drive and contact checks, each over its own threshold, the largest taken) ranked as
//! [`analysis::detection`](crate::eval::analysis::detection) ranks the smoothed NLL, with the
//! same labels. Scaling every threshold by one factor traces its ROC; the deployable thresholds
//! are its point at margin 1, and the paper's operating point (FPR 0.06 per point) is another.

use crate::eval::analysis::{EvalRun, PAPER_FPR, event_points, merge_sorted, normal_points};
use crate::eval::intervals::quantile;
use crate::eval::metrics::{Roc, roc, threshold_at_fpr, time_to_detect};
use crate::events::RunKind;

/// The whole detector of one model for one event kind.
#[derive(Debug, Clone, PartialEq)]
pub struct WholeDetector {
    /// The ROC of the margin.
    pub roc: Roc,
    /// The margin at FPR 0.06 per point (1 would be the deployable thresholds).
    pub theta: f64,
    /// Events detected at `theta`, and runs of this kind with an onset.
    pub detected: (usize, usize),
    /// Median time to detect at `theta` over the detected events, ms.
    pub median_ms: f64,
    /// 90th percentile of the time to detect at `theta`, ms.
    pub p90_ms: f64,
    /// What chance gives at `theta`: the median wait from a row of a normal run to its next
    /// row at or above `theta`, ms (+∞ where most rows have none after them). At 6 % of the
    /// points flagged, a delay near this one says the event was "detected" by the flag rate.
    pub chance_median_ms: f64,
}

/// The margins of model `m` over the normal runs, sorted descending (shared by every event
/// kind's [`whole_detector`]); `None` when the runs carry no margins for `m` (a model without a
/// calibration, a baseline).
pub fn normal_margins(runs: &[EvalRun], m: usize) -> Option<Vec<f64>> {
    let without = runs
        .iter()
        .any(|r| r.scores[m].margins.is_empty() && !r.scores[m].smoothed.is_empty());
    (!without).then(|| normal_points(runs, |r| &r.scores[m].margins))
}

/// The whole detector of model `m` for event `kind`, given `m`'s [`normal_margins`]; delays at
/// `ms_per_tick`.
pub fn whole_detector(
    runs: &[EvalRun],
    m: usize,
    kind: RunKind,
    normal: &[f64],
    ms_per_tick: f64,
) -> WholeDetector {
    let (pos, extra_neg) = event_points(runs, kind, |r| &r.scores[m].margins);
    let neg = merge_sorted(normal, &extra_neg);
    let theta = threshold_at_fpr(&neg, PAPER_FPR);
    let events: Vec<&EvalRun> = runs
        .iter()
        .filter(|r| r.kind == kind && r.onset.is_some())
        .collect();
    let delays: Vec<f64> = events
        .iter()
        .filter_map(|r| {
            let s = &r.scores[m].margins;
            let on = r.onset?;
            time_to_detect(s, on, r.end.unwrap_or(s.len()), theta).map(|t| t as f64 * ms_per_tick)
        })
        .collect();
    let mut waits: Vec<f64> = runs
        .iter()
        .filter(|r| r.kind == RunKind::Normal)
        .flat_map(|r| waits_to_next_flag(&r.scores[m].margins, theta))
        .collect();
    waits.sort_by(f64::total_cmp);
    WholeDetector {
        roc: roc(&pos, &neg),
        theta,
        detected: (delays.len(), events.len()),
        median_ms: quantile(&delays, 0.5),
        p90_ms: quantile(&delays, 0.9),
        chance_median_ms: waits
            .get(waits.len() / 2)
            .map_or(f64::NAN, |w| w * ms_per_tick),
    }
}

/// For every scored row of `series`, the rows to the first row at or after it at or above
/// `theta` (0 on a flagged row; +∞ when none follows).
fn waits_to_next_flag(series: &[f64], theta: f64) -> Vec<f64> {
    let mut waits = Vec::with_capacity(series.len());
    let mut next = f64::INFINITY;
    for (row, &v) in series.iter().enumerate().rev() {
        if v >= theta {
            next = row as f64;
        }
        if !v.is_nan() {
            waits.push(next - row as f64);
        }
    }
    waits
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::analysis::tests::run;
    use crate::eval::analysis::{detection, normal_negatives};

    #[test]
    fn the_margin_is_ranked_with_the_same_labels_as_the_smoothed_nll() {
        let nan = f64::NAN;
        let mut normal = run(RunKind::Normal, &[nan, 1.0, 1.0, 1.0], None, None);
        normal.scores[0].margins = vec![nan, 0.1, 0.2, 0.3];
        // The smoothed NLL ranks the event below the normal run; the margin (another
        // statistic crossing) above it, except the pre-onset point.
        let mut event = run(RunKind::Slip, &[nan, 0.9, 0.5, 0.5], Some(2), None);
        event.scores[0].margins = vec![nan, 0.25, 2.0, 1.5];
        let runs = vec![normal, event];
        let neg = normal_negatives(&runs, 0);
        let by_nll = detection(&runs, 0, RunKind::Slip, &neg, 5.0, 0.5);
        assert_eq!(by_nll.roc.auc, 0.0);
        let normal = normal_margins(&runs, 0).expect("margins");
        let by_margin = whole_detector(&runs, 0, RunKind::Slip, &normal, 0.5);
        assert_eq!(
            by_margin.roc.counts,
            (2, 4),
            "the same points as the NLL's ROC"
        );
        assert_eq!(by_margin.roc.auc, 1.0);
        // A model (or baseline) without margins has no whole detector.
        let without = vec![run(RunKind::Normal, &[nan, 1.0], None, None)];
        assert!(normal_margins(&without, 0).is_none());
    }

    #[test]
    fn its_paper_operating_point_allows_six_percent_of_the_negatives() {
        let nan = f64::NAN;
        // 100 normal points 0.00, 0.01, ..., 0.99: FPR 0.06 keeps the top six (0.94..0.99).
        let mut normal = run(RunKind::Normal, &[1.0; 101], None, None);
        normal.scores[0].margins = std::iter::once(nan)
            .chain((0..100).map(|i| f64::from(i) / 100.0))
            .collect();
        // Two encoder runs (onset at row 3): one crosses 0.94 two rows after its onset, one
        // never does; a run without an onset is no event to detect.
        let mut fast = run(RunKind::Encoder, &[1.0; 8], Some(3), None);
        fast.scores[0].margins = vec![nan, 0.0, 0.0, 0.5, 0.6, 0.95, 2.0, 2.0];
        let mut missed = run(RunKind::Encoder, &[1.0; 8], Some(3), None);
        missed.scores[0].margins = vec![nan, 0.0, 0.0, 0.5, 0.6, 0.7, 0.8, 0.9];
        let mut never = run(RunKind::Encoder, &[1.0; 4], None, None);
        never.scores[0].margins = vec![nan, 0.0, 0.0, 0.0];
        let runs = vec![normal, fast, missed, never];
        let normal = normal_margins(&runs, 0).expect("margins");
        let w = whole_detector(&runs, 0, RunKind::Encoder, &normal, 0.5);
        assert_eq!(w.theta, 0.94);
        assert_eq!(w.detected, (1, 2));
        assert_eq!(w.median_ms, 1.0, "two rows at 0.5 ms");
        assert_eq!(w.p90_ms, 1.0);
        // The normal run flags its last six rows (95..100 of 1..=100): from row r ≤ 94 the wait
        // is 95 − r rows; the median of the 100 waits (the 51st smallest) is 45 rows.
        assert_eq!(w.chance_median_ms, 22.5);
    }

    #[test]
    fn the_wait_to_the_next_flag_counts_rows_and_is_infinite_after_the_last() {
        let nan = f64::NAN;
        let waits = waits_to_next_flag(&[nan, 0.0, 1.0, 0.0, 0.0], 0.5);
        // Rows 4, 3 (none after: +∞), 2 (flagged: 0), 1 (one row to row 2); row 0 unscored.
        assert_eq!(waits, vec![f64::INFINITY, f64::INFINITY, 0.0, 1.0]);
    }
}
