//! The report's whole detector at the paper's operating point: every statistic the monitor's
//! detection alarm reads, at the one margin that gives FPR 0.06 per point on each event kind's
//! ROC, with detection counts and delay medians and p90s (Table 3 gives the smoothed NLL's
//! means, as the paper does), and the goal that every paper event is then detected with a
//! median delay of at most 10 ms.

use std::fmt::Write as _;

use crate::eval::analysis::PAPER_FPR;
use crate::eval::inputs::event_kinds;
use crate::eval::intervals::count_with_interval;
use crate::eval::report_cells::{event_kinds_header, ms};
use crate::eval::results::{EvalResults, PAPER_EVENTS};
use crate::eval::whole_detector::WholeDetector;

/// The goal's bound on the median delay at FPR 0.06, ms.
const MEDIAN_GOAL_MS: f64 = 10.0;

/// [`ms`], with "∞" for a wait that never ends (a normal run with no flag after a row).
fn wait_ms(v: f64) -> String {
    if v.is_infinite() { "∞".into() } else { ms(v) }
}

/// The table of each calibrated model's whole detector at FPR 0.06, every event kind.
pub fn section(results: &EvalResults) -> String {
    let mut r = String::new();
    if results.detector.iter().all(Option::is_none) {
        return r;
    }
    let _ = writeln!(
        r,
        "\nThe whole detector at FPR {PAPER_FPR} per point: the margin θ that gives that rate on each event kind's ROC (the deployable thresholds are margin 1), events detected at it [95 %], the delay from the onset, median / p90 ms, and in brackets what chance gives: the median wait from a row of a normal run to its next flagged row, ms (at 6 % of the points flagged, a delay near it is the flag rate's, not the event's):\n"
    );
    r.push_str(&event_kinds_header());
    for (name, whole) in results.names.iter().zip(&results.detector) {
        let Some(whole) = whole else { continue };
        let cells: Vec<String> = whole
            .iter()
            .map(|w| {
                format!(
                    "θ {:.3}: {}, {} / {} (chance {})",
                    w.theta,
                    count_with_interval(w.detected.0, w.detected.1),
                    ms(w.median_ms),
                    ms(w.p90_ms),
                    wait_ms(w.chance_median_ms)
                )
            })
            .collect();
        let _ = writeln!(r, "| {} | {} |", name.to_uppercase(), cells.join(" | "));
    }
    r
}

/// Whether a whole detector meets the goal on one event kind: every event detected, median
/// delay within [`MEDIAN_GOAL_MS`].
fn meets(w: &WholeDetector) -> bool {
    w.detected.1 > 0 && w.detected.0 == w.detected.1 && w.median_ms <= MEDIAN_GOAL_MS
}

/// The goal row: at FPR 0.06, HS's whole detector detects every paper event with a median
/// delay of at most 10 ms.
pub fn goal(results: &EvalResults) -> String {
    let mut r = String::new();
    let Some(hs) = results.names.iter().position(|n| *n == "hs") else {
        return r;
    };
    let Some(whole) = &results.detector[hs] else {
        return r;
    };
    let kinds = event_kinds();
    let mut ok = true;
    let mut cells = Vec::new();
    for kind in PAPER_EVENTS {
        let Some(e) = kinds.iter().position(|&k| k == kind) else {
            continue;
        };
        let w = &whole[e];
        ok &= meets(w);
        cells.push(format!(
            "{} {}/{}, median {} ms (chance {} ms){}",
            kind.name(),
            w.detected.0,
            w.detected.1,
            ms(w.median_ms),
            wait_ms(w.chance_median_ms),
            if meets(w) { "" } else { " ✗" }
        ));
    }
    let _ = writeln!(
        r,
        "| at FPR 0.06, HS's whole detector detects every paper event with median delay ≤ {MEDIAN_GOAL_MS:.0} ms | {} | {} |",
        cells.join("; "),
        if ok { "met" } else { "**not met**" }
    );
    r
}
