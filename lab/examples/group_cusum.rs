//! Faster detection at the same per-run false-alarm bound, measured: the paper's 50-step
//! smoothed NLL alone against the smoothed NLL together with one CUSUM per motor and subsystem
//! (Page's CUSUM of the group's standardized excess NLL, `monitor::explanation`'s per-variable
//! excess summed over the group), both calibrated on the same held-out normal runs.
//!
//! Calibration: each statistic's per-run maximum over `CAL` normal runs; the smoothed NLL gets
//! β/2 and each of the G group CUSUMs β/(2G) (a union bound: a normal run raises any of them
//! with probability at most β), each threshold the split-conformal order statistic or, where
//! the runs are too few, the exponential-tail extrapolation the model files use
//! (`models::calibration::calibrate_maxima_with_tail`). The groups' standardization (each
//! group's per-tick mean and σ of its excess) comes from the first `CAL/4` of those runs.
//! Then fresh normal runs (false alarms) and event runs (detection rate, delay from onset).
//!
//! `cargo run --release -p sabir-lab --example group_cusum -- MODEL.dbn [CAL] [FRESH] [PER_KIND] [K]`

use std::sync::Mutex;

use models::calibration::calibrate_maxima_with_tail;
use models::file;
use monitor::scorer::Scorer;
use sabir_lab::batch::simulate_runs;
use sabir_lab::events::{LabeledRun, RunKind, specs};
use sabir_lab::sabir::sabir_schema;
use sabir_protocol::{Cause, cause::cause_of};

const BETA: f64 = 0.0025;
const GROUPS: usize = 10;

/// Per-tick group excesses of a run (rows × GROUPS), and its smoothed NLL per row.
fn group_series(
    model: &models::DbnModel,
    run: &LabeledRun,
    window: usize,
) -> (Vec<[f64; GROUPS]>, Vec<f64>) {
    let predicted: Vec<bool> = model.cpds.iter().map(Option::is_some).collect();
    let group: Vec<Option<usize>> = (0..model.width())
        .map(|i| {
            let c = cause_of(i) as usize;
            (predicted[i] && c >= 1).then(|| c - 1)
        })
        .collect();
    let mut scorer = Scorer::for_evaluation(model.clone(), window);
    let lag = model.lag();
    let t = &run.trajectory;
    let mut per_var = vec![0.0; model.width()];
    let mut excess = vec![0.0; model.width()];
    let mut groups = vec![[f64::NAN; GROUPS]; t.len()];
    let mut smoothed = vec![f64::NAN; t.len()];
    for row in 0..t.len() {
        let r = scorer.process(run.first_tick + row as u64, t.row(row));
        if r.nll.is_some() && scorer.is_warm() {
            smoothed[row] = r.smoothed;
        }
        if row >= lag {
            model.score_with_excess(t.row(row - lag), t.row(row), &mut per_var, &mut excess);
            let mut g = [0.0; GROUPS];
            for (i, e) in excess.iter().enumerate() {
                if let Some(k) = group[i] {
                    g[k] += e;
                }
            }
            groups[row] = g;
        }
    }
    (groups, smoothed)
}

/// The CUSUM series' running maximum per group and the first row each crosses `h` (if given).
struct Cusum {
    mean: [f64; GROUPS],
    sd: [f64; GROUPS],
    k: f64,
}

impl Cusum {
    /// Per group: the maximum of the CUSUM over the run, and the first row at or above `h[g]`
    /// at or after `from`.
    fn run(
        &self,
        series: &[[f64; GROUPS]],
        h: Option<&[f64; GROUPS]>,
        from: usize,
    ) -> ([f64; GROUPS], [Option<usize>; GROUPS]) {
        let mut c = [0.0; GROUPS];
        let mut max = [f64::NEG_INFINITY; GROUPS];
        let mut first = [None; GROUPS];
        for (row, e) in series.iter().enumerate() {
            if e[0].is_nan() {
                continue;
            }
            for g in 0..GROUPS {
                if self.sd[g] <= 0.0 {
                    continue;
                }
                c[g] = (c[g] + (e[g] - self.mean[g]) / self.sd[g] - self.k).max(0.0);
                max[g] = max[g].max(c[g]);
                if let Some(h) = h
                    && first[g].is_none()
                    && row >= from
                    && c[g] >= h[g]
                {
                    first[g] = Some(row);
                }
            }
        }
        (max, first)
    }
}

