//! From per-run scores to the paper's tables: detection ROC per event kind and model with the
//! time to detect at FPR 0.06, the same at the model's deployable (calibrated) threshold with the
//! false alarms on the normal runs, and prediction ROC per horizon with the lead time.
//!
//! Labels (method.md §5):
//! - Detection, event kind K: points of K's runs in `[onset, end)` are positive; every other
//!   point of K's runs (before the onset, after the end) and every point of the normal runs is
//!   negative; runs of other event kinds are not in K's ROC. Points without a score (the first
//!   `window` of a run) are left out.
//! - Prediction, horizon k (model steps; `W = k·lag` ticks), event kind K: a strided point of a
//!   K run before its onset is positive if the event starts within `W` ticks
//!   (`onset − W ≤ row < onset`), negative otherwise; points at or after the onset are left out
//!   (the event is no longer ahead); points of normal runs are negative. A rollout that diverges
//!   (NaN score) counts as +∞: the reference is as unlikely as it gets.
//! - Lead time: from the first positive-window point at or above θ to the onset.

use crate::eval::intervals::quantile;
use crate::eval::metrics::{Roc, roc, sort_descending, threshold_at_fpr, time_to_detect};
use crate::eval::scoring::{HORIZONS, RunScores};
use crate::events::RunKind;

/// The paper's operating point.
pub const PAPER_FPR: f64 = 0.06;

/// One evaluated run: labels and its scores under every model.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRun {
    /// Kind.
    pub kind: RunKind,
    /// First positive row.
    pub onset: Option<usize>,
    /// First row after the event.
    pub end: Option<usize>,
    /// First row the event's cause acted (a sweep's stray), or the onset.
    pub cause: Option<usize>,
    /// Scores per model, in the order the models were given.
    pub scores: Vec<RunScores>,
}

/// Detection figures of one model for one event kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The ROC.
    pub roc: Roc,
    /// θ at FPR 0.06.
    pub theta: f64,
    /// Events detected at θ, and runs of this kind.
    pub detected: (usize, usize),
    /// Mean time to detect over detected events, ms.
    pub mean_delay_ms: f64,
    /// Longest time to detect over detected events, ms.
    pub max_delay_ms: f64,
    /// At the deployable threshold: events detected.
    pub deployed_detected: usize,
    /// At the deployable threshold: mean time to detect, ms.
    pub deployed_delay_ms: f64,
    /// At the deployable threshold: median time to detect, ms.
    pub deployed_median_ms: f64,
    /// At the deployable threshold: 90th percentile of the time to detect, ms.
    pub deployed_p90_ms: f64,
}

/// Prediction figures of one model, horizon and event kind.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictionFigures {
    /// The ROC.
    pub roc: Roc,
    /// θ at FPR 0.06.
    pub theta: f64,
    /// Events predicted (a positive-window point at or above θ), and runs of this kind.
    pub predicted: (usize, usize),
    /// Mean lead time over predicted events, ms.
    pub mean_lead_ms: f64,
}

/// The mean of `v` (NaN when empty).
pub(crate) fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Sorted negative scores of model `m` from the normal runs (shared by every event kind).
pub fn normal_negatives(runs: &[EvalRun], m: usize) -> Vec<f64> {
    normal_points(runs, |r| &r.scores[m].smoothed)
}

/// The scored rows (NaN left out) of every normal run under the per-row scores `series` picks,
/// sorted descending: the negatives every event kind's ROC shares.
pub(crate) fn normal_points<'a>(
    runs: &'a [EvalRun],
    series: impl Fn(&'a EvalRun) -> &'a [f64],
) -> Vec<f64> {
    let mut neg: Vec<f64> = runs
        .iter()
        .filter(|r| r.kind == RunKind::Normal)
        .flat_map(|r| series(r).iter().copied().filter(|s| !s.is_nan()))
        .collect();
    sort_descending(&mut neg);
    neg
}

