//! The evaluation's results as values: the paper's Table 2 fits, detection and prediction per
//! model and event kind, and false alarms at the deployable thresholds. Computed once from the
//! scored runs; the report, the figures and the CSV files render them.

use crate::eval::analysis::{
    self, Detection, PredictionFigures, false_alarm_runs, normal_negatives,
};
use crate::eval::foresight::{self, ForesightFigures, TipError};
use crate::eval::inputs::{Inputs, event_kinds};
use crate::eval::scoring::HORIZONS;
use crate::eval::whole_detector::{WholeDetector, normal_margins, whole_detector};
use crate::evaluate::{Fit, r2_of_pairs};
use crate::events::RunKind;
use monitor::tip_lookahead::HORIZONS as LOOKAHEAD_HORIZONS;

/// The paper's three events, in the order of its tables.
pub const PAPER_EVENTS: [RunKind; 3] = [RunKind::Encoder, RunKind::Sweep, RunKind::Oow];

/// Everything the evaluation measured.
pub struct EvalResults {
    /// Model kind names, in the order given.
    pub names: Vec<&'static str>,
    /// Table 2: one-step r² per model.
    pub fits: Vec<Fit>,
    /// Detection per model and event kind ([`event_kinds`] order).
    pub detection: Vec<Vec<Detection>>,
    /// Normal runs with a false alarm at the deployable threshold, and normal runs, per model.
    pub false_alarms: Vec<(usize, usize)>,
    /// Each model's whole detector (the monitor's detection margin: every statistic of its
    /// detection condition, [`whole_detector`]) per event kind: its ROC and its operating point
    /// at FPR 0.06; `None` for a model without a calibration.
    pub detector: Vec<Option<Vec<WholeDetector>>>,
    /// Prediction per model, horizon ([`HORIZONS`]) and paper event ([`PAPER_EVENTS`]).
    pub prediction: Vec<Vec<Vec<PredictionFigures>>>,
    /// Lookahead prediction per model (with a lookahead), horizon
    /// (`monitor::tip_lookahead::HORIZONS`) and event of [`FORESIGHT_EVENTS`].
    pub foresight: Vec<Option<Vec<Vec<ForesightFigures>>>>,
    /// The lookahead's tip error on the normal runs per model and horizon.
    pub tip_errors: Vec<Option<Vec<TipError>>>,
    /// Baseline names, in [`Inputs::baselines`] order.
    pub baseline_names: Vec<&'static str>,
    /// Detection per baseline and event kind, at FPR 0.06 and at its calibrated threshold.
    pub baseline_detection: Vec<Vec<Detection>>,
    /// Normal runs with a false alarm at each baseline's calibrated threshold, and normal runs.
    pub baseline_false_alarms: Vec<(usize, usize)>,
}

/// The events the lookahead is evaluated on: the sweep as the paper stages it, and the earlier
/// staging without a precursor for comparison (the out-of-workspace target enters with the
/// task's first plan: no point before it has a plan to predict from).
pub const FORESIGHT_EVENTS: [RunKind; 2] = [RunKind::Sweep, RunKind::SweepBump];

impl EvalResults {
    /// Computes the results of the scored runs in `i`.
    pub fn compute(i: &Inputs<'_>) -> Self {
        let names: Vec<&str> = i.models.iter().map(|(_, m)| m.kind.name()).collect();
        // Table 2.
        let fits: Vec<Fit> = i
            .models
            .iter()
            .map(|(_, m)| {
                let sample = i
                    .samples
                    .iter()
                    .find(|(lag, _)| *lag == m.lag())
                    .map(|(_, s)| *s)
                    .expect("a sample per lag");
                r2_of_pairs(m, sample.iter())
            })
            .collect();
        // Detection.
        let mut detection: Vec<Vec<Detection>> = Vec::new();
        let mut false_alarms = Vec::new();
        for (m, (_, model)) in i.models.iter().enumerate() {
            let neg = normal_negatives(i.runs, m);
            let deployed = model
                .calibration
                .as_ref()
                .map_or(f64::INFINITY, |c| c.threshold);
            detection.push(
                event_kinds()
                    .iter()
                    .map(|&k| analysis::detection(i.runs, m, k, &neg, deployed, i.period_s * 1e3))
                    .collect(),
            );
            false_alarms.push(false_alarm_runs(i.runs, m, deployed));
        }
        let detector = (0..i.models.len())
            .map(|m| {
                let normal = normal_margins(i.runs, m)?;
                Some(
                    event_kinds()
                        .iter()
                        .map(|&k| whole_detector(i.runs, m, k, &normal, i.period_s * 1e3))
                        .collect(),
                )
            })
            .collect();
        // The baselines: their scores follow the models' in every run.
        let mut baseline_detection = Vec::new();
        let mut baseline_false_alarms = Vec::new();
        for (b, fitted) in i.baselines.iter().enumerate() {
            let m = i.models.len() + b;
            let neg = normal_negatives(i.runs, m);
            baseline_detection.push(
                event_kinds()
                    .iter()
                    .map(|&k| {
                        analysis::detection(i.runs, m, k, &neg, fitted.threshold, i.period_s * 1e3)
                    })
                    .collect(),
            );
            baseline_false_alarms.push(false_alarm_runs(i.runs, m, fitted.threshold));
        }
        // Prediction, for the paper's three events.
        let prediction: Vec<Vec<Vec<PredictionFigures>>> = i
            .models
            .iter()
            .enumerate()
            .map(|(m, (_, model))| {
                (0..HORIZONS.len())
                    .map(|h| {
                        PAPER_EVENTS
                            .iter()
                            .map(|&k| {
                                analysis::prediction(i.runs, m, model.lag(), h, k, i.period_s * 1e3)
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let ms = i.period_s * 1e3;
        let foresight = i
            .models
            .iter()
            .enumerate()
            .map(|(m, (_, model))| {
                let look = model.lookahead.as_ref()?;
                Some(
                    (0..LOOKAHEAD_HORIZONS.len())
                        .map(|h| {
                            let deployed = look.calibration[h].as_ref().map(|c| c.threshold);
                            FORESIGHT_EVENTS
                                .iter()
                                .map(|&k| foresight::foresight(i.runs, m, h, k, deployed, ms))
                                .collect()
                        })
                        .collect(),
                )
            })
            .collect();
        let tip_errors = i
            .models
            .iter()
            .enumerate()
            .map(|(m, (_, model))| {
                model.lookahead.as_ref()?;
                Some(
                    (0..LOOKAHEAD_HORIZONS.len())
                        .map(|h| foresight::tip_error(i.runs, m, h))
                        .collect(),
                )
            })
            .collect();
        Self {
            names,
            fits,
            detection,
            false_alarms,
            detector,
            prediction,
            foresight,
            tip_errors,
            baseline_names: i.baselines.iter().map(|b| b.baseline.name()).collect(),
            baseline_detection,
            baseline_false_alarms,
        }
    }
}