fn quantiles(mut v: Vec<f64>) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.9))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: group_cusum MODEL.dbn [CAL] [FRESH] [PER_KIND] [K]");
    let num = |a: Option<String>, d: usize| a.map_or(d, |s| s.parse().expect("a number"));
    let cal = num(args.next(), 200);
    let fresh = num(args.next(), 200);
    let per_kind = num(args.next(), 20);
    let k: f64 = args
        .next()
        .map_or(0.5, |s| s.parse().expect("K is a number"));
    let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
    let config = sabir_config::load_or_default(None)
        .expect("defaults")
        .config;
    let window = config.monitor.window;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let period_ms = config.clock.period_ns as f64 * 1e-6;

    // Calibration runs: group excess moments from the first quarter, maxima from all.
    let cal_specs = specs(cal, &[], 9001);
    let series: Mutex<Vec<Option<(Vec<[f64; GROUPS]>, f64)>>> = Mutex::new(vec![None; cal]);
    simulate_runs(
        &config,
        &cal_specs,
        threads,
        "calibration runs",
        |i, run| {
            let (g, s) = group_series(&model, &run, window);
            let max = s
                .iter()
                .copied()
                .filter(|v| !v.is_nan())
                .fold(f64::NEG_INFINITY, f64::max);
            // Keep every 1 in 4 rows' group excesses of the first quarter for the moments, and
            // the whole series of every run for its CUSUM maxima (computed below).
            series.lock().unwrap()[i] = Some((g, max));
        },
    )
    .expect("runs simulate");
    let series: Vec<(Vec<[f64; GROUPS]>, f64)> = series
        .into_inner()
        .unwrap()
        .into_iter()
        .map(Option::unwrap)
        .collect();
    let mut mean = [0.0; GROUPS];
    let mut sq = [0.0; GROUPS];
    let mut n = 0.0;
    for (g, _) in &series[..cal / 4] {
        for e in g.iter().filter(|e| !e[0].is_nan()) {
            for j in 0..GROUPS {
                mean[j] += e[j];
                sq[j] += e[j] * e[j];
            }
            n += 1.0;
        }
    }
    let mut sd = [0.0; GROUPS];
    for j in 0..GROUPS {
        mean[j] /= n;
        sd[j] = (sq[j] / n - mean[j] * mean[j]).max(0.0).sqrt();
    }
    let cusum = Cusum { mean, sd, k };
    let mut group_maxima: Vec<Vec<f64>> = vec![Vec::new(); GROUPS];
    let mut nll_maxima = Vec::new();
    for (g, m) in &series {
        let (max, _) = cusum.run(g, None, 0);
        for j in 0..GROUPS {
            group_maxima[j].push(max[j]);
        }
        nll_maxima.push(*m);
    }
    drop(series);
    let nll_alone = calibrate_maxima_with_tail(nll_maxima.clone(), window, BETA, "cal").threshold;
    let nll_half = calibrate_maxima_with_tail(nll_maxima, window, BETA / 2.0, "cal").threshold;
    let mut h = [f64::INFINITY; GROUPS];
    for j in 0..GROUPS {
        if sd[j] > 0.0 {
            h[j] = calibrate_maxima_with_tail(
                group_maxima[j].clone(),
                window,
                BETA / 2.0 / GROUPS as f64,
                "cal",
            )
            .threshold;
        }
    }
    println!(
        "model {} ({path}); {cal} calibration runs, CUSUM allowance k = {k}",
        model.kind.name()
    );
    println!(
        "smoothed NLL threshold alone (β) {nll_alone:.1}, with the CUSUMs (β/2) {nll_half:.1}; the model's own {:.1}",
        model.calibration.as_ref().map_or(f64::NAN, |c| c.threshold)
    );
    for j in 0..GROUPS {
        println!(
            "  {:>20}: mean {:8.3} sd {:8.3} h {:8.2}",
            Cause::ALL[j + 1].describe(),
            mean[j],
            sd[j],
            h[j]
        );
    }

    // Fresh normal runs and events.
    let kinds = [
        RunKind::Encoder,
        RunKind::EncoderZero,
        RunKind::Slip,
        RunKind::Saturation,
        RunKind::Noise,
        RunKind::Sweep,
        RunKind::Oow,
    ];
    let plan: Vec<(RunKind, usize)> = kinds.iter().map(|&k| (k, per_kind)).collect();
    let test_specs = specs(fresh, &plan, 9002);
    // Per run: kind, onset, first row (from the cause or onset) of: NLL alone, NLL half, any CUSUM; and which group.
    type Outcome = (
        RunKind,
        Option<usize>,
        Option<usize>,
        Option<usize>,
        Option<(usize, usize)>,
        bool,
        bool,
    );
    let outcomes: Mutex<Vec<Outcome>> = Mutex::new(Vec::new());
    simulate_runs(&config, &test_specs, threads, "test runs", |_, run| {
        let (g, s) = group_series(&model, &run, window);
        let first = |thr: f64, from: usize| {
            s.iter()
                .enumerate()
                .skip(from)
                .find(|(_, v)| **v >= thr)
                .map(|(r, _)| r)
        };
        let (_, cus) = cusum.run(&g, Some(&h), 0);
        let any_before = |thr: f64, end: usize| s[..end].iter().any(|v| *v >= thr);
        let start = run.cause.or(run.onset).unwrap_or(s.len());
        let cus_first = cus
            .iter()
            .enumerate()
            .filter_map(|(j, r)| r.map(|r| (r, j)))
            .min();
        let false_alone = any_before(nll_alone, start);
        let false_combined =
            any_before(nll_half, start) || cus_first.is_some_and(|(r, _)| r < start);
        let onset = run.onset;
        let from = onset.unwrap_or(s.len());
        outcomes.lock().unwrap().push((
            run.spec.kind,
            onset,
            first(nll_alone, from),
            first(nll_half, from),
            cus.iter()
                .enumerate()
                .filter_map(|(j, r)| r.filter(|&r| r >= from).map(|r| (r, j)))
                .min(),
            false_alone,
            false_combined,
        ));
        let _ = run;
    })
    .expect("runs simulate");
    let outcomes = outcomes.into_inner().unwrap();
    let normal: Vec<&Outcome> = outcomes.iter().filter(|o| o.0 == RunKind::Normal).collect();
    println!(
        "\nfresh normal runs with a false alarm: smoothed NLL alone {} / {}, combined {} / {}",
        normal.iter().filter(|o| o.5).count(),
        normal.len(),
        normal.iter().filter(|o| o.6).count(),
        normal.len()
    );
    println!(
        "\n| kind | runs with an event | NLL alone: detected, median / p90 ms | combined: detected, median / p90 ms | first by a CUSUM | false alarms before the event (alone / combined) |"
    );
    println!("|---|---|---|---|---|---|");
    for kind in kinds {
        let of: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| o.0 == kind && o.1.is_some())
            .collect();
        let delay =
            |r: Option<usize>, o: &Outcome| r.map(|r| (r - o.1.unwrap()) as f64 * period_ms);
        let alone: Vec<f64> = of
            .iter()
            .filter(|o| !o.5)
            .filter_map(|o| delay(o.2, o))
            .collect();
        let mut by_cusum = 0;
        let combined: Vec<f64> = of
            .iter()
            .filter(|o| !o.6)
            .filter_map(|o| {
                let c = o.4.map(|(r, _)| r);
                let best = match (o.3, c) {
                    (Some(a), Some(b)) => Some(a.min(b)),
                    (a, b) => a.or(b),
                };
                if c.is_some() && best == c {
                    by_cusum += 1;
                }
                delay(best, o)
            })
            .collect();
        let (am, ap) = quantiles(alone.clone());
        let (cm, cp) = quantiles(combined.clone());
        println!(
            "| {kind:?} | {} | {} ({am:.1} / {ap:.1}) | {} ({cm:.1} / {cp:.1}) | {by_cusum} | {} / {} |",
            of.len(),
            alone.len(),
            combined.len(),
            of.iter().filter(|o| o.5).count(),
            of.iter().filter(|o| o.6).count(),
        );
    }
}
