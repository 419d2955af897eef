//! Prediction by the lookahead predictor (direct k-step tip-deviation models, see
//! `models::lookahead`): ROC per horizon with the paper's labels, lead times counted both ways,
//! what the deployable (calibrated) prediction thresholds do, and how far the predicted tip is
//! from the actual one on normal runs.
//!
//! Labels as for the rollouts ([`crate::eval::analysis`]), the window being the horizon in
//! ticks: a point of an event run before its onset is positive if the onset is at most `k` ticks
//! ahead; earlier points and every point of the normal runs are negative; points at or after the
//! onset are left out. Lead times, at a threshold θ:
//!
//! - *windowed*: from the first point at or above θ inside the window to the onset (at most the
//!   horizon, by construction);
//! - *any time*: from the first point at or above θ anywhere before the onset (the paper's "from
//!   the event's first prediction"), with how many normal runs θ flags anywhere, and how many
//!   events were flagged before their cause acted (a flag then is chance, not foresight).

use crate::eval::analysis::{EvalRun, PAPER_FPR, mean};
use crate::eval::metrics::{Roc, roc, sort_descending, threshold_at_fpr};
use crate::events::RunKind;
use monitor::tip_lookahead::HORIZONS;

/// What a threshold does: events flagged before their onset, their mean lead, normal runs
/// flagged anywhere, and events flagged before their cause.
#[derive(Debug, Clone, PartialEq)]
pub struct AtThreshold {
    /// The threshold.
    pub threshold: f64,
    /// Events with a point at or above it before the onset.
    pub predicted: usize,
    /// Mean time from the first such point to the onset, ms.
    pub mean_lead_ms: f64,
    /// Shortest such lead, ms.
    pub min_lead_ms: f64,
    /// Normal runs with any point at or above it.
    pub normal_flagged: usize,
    /// Events whose first flagged point precedes the cause.
    pub before_cause: usize,
}

/// Lookahead prediction figures of one model, horizon and event kind.
#[derive(Debug, Clone, PartialEq)]
pub struct ForesightFigures {
    /// The ROC.
    pub roc: Roc,
    /// θ at FPR 0.06 (per point).
    pub theta: f64,
    /// Windowed lead at θ: events predicted inside the window, mean lead, ms.
    pub windowed: (usize, f64),
    /// Any-time lead at θ.
    pub anytime: AtThreshold,
    /// At the model's calibrated prediction threshold for this horizon, if any.
    pub deployed: Option<AtThreshold>,
    /// Runs of this kind, and normal runs.
    pub runs: (usize, usize),
}

fn at_threshold(
    runs: &[EvalRun],
    m: usize,
    h: usize,
    kind: RunKind,
    threshold: f64,
    ms_per_tick: f64,
) -> AtThreshold {
    let mut leads = Vec::new();
    let mut before_cause = 0;
    let mut normal_flagged = 0;
    for r in runs {
        let points = &r.scores[m].lookahead;
        match (r.kind, r.onset) {
            (RunKind::Normal, _) => {
                normal_flagged += usize::from(points.iter().any(|(_, s)| s[h] >= threshold));
            }
            (k, Some(on)) if k == kind => {
                if let Some((row, _)) = points
                    .iter()
                    .find(|(row, s)| *row < on && s[h] >= threshold)
                {
                    leads.push((on - row) as f64 * ms_per_tick);
                    before_cause += usize::from(r.cause.is_some_and(|c| *row < c));
                }
            }
            _ => {}
        }
    }
    AtThreshold {
        threshold,
        predicted: leads.len(),
        mean_lead_ms: mean(&leads),
        min_lead_ms: leads.iter().copied().fold(f64::NAN, f64::min),
        normal_flagged,
        before_cause,
    }
}

/// Lookahead prediction for model `m`, horizon index `h` of [`HORIZONS`], event `kind`, with the
/// model's calibrated threshold `deployed` for that horizon; times in ms at `ms_per_tick`.
pub fn foresight(
    runs: &[EvalRun],
    m: usize,
    h: usize,
    kind: RunKind,
    deployed: Option<f64>,
    ms_per_tick: f64,
) -> ForesightFigures {
    let window = HORIZONS[h] as usize;
    let mut pos = Vec::new();
    let mut neg = Vec::new();
    for r in runs {
        let points = &r.scores[m].lookahead;
        match (r.kind, r.onset) {
            (RunKind::Normal, _) => neg.extend(points.iter().map(|(_, s)| s[h])),
            (k, Some(on)) if k == kind => {
                for (row, s) in points.iter().filter(|(row, _)| *row < on) {
                    if row + window >= on {
                        pos.push(s[h]);
                    } else {
                        neg.push(s[h]);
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
    let windowed: Vec<f64> = runs
        .iter()
        .filter(|r| r.kind == kind)
        .filter_map(|r| {
            let on = r.onset?;
            r.scores[m]
                .lookahead
                .iter()
                .find(|(row, s)| *row < on && row + window >= on && s[h] >= theta)
                .map(|(row, _)| (on - row) as f64 * ms_per_tick)
        })
        .collect();
    ForesightFigures {
        roc: curve,
        theta,
        windowed: (windowed.len(), mean(&windowed)),
        anytime: at_threshold(runs, m, h, kind, theta, ms_per_tick),
        deployed: deployed.map(|t| at_threshold(runs, m, h, kind, t, ms_per_tick)),
        runs: (
            runs.iter().filter(|r| r.kind == kind).count(),
            runs.iter().filter(|r| r.kind == RunKind::Normal).count(),
        ),
    }
}

/// The predicted tip's distance from the actual tip on the normal runs at one horizon, mm.
#[derive(Debug, Clone, PartialEq)]
pub struct TipError {
    /// Points compared.
    pub points: usize,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
    /// Points farther than 10 mm (diverged).
    pub diverged: usize,
}

/// The tip errors of model `m` at horizon index `h`, over the normal runs.
pub fn tip_error(runs: &[EvalRun], m: usize, h: usize) -> TipError {
    let mut e: Vec<f64> = runs
        .iter()
        .filter(|r| r.kind == RunKind::Normal)
        .flat_map(|r| r.scores[m].tip_errors[h].iter().copied())
        .collect();
    e.sort_by(f64::total_cmp);
    let q = |p: f64| {
        if e.is_empty() {
            f64::NAN
        } else {
            e[((e.len() - 1) as f64 * p).round() as usize]
        }
    };
    TipError {
        points: e.len(),
        median: q(0.5),
        p95: q(0.95),
        max: e.last().copied().unwrap_or(f64::NAN),
        diverged: e.iter().filter(|&&v| v >= 10.0 || v.is_nan()).count(),
    }
}
