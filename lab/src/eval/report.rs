//! The evaluation's outputs: `report.md` (the paper's tables with its numbers beside ours, the
//! deployable thresholds, the definitions), the figures (PNG and SVG), and the raw scores as CSV.

use crate::eval::intervals::count_with_interval;
use std::fmt::Write as _;

use crate::eval::analysis::{Detection, PAPER_FPR, PredictionFigures};
use crate::eval::csv::{normal_decimation, write_csv};
use crate::eval::figures::figures;
use crate::eval::inputs::{Inputs, event_kinds};
use crate::eval::report_baselines;
use crate::eval::report_cells::{event_kinds_header, ms};
use crate::eval::results::EvalResults;
use crate::eval::scoring::HORIZONS;
use crate::evaluate::Fit;

/// The paper's Table 2 (hardware, software, all) by model name.
fn paper_r2(name: &str) -> &'static str {
    match name {
        "hs" => "1.000 / 0.9784 / 0.9817",
        "hs10" => "1.000 / 0.9582 / 0.9654",
        "hwonly" => "0.9996 / N/A / N/A",
        _ => "",
    }
}

/// The paper's Table 3: detection (encoder, sweep) and sweep prediction (k = 1000, 2000), ms.
fn paper_t3(name: &str) -> [&'static str; 4] {
    match name {
        "hs" => ["1", "-", "1518", "-"],
        "hs10" => ["10", "10", "5136", "4614"],
        "hwonly" => ["1", "-", "1526", "1899"],
        _ => ["", "", "", ""],
    }
}

/// A Table 3 detection cell: mean delay at FPR 0.06 (detected / runs).
fn detection_cell(x: &Detection) -> String {
    format!(
        "{} ({}/{})",
        ms(x.mean_delay_ms),
        x.detected.0,
        x.detected.1
    )
}

/// A deployable-table cell: detected with its 95 % interval, delay median / p90.
fn deployed_cell(d: &Detection) -> String {
    format!(
        "{}, {} / {}",
        count_with_interval(d.deployed_detected, d.detected.1),
        ms(d.deployed_median_ms),
        ms(d.deployed_p90_ms)
    )
}

/// Writes `report.md`, the figures and the CSV files of the evaluation `i` into `i.out`.
pub fn write(i: &Inputs<'_>) -> std::io::Result<()> {
    let results = EvalResults::compute(i);
    std::fs::write(i.out.join("report.md"), markdown(i, &results))?;
    figures(i, &results)?;
    crate::eval::figures_foresight::figures(i, &results)?;
    let mut all: Vec<&str> = results.names.clone();
    all.extend(&results.baseline_names);
    write_csv(i, &all)
}

