//! What the evaluation's results are computed from: the models, the scored runs, the example
//! runs for the figures, and how the evaluation was run.

use std::path::Path;
use std::time::Instant;

use models::DbnModel;
use models::stream::TransitionSample;

use crate::eval::analysis::EvalRun;
use crate::eval::baseline::FittedBaseline;
use crate::events::RunKind;

/// An example run for the figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Example {
    /// Its kind.
    pub kind: RunKind,
    /// Event onset row.
    pub onset: Option<usize>,
    /// Tip from the encoders (what the controller saw), mm.
    pub measured: Vec<[f64; 3]>,
    /// True tip, mm.
    pub truth: Vec<[f64; 3]>,
    /// Planned reference tip, mm (NaN before the first plan).
    pub reference: Vec<[f64; 3]>,
    /// The first model's lookahead prediction of the tip at each row, made
    /// [`Example::predicted_ticks`] rows earlier (NaN where none was made), mm.
    pub predicted: Vec<[f64; 3]>,
    /// How far ahead `predicted` was predicted, ticks.
    pub predicted_ticks: usize,
    /// Smoothed NLL per model.
    pub smoothed: Vec<Vec<f64>>,
    /// Seconds per row (one tick of the configured clock).
    pub period_s: f64,
}

/// Everything the report is made from.
pub struct Inputs<'a> {
    /// Output directory.
    pub out: &'a Path,
    /// (file, model) in the order given.
    pub models: &'a [(String, DbnModel)],
    /// The baselines, scored after the models: run scores `models.len() + b` are baseline `b`'s.
    pub baselines: &'a [FittedBaseline],
    /// Scored runs.
    pub runs: &'a [EvalRun],
    /// r² samples by lag.
    pub samples: Vec<(usize, &'a TransitionSample)>,
    /// Example runs.
    pub examples: &'a [Example],
    /// The command line.
    pub command: &'a str,
    /// Seconds per tick of the configured clock.
    pub period_s: f64,
    /// `--seed`.
    pub seed: u64,
    /// Normal runs.
    pub normal: usize,
    /// Runs per event kind.
    pub per_kind: usize,
    /// Ticks between prediction points.
    pub prediction_stride: usize,
    /// Smoothing window.
    pub window: usize,
    /// `--quick`.
    pub quick: bool,
    /// When the command started.
    pub started: Instant,
}

/// Every event kind the evaluation runs, in the order of its tables: [`RunKind::ALL`] without
/// the normal runs.
pub fn event_kinds() -> [RunKind; 7] {
    std::array::from_fn(|i| RunKind::ALL[i + 1])
}
