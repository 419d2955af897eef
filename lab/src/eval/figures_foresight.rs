//! The lookahead predictor's figures: the sweep prediction ROC per horizon (`roc_lookahead`) and
//! the predicted tip 0.5 s ahead against the actual tip and the plan for a normal and a sweep run
//! (`lookahead_tip`).

use monitor::tip_lookahead::HORIZONS;

use crate::eval::inputs::{Example, Inputs};
use crate::eval::plot::{Figure, PALETTE, Panel, Series};
use crate::eval::results::EvalResults;
use crate::events::RunKind;

/// The shared ROC panel, the second curve dashed (HS10's lies on HS's).
fn roc_panel(title: String, curves: Vec<(String, Vec<(f64, f64)>)>) -> Panel {
    let mut panel = crate::eval::figures::roc_panel(&title, curves);
    if let Some(s) = panel.series.get_mut(1) {
        s.dashed = true;
    }
    panel
}

/// Top view of one example: the plan, the tip from the encoders, and the tip the lookahead
/// predicted for each moment `predicted_ticks` earlier.
fn tip_panel(e: &Example, period_s: f64) -> Panel {
    let path = |pts: &[[f64; 3]]| -> Vec<(f64, f64)> {
        pts.iter()
            .step_by(10)
            .map(|p| (p[0], p[1]))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect()
    };
    let (reference, measured, predicted) =
        (path(&e.reference), path(&e.measured), path(&e.predicted));
    let all: Vec<&(f64, f64)> = reference
        .iter()
        .chain(&measured)
        .chain(&predicted)
        .collect();
    let bounds = |f: fn(&(f64, f64)) -> f64| {
        let (lo, hi) = all
            .iter()
            .map(|p| f(p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
                (a.0.min(v), a.1.max(v))
            });
        let d = (hi - lo).max(1.0) * 0.08;
        (lo - d, hi + d)
    };
    let what = if e.kind == RunKind::Sweep {
        "sweep run (the stray, then the graze)"
    } else {
        "normal run"
    };
    Panel {
        title: format!("{what}: needle tip, top view"),
        x_label: "x (mm)".into(),
        y_label: "y (mm)".into(),
        x: bounds(|p| p.0),
        y: bounds(|p| p.1),
        series: vec![
            Series {
                name: "reference (plan)".into(),
                color: PALETTE[2],
                points: reference,
                dashed: true,
            },
            Series {
                name: "tip (encoders)".into(),
                color: PALETTE[0],
                points: measured,
                dashed: false,
            },
            Series {
                name: format!(
                    "predicted {:.1} s before",
                    e.predicted_ticks as f64 * period_s
                ),
                color: PALETTE[1],
                points: predicted,
                dashed: false,
            },
        ],
        vlines: vec![],
        hlines: vec![],
    }
}

/// Writes the lookahead's figures (PNG and SVG) into `i.out`, when a model has a lookahead.
pub fn figures(i: &Inputs<'_>, results: &EvalResults) -> std::io::Result<()> {
    if results.foresight.iter().all(Option::is_none) {
        return Ok(());
    }
    let panels = (0..HORIZONS.len())
        .map(|h| {
            roc_panel(
                format!("sweep, k = {} ticks", HORIZONS[h]),
                results
                    .names
                    .iter()
                    .zip(&results.foresight)
                    .filter_map(|(n, f)| {
                        let x = &f.as_ref()?[h][0];
                        Some((
                            format!("{} (AUC {:.3})", n.to_uppercase(), x.roc.auc),
                            x.roc.points.clone(),
                        ))
                    })
                    .collect(),
            )
        })
        .collect();
    Figure {
        title: "Sweep prediction ROC, lookahead predictor (HS and HS10 share it)".into(),
        cols: 3,
        panels,
        width: 1500,
        height: 520,
    }
    .save(i.out, "roc_lookahead")?;
    let panels: Vec<Panel> = [RunKind::Normal, RunKind::Sweep]
        .iter()
        .filter_map(|k| i.examples.iter().find(|e| e.kind == *k))
        .map(|e| tip_panel(e, i.period_s))
        .collect();
    if !panels.is_empty() {
        Figure {
            title: format!(
                "Lookahead prediction of the tip ({})",
                results.names[0].to_uppercase()
            ),
            cols: panels.len(),
            width: 600 * panels.len() as u32,
            height: 560,
            panels,
        }
        .save(i.out, "lookahead_tip")?;
    }
    Ok(())
}
