//! How fast a frozen encoder could be caught by the encoder-against-tachometer rate check at
//! other windows and guards, and by a hold statistic, with the false alarms counted on fresh
//! normal runs: an experiment behind the rate check's window and guard (docs/results.md).
//!
//! For each statistic and guard, each motor's threshold is the guard (the monitor's default is 1.2)
//! times the largest `|statistic|` over `--calibrate` normal runs (seed S); then `--fresh` normal runs of
//! another seed count the runs any motor's statistic crosses its threshold in (false alarms),
//! and `--per-kind` frozen-encoder runs (seed S + 1) the delay from the onset to the faulted
//! motor's first crossing. The statistics, per motor (the monitor's pairs,
//! `monitor::sabir_schema::rate_pairs`), with `x` the encoder reading and `v` the tachometer
//! (trapezoidal integration at the tick period):
//!
//! - `window W`: `x(t) − x(t−W) − ∫ v` over the last W transitions (the monitor's, W = 100);
//! - `hold H`: `∫ v` since the reading last changed, at most H transitions back: a reading that
//!   holds while the joint moves more than a count says it is stuck, however slowly it moves;
//! - a union of statistics: the first of them to cross, each at its own threshold.
//!
//! `cargo run --release -p sabir-lab --example rate_windows -- [--calibrate 400] [--fresh 400]
//! [--per-kind 20] [--seed 2027]`

use std::sync::Mutex;

use models::rate_check::{RatePair, run_residuals};
use monitor::sabir_schema::rate_pairs;
use sabir_lab::batch::simulate_runs;
use sabir_lab::events::{LabeledRun, RunKind, specs};

/// The guards over the largest normal residual compared (the monitor's,
/// `models::rate_check::DEFAULT_GUARD`, is 1.2; it was 1.5 before these runs).
const GUARDS: [f64; 4] = [1.1, 1.2, 1.3, 1.5];

/// The statistics compared.
#[derive(Debug, Clone, Copy)]
enum Statistic {
    /// The rate check over a window of this many transitions.
    Window(usize),
    /// The tachometer's travel since the reading last changed, at most this many back.
    Hold(usize),
}

impl Statistic {
    fn name(self) -> String {
        match self {
            Statistic::Window(w) => format!("window {w}"),
            Statistic::Hold(h) => format!("hold {h}"),
        }
    }