/// The report: the paper's tables with its numbers beside ours, the deployable thresholds,
/// the goals, the definitions.
fn markdown(i: &Inputs<'_>, results: &EvalResults) -> String {
    let EvalResults {
        names,
        fits,
        detection,
        false_alarms,
        prediction,
        ..
    } = results;
    let mut r = String::new();
    let _ = writeln!(r, "# Evaluation on the SABiR simulator\n");
    let _ = writeln!(
        r,
        "Produced by `{}` (seed {}, {} normal test runs and {} per event kind{}), in {:.0} s on this machine ({} threads available).\n",
        i.command,
        i.seed,
        i.normal,
        i.per_kind,
        if i.quick { ", `--quick`" } else { "" },
        i.started.elapsed().as_secs_f64(),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let _ = writeln!(r, "Models:\n");
    for (path, m) in i.models {
        let cal = m.calibration.as_ref();
        let beside = match (&m.group_cusum, &m.rate_check) {
            (Some(c), Some(rc)) => format!(
                "; beside it per-group CUSUMs ({} groups) and rate checks ({} pairs, window {} ticks)",
                c.groups.len(),
                rc.pairs.len(),
                rc.window
            ),
            (Some(c), None) => format!("; beside it per-group CUSUMs ({} groups)", c.groups.len()),
            (None, Some(rc)) => format!(
                "; beside it rate checks ({} pairs, window {} ticks)",
                rc.pairs.len(),
                rc.window
            ),
            (None, None) => String::new(),
        } + &match &m.relation_check {
            Some(c) => format!(
                "{} drive checks ({} motors, window {} ticks)",
                if m.group_cusum.is_some() || m.rate_check.is_some() {
                    " and"
                } else {
                    "; beside it"
                },
                c.relations.len(),
                c.window
            ),
            None => String::new(),
        };
        let _ = writeln!(
            r,
            "- `{path}`: {} (lag {}), trained on {} transitions of {} trajectories from {} (seed {}); deployable threshold {:.2} nats from {}{beside}.",
            m.kind.name(),
            m.lag(),
            m.training_transitions,
            m.manifest.trajectories,
            m.manifest.source,
            m.manifest.seed,
            cal.map_or(f64::NAN, |c| c.threshold),
            cal.map_or("-".into(), |c| c.source.clone())
        );
    }
    let _ = writeln!(
        r,
        "\n## Table 2: modeling normal trajectories (r² of one-step predictions)\n"
    );
    let _ = writeln!(
        r,
        "About 20,000 transitions sampled at random from the normal test runs (lag 10 for HS10). Per-variable r² = 1 − SS_res/SS_tot; a variable constant in the sample scores 1 if predicted exactly, else 0; group figures are unweighted means over the predicted variables of the group.\n"
    );
    let _ = writeln!(
        r,
        "| model | hardware | software | all | transitions | paper (hw / sw / all) |\n|---|---|---|---|---|---|"
    );
    for (name, f) in names.iter().zip(fits.iter()) {
        let sw = if f.software.is_nan() {
            "N/A".to_owned()
        } else {
            format!("{:.4}", f.software)
        };
        let all = if names.len() > 1 && f.software.is_nan() {
            "N/A".to_owned()
        } else {
            format!("{:.4}", f.all)
        };
        let _ = writeln!(
            r,
            "| {} | {:.4} | {sw} | {all} | {} | {} |",
            name.to_uppercase(),
            f.hardware,
            f.transitions,
            paper_r2(name)
        );
    }
    let _ = writeln!(
        r,
        "\n## Table 3: detection and prediction at FPR = {PAPER_FPR}\n"
    );
    let _ = writeln!(
        r,
        "Detection: mean time from onset to the first point at or above the threshold that gives FPR 0.06 on that event kind's ROC (detected events / runs). Prediction: mean time from the first point at or above the FPR-0.06 threshold inside the k-step window before the onset, to the onset (predicted / runs); points every {} ticks. Times in ms.\n",
        i.prediction_stride
    );
    let _ = writeln!(
        r,
        "| model | encoder | sweep | out-of-workspace | sweep k=100 | sweep k=1000 | sweep k=2000 | paper: encoder, sweep, k=1000, k=2000 |\n|---|---|---|---|---|---|---|---|"
    );
    for (m, name) in names.iter().enumerate() {
        let d = &detection[m];
        let cell = detection_cell;
        let p = |h: usize| {
            let x = &prediction[m][h][1];
            format!(
                "{} ({}/{})",
                ms(x.mean_lead_ms),
                x.predicted.0,
                x.predicted.1
            )
        };
        let paper = paper_t3(name);
        let _ = writeln!(
            r,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            name.to_uppercase(),
            cell(&d[0]),
            cell(&d[1]),
            cell(&d[2]),
            p(0),
            p(1),
            p(2),
            paper.join(", ")
        );
    }
    for (b, name) in results.baseline_names.iter().enumerate() {
        let d = &results.baseline_detection[b];
        let cell = detection_cell;
        let _ = writeln!(
            r,
            "| {} (baseline) | {} | {} | {} | - | - | - | - |",
            name.to_uppercase(),
            cell(&d[0]),
            cell(&d[1]),
            cell(&d[2]),
        );
    }
    let _ = writeln!(
        r,
        "\nAUC of the detection ROC per event kind (a model's row: its smoothed NLL, the paper's score; its \"whole detector\" row: the monitor's detection margin, every statistic the detection alarm reads (smoothed NLL, CUSUMs, rate, drive and contact checks) over its own threshold, the largest taken, so one factor scales every threshold and the deployable thresholds are the margin 1):\n"
    );
    r.push_str(&event_kinds_header());
    for (m, name) in names.iter().enumerate() {
        let cells: Vec<String> = detection[m]
            .iter()
            .map(|d| format!("{:.3}", d.roc.auc))
            .collect();
        let _ = writeln!(r, "| {} | {} |", name.to_uppercase(), cells.join(" | "));
    }
    for (m, name) in names.iter().enumerate() {
        let Some(whole) = &results.detector[m] else {
            continue;
        };
        let cells: Vec<String> = whole.iter().map(|w| format!("{:.3}", w.roc.auc)).collect();
        let _ = writeln!(
            r,
            "| {} whole detector (margin) | {} |",
            name.to_uppercase(),
            cells.join(" | ")
        );
    }
    for (b, name) in results.baseline_names.iter().enumerate() {
        let cells: Vec<String> = results.baseline_detection[b]
            .iter()
            .map(|d| format!("{:.3}", d.roc.auc))
            .collect();
        let _ = writeln!(
            r,
            "| {} (baseline) | {} |",
            name.to_uppercase(),
            cells.join(" | ")
        );
    }
    r.push_str(&crate::eval::report_detector::section(results));
    let _ = writeln!(
        r,
        "\nPrediction AUC (k = 100 / 1000 / 2000 model steps) per paper event (n/a: no prediction point before the onset, as for the out-of-workspace target, which enters with the task):\n"
    );
    let _ = writeln!(
        r,
        "| model | encoder | sweep | out-of-workspace |\n|---|---|---|---|"
    );
    for (m, name) in names.iter().enumerate() {
        let cells: Vec<String> = (0..3)
            .map(|e| {
                (0..HORIZONS.len())
                    .map(|h| {
                        let roc = &prediction[m][h][e].roc;
                        if roc.counts.0 == 0 {
                            "n/a".to_owned()
                        } else {
                            format!("{:.3}", roc.auc)
                        }
                    })
                    .collect::<Vec<_>>()
                    .join(" / ")
            })
            .collect();
        let _ = writeln!(r, "| {} | {} |", name.to_uppercase(), cells.join(" | "));
    }
    r.push_str(&crate::eval::report_foresight::section(results, i.period_s));
    let _ = writeln!(
        r,
        "\n## Deployable thresholds\n\nFPR 0.06 per point is a false alarm every few milliseconds at 2 kHz. Each model's own threshold is calibrated on held-out normal runs only (a conformal bound on the probability that a normal run raises any alarm; `models inspect` shows it). A model's detection here is the monitor's own condition (`monitor::scorer::Scorer`): its smoothed NLL at the threshold, or any of its per-group CUSUMs or rate checks beyond theirs. At those thresholds, on these runs:\n"
    );
    let _ = writeln!(
        r,
        "| model | threshold | normal runs with a false alarm [95 %] | {} |\n|---|---|---|{}",
        event_kinds()
            .map(|k| format!("{} detected [95 %], delay median / p90 ms", k.name()))
            .join(" | "),
        "---|".repeat(event_kinds().len())
    );
    for (m, (name, (_, model))) in names.iter().zip(i.models).enumerate() {
        let cells: Vec<String> = detection[m].iter().map(deployed_cell).collect();
        let _ = writeln!(
            r,
            "| {} | {:.2} nats | {} | {} |",
            name.to_uppercase(),
            model.calibration.as_ref().map_or(f64::NAN, |c| c.threshold),
            count_with_interval(false_alarms[m].0, false_alarms[m].1),
            cells.join(" | ")
        );
    }
    for (b, fitted) in i.baselines.iter().enumerate() {
        let cells: Vec<String> = results.baseline_detection[b]
            .iter()
            .map(deployed_cell)
            .collect();
        let fa = results.baseline_false_alarms[b];
        let _ = writeln!(
            r,
            "| {} (baseline) | {:.2} {} | {} | {} |",
            fitted.baseline.name().to_uppercase(),
            fitted.threshold,
            match fitted.baseline {
                crate::eval::baseline::Baseline::Var1(_) => "nats",
                crate::eval::baseline::Baseline::Pca(_) => "SPE",
            },
            count_with_interval(fa.0, fa.1),
            cells.join(" | ")
        );
    }
    report_baselines::baselines_section(&mut r, i);
    goals(&mut r, names, fits, detection, prediction, false_alarms);
    report_baselines::baseline_goal(&mut r, results);
    r.push_str(&crate::eval::report_detector::goal(results));
    r.push_str(&crate::eval::report_foresight::goals(results));
    let _ = writeln!(
        r,
        "\n## Definitions\n\n- Detection score: the mean NLL of the last {} transitions (the monitor's smoothing); a run's first {} points have none and are left out.\n- Detection labels: points of an event run from its onset to its end are positive; the run's other points (before the onset, after the end) and every normal point are negative; runs of other event kinds are not in a kind's ROC.\n- Prediction labels: a point before an event's onset is positive if the event starts within the horizon (k model steps = k·lag ticks); points at or after the onset are left out; normal points are negative; a diverged rollout counts as +∞.\n- Threshold at FPR α: the smallest score whose share of negatives at or above it is at most α (a tie group that would exceed α is left out whole). Points at or above the threshold are flagged.\n- Time to detect: ticks from the onset to the first flagged point before the event's end × the tick period ({} ms).\n- Onsets come from the ground truth of the simulation (`lab/src/events.rs`). A saturation acts only once a command reaches its reduced limit: its onset is the first command the limit cut, and a saturation run in which it never did has no onset (all its points are negatives, and it is not counted among the runs to detect).\n",
        i.window,
        i.window,
        i.period_s * 1e3
    );
    let _ = writeln!(
        r,
        "## Figures\n\n- `roc_detection.png|svg`: detection ROC per paper event, a curve per model (the paper's Figure 2, top).\n- `roc_detection_extra.png|svg`: the same for the plant faults the models were never tuned for.\n- `roc_prediction.png|svg`: sweep prediction ROC per horizon by the DBN's mean rollouts (Figure 2, bottom).\n- `roc_lookahead.png|svg`: sweep prediction ROC per horizon by the lookahead predictor.\n- `lookahead_tip.png|svg`: the tip the lookahead predicted 0.5 s ahead, against the tip and the plan, for a normal and a sweep run.\n- `trajectories.png|svg`: needle tip of a normal and an encoder-failure run, with the reference (Figure 1).\n- `nll_encoder.png|svg`: smoothed NLL over time of the encoder-failure run, with the thresholds and the onset.\n\n![detection ROC](roc_detection.png)\n![prediction ROC](roc_prediction.png)\n![lookahead ROC](roc_lookahead.png)\n![lookahead tip](lookahead_tip.png)\n![trajectories](trajectories.png)\n![NLL](nll_encoder.png)\n\nRaw scores: `scores.csv` (model, run, kind, row, score, label; every point of the event runs, every {}th point of the normal runs, with a `weight` column to recompute the ROC) and `predictions.csv` (model, k, run, kind, row, score, label).",
        normal_decimation(i)
    );
    r
}

/// The goals, checked against what was measured.
fn goals(
    r: &mut String,
    names: &[&str],
    fits: &[Fit],
    detection: &[Vec<Detection>],
    prediction: &[Vec<Vec<PredictionFigures>>],
    false_alarms: &[(usize, usize)],
) {
    let yes = |b: bool| if b { "met" } else { "**not met**" };
    let _ = writeln!(r, "\n## Goals\n\n| goal | measured | |\n|---|---|---|");
    if let Some(m) = names.iter().position(|n| *n == "hs") {
        let f = &fits[m];
        let _ = writeln!(
            r,
            "| HS r² hardware ≥ 0.999, software ≥ 0.97 | {:.4}, {:.4} | {} |",
            f.hardware,
            f.software,
            yes(f.hardware >= 0.999 && f.software >= 0.97)
        );
    }
    for (e, label) in [(0, "encoder failures"), (2, "out-of-workspace events")] {
        let cells: Vec<String> = names
            .iter()
            .enumerate()
            .map(|(m, n)| {
                let d = &detection[m][e];
                format!(
                    "{} {}/{}, max {} ms",
                    n.to_uppercase(),
                    d.detected.0,
                    d.detected.1,
                    ms(d.max_delay_ms)
                )
            })
            .collect();
        let ok = detection.iter().all(|d| {
            d[e].detected.0 == d[e].detected.1 && d[e].detected.1 > 0 && d[e].max_delay_ms <= 10.0
        });
        let _ = writeln!(
            r,
            "| every model detects all {label} at FPR 0.06 within 10 ms | {} | {} |",
            cells.join("; "),
            yes(ok)
        );
    }
    if let Some(m) = names.iter().position(|n| *n == "hs10") {
        let d = &detection[m][1];
        let _ = writeln!(
            r,
            "| HS10 detects the sweeps at FPR 0.06 | {}/{} | {} |",
            d.detected.0,
            d.detected.1,
            yes(d.detected.0 == d.detected.1 && d.detected.1 > 0)
        );
    }
    let cells: Vec<String> = names
        .iter()
        .enumerate()
        .map(|(m, n)| {
            let caught: usize = (0..3).map(|e| detection[m][e].deployed_detected).sum();
            let total: usize = (0..3).map(|e| detection[m][e].detected.1).sum();
            format!(
                "{}: {}/{} normal runs alarmed, {caught}/{total} events",
                n.to_uppercase(),
                false_alarms[m].0,
                false_alarms[m].1
            )
        })
        .collect();
    let ok = (0..names.len()).any(|m| {
        let caught: usize = (0..3).map(|e| detection[m][e].deployed_detected).sum();
        let total: usize = (0..3).map(|e| detection[m][e].detected.1).sum();
        false_alarms[m].0 == 0 && caught * 15 >= total * 14 && total > 0
    });
    let _ = writeln!(
        r,
        "| at the deployable threshold: no false alarm on the normal runs while detecting at least 14/15 of the paper events | {} | {} |",
        cells.join("; "),
        yes(ok)
    );
    let best = (0..names.len())
        .map(|m| prediction[m][1][1].mean_lead_ms)
        .filter(|v| v.is_finite())
        .fold(f64::NAN, f64::max);
    let _ = writeln!(
        r,
        "| sweep predicted ≥ 1.5 s ahead at k = 1000 for some model (mean rollouts, windowed lead) | best mean lead {} ms | {} |",
        ms(best),
        yes(best >= 1500.0)
    );
}
