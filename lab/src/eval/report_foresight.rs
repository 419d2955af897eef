//! The report's section on the lookahead predictor: the tip-error table on normal runs, sweep
//! prediction per horizon (AUC, leads both ways, what the calibrated thresholds do), rendered
//! from [`EvalResults`].

use std::fmt::Write;

use monitor::tip_lookahead::HORIZONS;

use crate::eval::foresight::AtThreshold;
use crate::eval::results::{EvalResults, FORESIGHT_EVENTS};

fn ms(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else {
        format!("{v:.0}")
    }
}

fn at(a: &AtThreshold, runs: (usize, usize)) -> String {
    format!(
        "{}/{} (lead {} ms, min {}; {} before the cause); normal runs flagged {}/{}",
        a.predicted,
        runs.0,
        ms(a.mean_lead_ms),
        ms(a.min_lead_ms),
        a.before_cause,
        a.normal_flagged,
        runs.1
    )
}

/// The section, or nothing when no model has a lookahead.
pub fn section(results: &EvalResults, period_s: f64) -> String {
    let mut r = String::new();
    if results.foresight.iter().all(Option::is_none) {
        return r;
    }
    let ticks = |k: u32| format!("k = {k} ({} s)", k as f64 * period_s);
    let _ = writeln!(
        r,
        "\n## Prediction by the lookahead predictor\n\nEach model's direct k-step predictor of the tip's deviation from its planned reference (`models::lookahead`, features in `monitor::tip_lookahead`): nothing is iterated, so nothing diverges. The score of a point is the NLL of zero deviation (the reference) under the predicted deviation, summed over x, y, z. Points every 10 ticks with a plan in force; the horizon is in ticks for every model (HS10's lag does not enter).\n\n**Tip error on the normal runs** (predicted tip = the plan's reference k ticks ahead + the predicted deviation, against the actual tip, points every 100 ticks; mm):\n"
    );
    let _ = writeln!(
        r,
        "| model | horizon | points | median | p95 | max | > 10 mm |\n|---|---|---|---|---|---|---|"
    );
    for (name, errors) in results.names.iter().zip(&results.tip_errors) {
        let Some(errors) = errors else { continue };
        for (h, e) in errors.iter().enumerate() {
            let _ = writeln!(
                r,
                "| {} | {} | {} | {:.3} | {:.3} | {:.2} | {} |",
                name.to_uppercase(),
                ticks(HORIZONS[h]),
                e.points,
                e.median,
                e.p95,
                e.max,
                e.diverged
            );
        }
    }
    for (e, kind) in FORESIGHT_EVENTS.iter().enumerate() {
        let _ = writeln!(
            r,
            "\n**{}**: AUC; at FPR {} per point (θ): events predicted inside the window and their lead, and at any time before the onset (with the normal runs θ flags anywhere); at the calibrated prediction threshold of the model file:\n",
            kind.name(),
            crate::eval::analysis::PAPER_FPR
        );
        let _ = writeln!(
            r,
            "| model | horizon | AUC | θ | windowed | any time at θ | at the calibrated threshold |\n|---|---|---|---|---|---|---|"
        );
        for (name, f) in results.names.iter().zip(&results.foresight) {
            let Some(f) = f else { continue };
            for (h, per_event) in f.iter().enumerate() {
                let x = &per_event[e];
                let deployed = x.deployed.as_ref().map_or("not calibrated".into(), |d| {
                    format!("θ {:.1}: {}", d.threshold, at(d, x.runs))
                });
                let _ = writeln!(
                    r,
                    "| {} | {} | {:.3} | {:.1} | {}/{} (lead {} ms) | {} | {} |",
                    name.to_uppercase(),
                    ticks(HORIZONS[h]),
                    x.roc.auc,
                    x.theta,
                    x.windowed.0,
                    x.runs.0,
                    ms(x.windowed.1),
                    at(&x.anytime, x.runs),
                    deployed
                );
            }
        }
    }
    r
}

/// The prediction goals met by the lookahead predictor, as rows of the goals table.
pub fn goals(results: &EvalResults) -> String {
    let mut r = String::new();
    let yes = |b: bool| if b { "met" } else { "**not met**" };
    let sweep = 0; // FORESIGHT_EVENTS[0]
    let k1000 = 1; // HORIZONS[1]
    for (name, f) in results.names.iter().zip(&results.foresight) {
        let Some(f) = f else { continue };
        let x = &f[k1000][sweep];
        let _ = writeln!(
            r,
            "| {} lookahead, sweep at k = 1000: AUC ≥ 0.85 and mean lead (any time, FPR 0.06) ≥ 1.5 s | AUC {:.3}, lead {} ms | {} |",
            name.to_uppercase(),
            x.roc.auc,
            ms(x.anytime.mean_lead_ms),
            yes(x.roc.auc >= 0.85 && x.anytime.mean_lead_ms >= 1500.0)
        );
        // At the calibrated thresholds, every horizon alarms: a normal run is flagged if any
        // horizon flags it; a sweep is predicted if any horizon does before the graze.
        let predicted = (0..HORIZONS.len())
            .filter_map(|h| f[h][sweep].deployed.as_ref().map(|d| d.predicted))
            .max()
            .unwrap_or(0);
        let flagged_max = (0..HORIZONS.len())
            .filter_map(|h| f[h][sweep].deployed.as_ref().map(|d| d.normal_flagged))
            .max()
            .unwrap_or(0);
        let flagged_sum: usize = (0..HORIZONS.len())
            .filter_map(|h| f[h][sweep].deployed.as_ref().map(|d| d.normal_flagged))
            .sum();
        let (runs, normal) = x.runs;
        let _ = writeln!(
            r,
            "| {} lookahead at its calibrated thresholds: no normal run alarmed, ≥ 80 % of sweeps predicted before the graze | normal runs flagged: {flagged_max}–{flagged_sum} of {normal} (at least the most of one horizon, at most the sum over horizons); sweeps predicted (best horizon) {predicted}/{runs} | {} |",
            name.to_uppercase(),
            yes(flagged_sum == 0 && predicted * 5 >= runs * 4 && runs > 0)
        );
    }
    r
}