    /// The statistic's series for every pair of `pairs` over `run` (0 until it is defined):
    /// a window's by the monitor's own arithmetic (`models::rate_check::run_residuals`).
    fn series(self, run: &LabeledRun, pairs: &[RatePair], period_s: f64) -> Vec<Vec<f64>> {
        let t = &run.trajectory;
        let n = t.len();
        match self {
            Statistic::Window(w) => run_residuals(pairs, w, period_s, t),
            Statistic::Hold(h) => pairs
                .iter()
                .map(|p| {
                    let (x, v) = (p.value as usize, p.rate as usize);
                    // travel[r]: the tachometer's integral from row 0 to row r.
                    let mut travel = vec![0.0; n];
                    for r in 1..n {
                        travel[r] =
                            travel[r - 1] + period_s * 0.5 * (t.row(r - 1)[v] + t.row(r)[v]);
                    }
                    let mut since = 0;
                    (0..n)
                        .map(|r| {
                            if r > 0 && t.row(r)[x] != t.row(r - 1)[x] {
                                since = r;
                            }
                            travel[r] - travel[since.max(r.saturating_sub(h))]
                        })
                        .collect()
                })
                .collect(),
        }
    }
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let (mut calibrate, mut fresh, mut per_kind, mut seed) = (400usize, 400usize, 20usize, 2027u64);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let value: u64 = args
            .next()
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{a} needs a number"));
        match a.as_str() {
            "--calibrate" => calibrate = value as usize,
            "--fresh" => fresh = value as usize,
            "--per-kind" => per_kind = value as usize,
            "--seed" => seed = value,
            other => panic!(
                "unknown argument {other}; usage: rate_windows [--calibrate N] [--fresh N] [--per-kind K] [--seed S]"
            ),
        }
    }
    let config = sabir_config::load_or_default(None)
        .expect("defaults")
        .config;
    let period_s = config.clock.period_ns as f64 * 1e-9;
    let period_ms = period_s * 1e3;
    let statistics = [
        Statistic::Window(100),
        Statistic::Window(200),
        Statistic::Window(1000),
        Statistic::Hold(1000),
        Statistic::Hold(2000),
    ];
    // The monitor's pairs: motor m's encoder reading and tachometer.
    let pairs = rate_pairs();
    assert_eq!(pairs.len(), 5, "one pair per motor");
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    // Each run's largest |statistic| per statistic and motor, by run.
    let peaks = |runs: &[sabir_lab::events::RunSpec], label: &str| -> Vec<Vec<[f64; 5]>> {
        let out: Mutex<Vec<(usize, Vec<[f64; 5]>)>> = Mutex::new(Vec::new());
        simulate_runs(&config, runs, threads, label, |i, run| {
            let per: Vec<[f64; 5]> = statistics
                .iter()
                .map(|s| {
                    let series = s.series(&run, &pairs, period_s);
                    std::array::from_fn(|m| series[m].iter().fold(0.0_f64, |a, g| a.max(g.abs())))
                })
                .collect();
            out.lock().expect("no poison").push((i, per));
        })
        .expect("simulation");
        let mut out = out.into_inner().expect("no poison");
        out.sort_by_key(|(i, _)| *i);
        out.into_iter().map(|(_, p)| p).collect()
    };
    let calibration = peaks(&specs(calibrate, &[], seed), "calibration runs");
    // The largest normal |statistic| per statistic and motor.
    let largest: Vec<[f64; 5]> = (0..statistics.len())
        .map(|s| std::array::from_fn(|m| calibration.iter().fold(0.0_f64, |a, r| a.max(r[s][m]))))
        .collect();
    let fresh_peaks = peaks(&specs(fresh, &[], seed ^ 0xF2E5), "fresh normal runs");
    // Per frozen-encoder run: the faulted motor and, per statistic, |statistic| from the onset.
    type Fault = (usize, Vec<Vec<f64>>);
    let faults: Mutex<Vec<(usize, Fault)>> = Mutex::new(Vec::new());
    let fault_specs: Vec<_> = specs(0, &[(RunKind::Encoder, per_kind)], seed + 1);
    simulate_runs(
        &config,
        &fault_specs,
        threads,
        "frozen-encoder runs",
        |i, run| {
            let (Some(onset), Some(m)) = (run.onset, run.motor) else {
                return;
            };
            let after: Vec<Vec<f64>> = statistics
                .iter()
                .map(|stat| {
                    stat.series(&run, &pairs, period_s)[m][onset..]
                        .iter()
                        .map(|g| g.abs())
                        .collect()
                })
                .collect();
            faults.lock().expect("no poison").push((i, (m, after)));
        },
    )
    .expect("simulation");
    let mut faults = faults.into_inner().expect("no poison");
    faults.sort_by_key(|(i, _)| *i);
    println!(
        "thresholds: guard × the largest of {calibrate} normal runs (seed {seed}); false alarms on {fresh} fresh ones; {} frozen encoders (seed {})\n",
        faults.len(),
        seed + 1
    );
    println!(
        "| statistics | guard | fresh normal runs alarmed | frozen encoders detected | delay median / p90 / max, ms |"
    );
    println!("|---|---|---|---|---|");
    let report = |chosen: &[usize], guard: f64| {
        let over = |s: usize, m: usize, g: f64| g > guard * largest[s][m];
        let alarmed = fresh_peaks
            .iter()
            .filter(|r| chosen.iter().any(|&s| (0..5).any(|m| over(s, m, r[s][m]))))
            .count();
        let mut delays: Vec<f64> = faults
            .iter()
            .filter_map(|(_, (m, after))| {
                chosen
                    .iter()
                    .filter_map(|&s| after[s].iter().position(|&g| over(s, *m, g)))
                    .min()
            })
            .map(|d| d as f64 * period_ms)
            .collect();
        delays.sort_by(f64::total_cmp);
        let names: Vec<String> = chosen.iter().map(|&s| statistics[s].name()).collect();
        println!(
            "| {} | {guard} | {alarmed} / {fresh} | {} / {} | {:.1} / {:.1} / {:.1} |",
            names.join(" + "),
            delays.len(),
            faults.len(),
            quantile(&delays, 0.5),
            quantile(&delays, 0.9),
            delays.last().copied().unwrap_or(f64::NAN)
        );
    };
    for guard in GUARDS {
        for s in 0..statistics.len() {
            report(&[s], guard);
        }
        report(&[0, statistics.len() - 1], guard);
    }
    let largest_line: Vec<String> = statistics
        .iter()
        .zip(&largest)
        .map(|(s, t)| {
            format!(
                "{} {:.2e}..{:.2e}",
                s.name(),
                t.iter().copied().fold(f64::INFINITY, f64::min),
                t.iter().copied().fold(0.0, f64::max)
            )
        })
        .collect();
    println!(
        "\nlargest normal |statistic| (rad, smallest..largest motor): {}",
        largest_line.join("; ")
    );
}
