//! The report's baselines: what they are and how their thresholds were set, and the goal that
//! HS's detection ranks events at least as well as the best of them (by its smoothed NLL and
//! by its whole detector).

use std::fmt::Write as _;

use crate::eval::inputs::{Inputs, event_kinds};
use crate::eval::results::EvalResults;

/// What the baselines are and how their thresholds were set.
pub(crate) fn baselines_section(r: &mut String, i: &Inputs<'_>) {
    if i.baselines.is_empty() {
        return;
    }
    let _ = writeln!(
        r,
        "\nBaselines (what a user could build in an afternoon, on the same test runs, smoothed over the same {}-point window; `lab/src/eval/baseline/`):\n",
        i.window
    );
    for b in i.baselines {
        let _ = writeln!(
            r,
            "- {}: {}; fitted on {} normal runs of its own, threshold the largest smoothed score over {} more (a new normal run exceeds it with probability at most 1/{}).",
            b.baseline.name().to_uppercase(),
            b.baseline.describe(),
            b.training_runs,
            b.calibration_runs,
            b.calibration_runs + 1
        );
    }
}

/// Whether HS matches the best baseline's detection AUC on every event kind and beats it on
/// the paper's three: by its smoothed NLL (the paper's score) and by its whole detector (the
/// monitor's detection margin, when the model is calibrated); the goal holds if either does.
pub(crate) fn baseline_goal(r: &mut String, results: &EvalResults) {
    let Some(hs) = results.names.iter().position(|n| *n == "hs") else {
        return;
    };
    if results.baseline_names.is_empty() {
        return;
    }
    let judge = |ours: &dyn Fn(usize) -> f64| {
        let mut cells = Vec::new();
        let mut ok = true;
        for (e, kind) in event_kinds().iter().enumerate() {
            let ours = ours(e);
            let (best, name) = results
                .baseline_detection
                .iter()
                .zip(&results.baseline_names)
                .map(|(d, n)| (d[e].roc.auc, *n))
                .fold(
                    (f64::NEG_INFINITY, ""),
                    |a, b| if b.0 > a.0 { b } else { a },
                );
            let holds = if kind.is_paper_event() {
                ours > best
            } else {
                ours >= best
            };
            ok &= holds;
            cells.push(format!(
                "{} {ours:.4} vs {best:.4} ({}){}",
                kind.name(),
                name.to_uppercase(),
                if holds { "" } else { " ✗" }
            ));
        }
        (cells.join("; "), ok)
    };
    let (nll_cells, nll_ok) = judge(&|e| results.detection[hs][e].roc.auc);
    let detector = results.detector[hs].as_ref();
    let (detector_cells, detector_ok) = match detector {
        Some(whole) => judge(&|e| whole[e].roc.auc),
        None => ("no calibration: no detector".to_owned(), false),
    };
    let _ = writeln!(
        r,
        "| HS's detection AUC at least the best baseline's on every event kind, above it on the paper's three | the whole detector (its margin): {detector_cells}; the smoothed NLL alone: {nll_cells} | {} |",
        match (detector_ok, nll_ok) {
            (_, true) => "met (the smoothed NLL alone)",
            (true, false) => "met by the whole detector",
            (false, false) => "**not met**",
        }
    );
}
