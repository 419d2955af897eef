//! Scores of one labeled run under one model: the 50-step smoothed NLL at every point (by the
//! monitor's own scorer, `monitor::scorer::Scorer`) and k-step prediction scores at strided points (as the monitor's
//! predictor computes them).
//!
//! Point `t` of a run is its row `t`. Its detection score is the mean NLL of the transitions
//! ending at rows `t−window+1 ..= t` (for HS10, transitions `(t−10 → t)`); the first points of a
//! run, before `window` transitions exist, have no score (NaN) and are left out of every ROC,
//! like the monitor, which alarms only once its window is full.

use models::DbnModel;
use monitor::predictor::Predictor;
use monitor::scorer::Scorer;
use sabir_config::MonitorConfig;

use crate::events::{LabeledRun, RunKind};
use crate::lookahead;
use monitor::tip_lookahead::{FeatureSet, HORIZONS as LOOKAHEAD_HORIZONS};

/// Prediction horizons, in model steps (the paper's k; for HS10 a step is 10 ticks).
pub const HORIZONS: [usize; 3] = [100, 1000, 2000];

/// A run's scores under one model.
#[derive(Debug, Clone, PartialEq)]
pub struct RunScores {
    /// Smoothed NLL per row (NaN before the window is full).
    pub smoothed: Vec<f64>,
    /// Prediction scores: (row, score per horizon in [`HORIZONS`] order); rows without a plan
    /// in force are skipped.
    pub predictions: Vec<(usize, [f64; HORIZONS.len()])>,
    /// Lookahead prediction scores (the model's predictor, when it has one): (row, score per
    /// horizon of `monitor::tip_lookahead::HORIZONS`) every `crate::lookahead::STRIDE` rows
    /// with a plan in force.
    pub lookahead: Vec<(usize, [f64; LOOKAHEAD_HORIZONS.len()])>,
    /// Normal runs only: the lookahead's predicted tip against the actual one, mm, every
    /// [`TIP_ERROR_STRIDE`] rows, per horizon.
    pub tip_errors: [Vec<f64>; LOOKAHEAD_HORIZONS.len()],
    /// The largest smoothed score of the run.
    pub max_smoothed: f64,
    /// Per row, whether the monitor's detection condition held at the model's deployable
    /// thresholds (the smoothed NLL's and the per-group CUSUMs', through the armed
    /// `monitor::scorer::Scorer`); empty for a model without a calibration.
    pub deployable_flags: Vec<bool>,
    /// Per row, the monitor's detection margin at the deployable thresholds (every statistic
    /// of the detection condition on one scale, 1 at its threshold:
    /// `monitor::scorer::Scorer::detection_margin`; NaN before the window is full): what the
    /// ROC of the monitor's whole detector ranks. Empty for a model without a calibration.
    pub margins: Vec<f64>,
}

/// Scores `run` under `model` with the monitor's settings `monitor` (its window; the
/// deployable thresholds the model's, as `monitor run` arms them at `period_ns`), and
/// predictions every `stride` rows (0: none) with `predictor` (built for this model by
/// [`predictor`]: one rollout of the longest horizon gives every horizon's score).
pub fn score_run(
    model: &DbnModel,
    run: &LabeledRun,
    monitor: &MonitorConfig,
    period_ns: u64,
    stride: usize,
    predictor: &mut Predictor,
) -> RunScores {
    let t = &run.trajectory;
    let period_s = period_ns as f64 * 1e-9;
    // The daemon's scorer (the same history, scoring, smoothing and detection code as
    // `monitor run`), armed at the deployable thresholds when the model has them.
    let (mut scorer, armed) = match Scorer::new(model.clone(), monitor, period_ns, 1) {
        Ok(s) => (s, true),
        Err(_) => (Scorer::for_evaluation(model.clone(), monitor.window), false),
    };
    let mut smoothed = vec![f64::NAN; t.len()];
    let mut deployable_flags = Vec::with_capacity(if armed { t.len() } else { 0 });
    let mut margins: Vec<f64> = Vec::with_capacity(if armed { t.len() } else { 0 });
    let mut max_smoothed = f64::NEG_INFINITY;
    for row in 0..t.len() {
        let r = scorer.process(run.first_tick + row as u64, t.row(row));
        if r.nll.is_some() && scorer.is_warm() {
            smoothed[row] = r.smoothed;
            max_smoothed = max_smoothed.max(r.smoothed);
        }
        if armed {
            deployable_flags.push(scorer.detection_condition());
            // The same points as the smoothed NLL's ROC: none where it has no score.
            let margin = scorer.detection_margin();
            margins.push(if smoothed[row].is_nan() {
                f64::NAN
            } else {
                margin
            });
        }
    }
    let mut predictions = Vec::new();
    if stride > 0 {
        for row in (0..t.len()).step_by(stride) {
            let Some(plan) = run.plan_at(row) else {
                continue;
            };
            let tick = run.first_tick + row as u64;
            let mut scores = [f64::NAN; HORIZONS.len()];
            predictor.prefix_scores(t.row(row), tick, plan, &HORIZONS, &mut scores);
            predictions.push((row, scores));
        }
    }
    let (lookahead, tip_errors) = score_lookahead(model, run, period_s);
    RunScores {
        smoothed,
        predictions,
        lookahead,
        tip_errors,
        max_smoothed,
        deployable_flags,
        margins,
    }
}

/// Rows between two tip-error comparisons of a normal run (the issue's "points every 100
/// ticks").
pub const TIP_ERROR_STRIDE: usize = 100;

type LookaheadScores = (
    Vec<(usize, [f64; LOOKAHEAD_HORIZONS.len()])>,
    [Vec<f64>; LOOKAHEAD_HORIZONS.len()],
);

/// The lookahead's scores of `run` and, for a normal run, its tip errors.
fn score_lookahead(model: &DbnModel, run: &LabeledRun, period_s: f64) -> LookaheadScores {
    let Some(look) = &model.lookahead else {
        return (Vec::new(), Default::default());
    };
    let set = FeatureSet::for_kind(model.kind);
    let scores = lookahead::scores(look, set, run, period_s);
    let mut errors: [Vec<f64>; LOOKAHEAD_HORIZONS.len()] = Default::default();
    if run.spec.kind == RunKind::Normal {
        for row in (0..run.trajectory.len()).step_by(TIP_ERROR_STRIDE) {
            for (h, e) in errors.iter_mut().enumerate() {
                if let Some((p, a)) =
                    lookahead::predicted_and_actual(look, set, run, row, h, period_s)
                {
                    e.push((0..3).map(|i| (p[i] - a[i]).powi(2)).sum::<f64>().sqrt());
                }
            }
        }
    }
    (scores, errors)
}

/// The predictor of the longest horizon of [`HORIZONS`] for `model`; its rollout's prefixes
/// score the shorter ones, as a predictor of each would.
pub fn predictor(model: &DbnModel) -> Predictor {
    let longest = HORIZONS[HORIZONS.len() - 1];
    Predictor::new(model.clone(), longest * model.lag())
}
