//! The evaluation's figures: detection and prediction ROC curves (the paper's Figure 2), needle-
//! tip trajectories (Figure 1) and the smoothed NLL of an encoder-failure run.

use crate::eval::analysis::PAPER_FPR;
use crate::eval::inputs::{Inputs, event_kinds};
use crate::eval::metrics::thin;
use crate::eval::plot::{Figure, Marker, PALETTE, Panel, Series};
use crate::eval::results::EvalResults;
use crate::eval::scoring::HORIZONS;
use crate::events::RunKind;

/// A ROC panel: a curve per model, the FPR-0.06 line.
pub(crate) fn roc_panel(title: &str, curves: Vec<(String, Vec<(f64, f64)>)>) -> Panel {
    Panel {
        title: title.into(),
        x_label: "false-positive rate".into(),
        y_label: "true-positive rate".into(),
        x: (0.0, 1.0),
        y: (0.0, 1.0),
        series: curves
            .into_iter()
            .enumerate()
            .map(|(i, (name, pts))| Series {
                name,
                color: PALETTE[i % PALETTE.len()],
                points: thin(&pts, 1500),
                dashed: false,
            })
            .collect(),
        vlines: vec![Marker {
            at: PAPER_FPR,
            label: "FPR 0.06".into(),
            color: [120, 120, 120],
        }],
        hlines: vec![],
    }
}

/// Writes the figures (PNG and SVG) of `results` into `i.out`.
pub fn figures(i: &Inputs<'_>, results: &EvalResults) -> std::io::Result<()> {
    let EvalResults {
        names,
        detection,
        prediction,
        ..
    } = results;
    let kinds = event_kinds();
    let upper = |n: &str| n.to_uppercase();
    let det_panels = |range: std::ops::Range<usize>| -> Vec<Panel> {
        range
            .map(|e| {
                roc_panel(
                    &format!("detection: {}", kinds[e].name()),
                    names
                        .iter()
                        .enumerate()
                        .map(|(m, n)| {
                            (
                                format!("{} (AUC {:.3})", upper(n), detection[m][e].roc.auc),
                                detection[m][e].roc.points.clone(),
                            )
                        })
                        .collect(),
                )
            })
            .collect()
    };
    Figure {
        title: "Detection ROC, 50-step smoothed NLL".into(),
        cols: 3,
        panels: det_panels(0..3),
        width: 1500,
        height: 520,
    }
    .save(i.out, "roc_detection")?;
    Figure {
        title: "Detection ROC, plant faults the models were not tuned for".into(),
        cols: 2,
        panels: det_panels(3..kinds.len()),
        width: 1000,
        height: 1040,
    }
    .save(i.out, "roc_detection_extra")?;
    Figure {
        title: "Sweep prediction ROC, k-step mean rollouts".into(),
        cols: 3,
        panels: (0..HORIZONS.len())
            .map(|h| {
                roc_panel(
                    &format!("prediction: sweep, k = {}", HORIZONS[h]),
                    names
                        .iter()
                        .enumerate()
                        .map(|(m, n)| {
                            (
                                format!("{} (AUC {:.3})", upper(n), prediction[m][h][1].roc.auc),
                                prediction[m][h][1].roc.points.clone(),
                            )
                        })
                        .collect(),
                )
            })
            .collect(),
        width: 1500,
        height: 520,
    }
    .save(i.out, "roc_prediction")?;
    let path = |pts: &[[f64; 3]], a: usize, b: usize| -> Vec<(f64, f64)> {
        pts.iter().step_by(10).map(|p| (p[a], p[b])).collect()
    };
    let traj_panels: Vec<Panel> = i
        .examples
        .iter()
        .filter(|e| matches!(e.kind, RunKind::Normal | RunKind::Encoder))
        .map(|e| {
            let all: Vec<(f64, f64)> = path(&e.truth, 0, 1)
                .into_iter()
                .chain(path(&e.measured, 0, 1))
                .chain(path(&e.reference, 0, 1))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let (xmin, xmax) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.0), a.1.max(p.0))
            });
            let (ymin, ymax) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.1), a.1.max(p.1))
            });
            let pad = |lo: f64, hi: f64| {
                let d = (hi - lo).max(1.0) * 0.08;
                (lo - d, hi + d)
            };
            Panel {
                title: format!(
                    "{} run: needle tip, top view",
                    if e.kind == RunKind::Normal {
                        "normal"
                    } else {
                        "encoder-failure"
                    }
                ),
                x_label: "x (mm)".into(),
                y_label: "y (mm)".into(),
                x: pad(xmin, xmax),
                y: pad(ymin, ymax),
                series: vec![
                    Series {
                        name: "reference (plan)".into(),
                        color: PALETTE[2],
                        points: path(&e.reference, 0, 1),
                        dashed: true,
                    },
                    Series {
                        name: "from encoders".into(),
                        color: PALETTE[0],
                        points: path(&e.measured, 0, 1),
                        dashed: false,
                    },
                    Series {
                        name: "true tip".into(),
                        color: PALETTE[1],
                        points: path(&e.truth, 0, 1),
                        dashed: false,
                    },
                ],
                vlines: vec![],
                hlines: vec![],
            }
        })
        .collect();
    Figure {
        title: "Needle-tip trajectories with the reference".into(),
        cols: 2,
        panels: traj_panels,
        width: 1200,
        height: 560,
    }
    .save(i.out, "trajectories")?;
    if let Some(e) = i.examples.iter().find(|e| e.kind == RunKind::Encoder) {
        let panels: Vec<Panel> = i
            .models
            .iter()
            .enumerate()
            .map(|(m, (_, model))| {
                let pts: Vec<(f64, f64)> = e.smoothed[m]
                    .iter()
                    .enumerate()
                    .step_by(5)
                    .map(|(row, s)| (row as f64 * e.period_s, *s))
                    .collect();
                let finite: Vec<f64> = pts.iter().map(|p| p.1).filter(|v| v.is_finite()).collect();
                let deployed = model.calibration.as_ref().map_or(f64::NAN, |c| c.threshold);
                let theta = detection[m][0].theta;
                let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = finite
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max)
                    .max(deployed);
                let mut hlines = vec![Marker {
                    at: deployed,
                    label: "deployable threshold".into(),
                    color: PALETTE[1],
                }];
                if theta.is_finite() {
                    hlines.push(Marker {
                        at: theta,
                        label: "FPR 0.06 threshold".into(),
                        color: PALETTE[4],
                    });
                }
                Panel {
                    title: format!("{}: encoder-failure run", names[m].to_uppercase()),
                    x_label: "time (s)".into(),
                    y_label: "smoothed NLL (nats)".into(),
                    x: (0.0, e.smoothed[m].len() as f64 * e.period_s),
                    y: (
                        lo - 0.05 * (hi - lo).max(1.0),
                        hi + 0.1 * (hi - lo).max(1.0),
                    ),
                    series: vec![Series {
                        name: "50-step smoothed NLL".into(),
                        color: PALETTE[0],
                        points: pts,
                        dashed: false,
                    }],
                    vlines: e
                        .onset
                        .map(|o| Marker {
                            at: o as f64 * e.period_s,
                            label: "fault onset".into(),
                            color: [0, 0, 0],
                        })
                        .into_iter()
                        .collect(),
                    hlines,
                }
            })
            .collect();
        Figure {
            title: "Smoothed NLL of an encoder-failure run".into(),
            cols: panels.len().max(1),
            width: 560 * panels.len().max(1) as u32,
            height: 500,
            panels,
        }
        .save(i.out, "nll_encoder")?;
    }
    Ok(())
}