/// Merges two descending-sorted vectors.
pub(crate) fn merge_sorted(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        let take_a = j >= b.len() || (i < a.len() && a[i].total_cmp(&b[j]).is_ge());
        if take_a {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out
}

/// The points of `kind`'s runs under the per-row scores `series` picks, sorted descending:
/// positives (rows in `[onset, end)`) and negatives (every other row); rows without a score
/// (NaN) left out.
pub(crate) fn event_points<'a>(
    runs: &'a [EvalRun],
    kind: RunKind,
    series: impl Fn(&'a EvalRun) -> &'a [f64],
) -> (Vec<f64>, Vec<f64>) {
    let mut pos = Vec::new();
    let mut neg = Vec::new();
    for r in runs.iter().filter(|r| r.kind == kind) {
        let s = series(r);
        let (on, end) = (r.onset.unwrap_or(s.len()), r.end.unwrap_or(s.len()));
        for (row, &v) in s.iter().enumerate() {
            if v.is_nan() {
                continue;
            }
            if row >= on && row < end {
                pos.push(v);
            } else {
                neg.push(v);
            }
        }
    }
    sort_descending(&mut pos);
    sort_descending(&mut neg);
    (pos, neg)
}

/// Detection for model `m` and event `kind`, given the normal negatives of `m` and its
/// deployable threshold; delays in ms at `ms_per_tick`.
pub fn detection(
    runs: &[EvalRun],
    m: usize,
    kind: RunKind,
    normal_neg: &[f64],
    deployed: f64,
    ms_per_tick: f64,
) -> Detection {
    let (pos, extra_neg) = event_points(runs, kind, |r| &r.scores[m].smoothed);
    let events: Vec<&EvalRun> = runs.iter().filter(|r| r.kind == kind).collect();
    let neg = merge_sorted(normal_neg, &extra_neg);
    let curve = roc(&pos, &neg);
    let theta = threshold_at_fpr(&neg, PAPER_FPR);
    let delays = |th: f64| -> Vec<f64> {
        events
            .iter()
            .filter_map(|r| {
                let s = &r.scores[m].smoothed;
                let on = r.onset?;
                time_to_detect(s, on, r.end.unwrap_or(s.len()), th).map(|t| t as f64 * ms_per_tick)
            })
            .collect()
    };
    let at_theta = delays(theta);
    // At the deployable thresholds: the monitor's own detection condition where the run has it
    // (the smoothed NLL's threshold or a group's CUSUM), else the smoothed NLL's alone.
    let at_deployed: Vec<f64> = events
        .iter()
        .filter_map(|r| {
            let sc = &r.scores[m];
            let on = r.onset?;
            let end = r.end.unwrap_or(sc.smoothed.len());
            if sc.deployable_flags.is_empty() {
                time_to_detect(&sc.smoothed, on, end, deployed)
            } else {
                sc.deployable_flags
                    .get(on..end.min(sc.deployable_flags.len()))?
                    .iter()
                    .position(|&f| f)
            }
            .map(|t| t as f64 * ms_per_tick)
        })
        .collect();
    Detection {
        roc: curve,
        theta,
        // A run whose event never took effect (no onset) is not an event to detect.
        detected: (
            at_theta.len(),
            events.iter().filter(|r| r.onset.is_some()).count(),
        ),
        mean_delay_ms: mean(&at_theta),
        max_delay_ms: at_theta.iter().copied().fold(f64::NAN, f64::max),
        deployed_detected: at_deployed.len(),
        deployed_delay_ms: mean(&at_deployed),
        deployed_median_ms: quantile(&at_deployed, 0.5),
        deployed_p90_ms: quantile(&at_deployed, 0.9),
    }
}

/// Normal runs of model `m` with a false alarm: the monitor's detection condition held at some
/// row (where the runs have it), else the smoothed score reached `threshold`.
pub fn false_alarm_runs(runs: &[EvalRun], m: usize, threshold: f64) -> (usize, usize) {
    let normal: Vec<&EvalRun> = runs.iter().filter(|r| r.kind == RunKind::Normal).collect();
    let alarmed = normal
        .iter()
        .filter(|r| {
            let sc = &r.scores[m];
            if sc.deployable_flags.is_empty() {
                sc.max_smoothed >= threshold
            } else {
                sc.deployable_flags.iter().any(|&f| f)
            }
        })
        .count();
    (alarmed, normal.len())
}

/// Prediction for model `m` (lag `lag`), horizon index `h` of [`HORIZONS`], event `kind`;
/// lead times in ms at `ms_per_tick`.
pub fn prediction(
    runs: &[EvalRun],
    m: usize,
    lag: usize,
    h: usize,
    kind: RunKind,
    ms_per_tick: f64,
) -> PredictionFigures {
    let window = HORIZONS[h] * lag;
    let score = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
    let mut pos = Vec::new();
    let mut neg = Vec::new();
    for r in runs {
        let preds = &r.scores[m].predictions;
        match (r.kind, r.onset) {
            (RunKind::Normal, _) => neg.extend(preds.iter().map(|(_, s)| score(s[h]))),
            (k, Some(on)) if k == kind => {
                for (row, s) in preds {
                    if *row >= on {
                        continue;
                    }
                    if *row + window >= on {
                        pos.push(score(s[h]));
                    } else {
                        neg.push(score(s[h]));
                    }
                }
            }
            _ => {}
        }
    }
    sort_descending(&mut pos);
    sort_descending(&mut neg);
    let curve = roc(&pos, &neg);
    let theta = threshold_at_fpr(&neg, PAPER_FPR);
    let events: Vec<&EvalRun> = runs.iter().filter(|r| r.kind == kind).collect();
    let leads: Vec<f64> = events
        .iter()
        .filter_map(|r| {
            let on = r.onset?;
            r.scores[m]
                .predictions
                .iter()
                .find(|(row, s)| *row < on && *row + window >= on && score(s[h]) >= theta)
                .map(|(row, _)| (on - row) as f64 * ms_per_tick)
        })
        .collect();
    PredictionFigures {
        roc: curve,
        theta,
        predicted: (leads.len(), events.len()),
        mean_lead_ms: mean(&leads),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn run(
        kind: RunKind,
        smoothed: &[f64],
        onset: Option<usize>,
        end: Option<usize>,
    ) -> EvalRun {
        EvalRun {
            kind,
            onset,
            end,
            cause: onset,
            scores: vec![RunScores {
                smoothed: smoothed.to_vec(),
                predictions: vec![],
                lookahead: vec![],
                tip_errors: Default::default(),
                deployable_flags: Vec::new(),
                margins: Vec::new(),
                max_smoothed: smoothed
                    .iter()
                    .copied()
                    .filter(|s| !s.is_nan())
                    .fold(f64::NEG_INFINITY, f64::max),
            }],
        }
    }

    #[test]
    fn detection_labels_follow_the_stated_rules() {
        let nan = f64::NAN;
        let runs = vec![
            run(RunKind::Normal, &[nan, 1.0, 2.0, 1.0], None, None),
            // Pre-onset 3.0 is a negative; 5.0, 6.0 positive; the post-end 4.0 negative.
            run(
                RunKind::Encoder,
                &[nan, 3.0, 5.0, 6.0, 4.0],
                Some(2),
                Some(4),
            ),
            // Another kind's run is not in the encoder ROC.
            run(RunKind::Sweep, &[nan, 9.0, 9.0], Some(1), Some(3)),
        ];
        let neg = normal_negatives(&runs, 0);
        assert_eq!(neg, vec![2.0, 1.0, 1.0]);
        let d = detection(&runs, 0, RunKind::Encoder, &neg, 5.5, 0.5);
        assert_eq!(
            d.roc.counts,
            (2, 5),
            "2 positives; 3 normal + 2 encoder negatives"
        );
        assert_eq!(d.roc.auc, 1.0);
        // FPR 0.06 of 5 negatives allows none: θ is the smallest positive above them all.
        assert_eq!(d.theta, f64::INFINITY);
        assert_eq!(d.detected, (0, 1));
        // At the deployed threshold 5.5: 6.0 at row 3 is one row (0.5 ms) after the onset.
        assert_eq!(d.deployed_detected, 1);
        assert_eq!(d.deployed_delay_ms, 0.5);
        assert_eq!(false_alarm_runs(&runs, 0, 1.5), (1, 1));
        assert_eq!(false_alarm_runs(&runs, 0, 2.5), (0, 1));
    }

    #[test]
    fn prediction_labels_are_the_window_before_the_onset() {
        let mut sweep = run(RunKind::Sweep, &[], Some(5000), Some(6000));
        // Rows 3000 (2000 before onset: outside k = 1000's window of 1000 ticks), 4500 (inside),
        // 5500 (after onset: left out).
        sweep.scores[0].predictions = vec![
            (3000, [1.0, 1.0, 1.0]),
            (4500, [f64::NAN, 8.0, 8.0]),
            (5500, [9.0, 9.0, 9.0]),
        ];
        let mut normal = run(RunKind::Normal, &[], None, None);
        normal.scores[0].predictions = (0..20).map(|i| (i * 100, [0.5, 0.5, 0.5])).collect();
        let runs = vec![normal, sweep];
        let p = prediction(&runs, 0, 1, 1, RunKind::Sweep, 0.5);
        assert_eq!(p.roc.counts, (1, 21));
        assert_eq!(p.roc.auc, 1.0);
        assert_eq!(p.predicted, (1, 1));
        assert_eq!(p.mean_lead_ms, 250.0, "500 ticks before the onset");
        // A diverged rollout (NaN) counts as +inf, so k = 100's window (100 ticks) has no
        // positive point at all here: 4500 is 500 ticks ahead.
        let p = prediction(&runs, 0, 1, 0, RunKind::Sweep, 0.5);
        assert_eq!(p.roc.counts.0, 0);
    }
}
