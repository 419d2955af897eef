//! Cost of the models on SABiR data: scoring one transition (alone, and as the monitor does it,
//! with each variable's excess kept over the explanation's window) and rolling out k = 2000
//! steps (by the trained model and by the packed one the predictor rolls) for each model kind, and the covariance pass against a plain matrix product of the same shape.
//!
//! Scoring is also timed cold, as the monitor meets it: one transition after the caches were
//! overwritten (4 MiB written: out of L1 and L2, as when the plant and controller ran on the
//! core meanwhile; 64 MiB: out of every cache), for the trained model's layout and for the
//! packed one the monitor scores with (`models::compiled`), median and p99 per transition.
//!
//! Run with `cargo bench -p sabir-lab --bench models`. Models are trained on 16 simulated
//! trajectories (with trees, no oracle), scored on 4 others; figures are medians of 7 repeats.
//! Training time on 400 trajectories is `models train --simulate 400` (it prints its timings).

use std::hint::black_box;
use std::time::Instant;

use models::compiled::CompiledModel;
use models::moments::Moments;
use models::stream::TransitionSample;
use models::training::TreeGrowth;
use models::tree::TreeSettings;
use models::{DbnModel, ModelKind, SearchSettings};
use nalgebra::DMatrix;
use sabir_lab::sabir::simulate_normal;

const REPEATS: usize = 7;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Writes one word of every cache line of `evict` (a value that changes with `round`, so the
/// writes cannot be elided): what was cached before is pushed out.
fn overwrite(evict: &mut [u64], round: usize) {
    for (j, v) in evict.iter_mut().enumerate().step_by(8) {
        *v = v.wrapping_add((j + round) as u64);
    }
    black_box(&*evict);
}

/// Per-transition times (ns) of `score` called once after each overwrite of `evict`.
fn cold_times(
    pairs: &[(&[f64], &[f64])],
    evict: &mut [u64],
    mut score: impl FnMut(&[f64], &[f64]) -> f64,
) -> Vec<f64> {
    let mut total = 0.0;
    let times = pairs
        .iter()
        .enumerate()
        .map(|(k, (x, y))| {
            overwrite(evict, k);
            let t0 = Instant::now();
            total += score(x, y);
            t0.elapsed().as_nanos() as f64
        })
        .collect();
    black_box(total);
    times
}

/// The monitor's per-tick work on a test run, cold (after 64 MiB written): the scorer's
/// `process` (packed scoring, excess window, smoothing) and the flight recorder's `record`
/// (2 s of states and terms), median / p99 ns of each.
fn tick_report(m: &DbnModel, trajectory: &models::data::Trajectory) -> String {
    let mut scorer = monitor::scorer::Scorer::for_evaluation(m.clone(), 50);
    let mut recorder = monitor::recorder::FlightRecorder::new(m.width(), 4000, 2000);
    let mut evict = vec![0u64; 1 << 23];
    let (mut process, mut record) = (Vec::new(), Vec::new());
    for tick in 0..trajectory.len().min(600) {
        overwrite(&mut evict, tick);
        let state = trajectory.row(tick);
        let t0 = Instant::now();
        let r = scorer.process(tick as u64, state);
        let t1 = Instant::now();
        recorder.record(
            tick as u64,
            state,
            r.nll.unwrap_or(f64::NAN),
            r.smoothed,
            scorer.per_variable(),
        );
        let t2 = Instant::now();
        process.push((t1 - t0).as_nanos() as f64);
        record.push((t2 - t1).as_nanos() as f64);
    }
    format!(
        "tick cold after 64 MiB: scorer {:.0}/{:.0} ns, flight recorder {:.0}/{:.0} ns (median/p99)",
        median(process.clone()),
        percentile(process, 0.99),
        median(record.clone()),
        percentile(record, 0.99),
    )
}

/// Cold scoring, trained layout against packed: a line of medians and p99s.
fn cold_report(m: &DbnModel, pairs: &[(&[f64], &[f64])]) -> String {
    let packed = CompiledModel::new(m);
    let (mut per_var, mut excess) = (vec![0.0; m.width()], vec![0.0; m.width()]);
    let mut out = format!("packed {} KiB;", packed.packed_bytes() / 1024);
    for (label, words, count) in [("4 MiB", 1 << 19, 4000), ("64 MiB", 1 << 23, 600)] {
        let mut evict = vec![0u64; words];
        let some = &pairs[..count.min(pairs.len())];
        let trained = cold_times(some, &mut evict, |x, y| {
            m.score_with_excess(x, y, &mut per_var, &mut excess)
        });
        let compact = cold_times(some, &mut evict, |x, y| {
            packed.score_with_excess(x, y, &mut per_var, &mut excess)
        });
        out += &format!(
            " cold after {label}: trained {:.0}/{:.0} ns, packed {:.0}/{:.0} ns (median/p99; median ratio {:.2});",
            median(trained.clone()),
            percentile(trained.clone(), 0.99),
            median(compact.clone()),
            percentile(compact.clone(), 0.99),
            median(compact) / median(trained),
        );
    }
    out
}

fn main() {
    let config = sabir_config::load_or_default(None).unwrap().config;
    let train = simulate_normal(&config, 16, 21, 2, "").unwrap();
    let validation = simulate_normal(&config, 4, 22, 2, "").unwrap();
    let test = simulate_normal(&config, 4, 23, 2, "").unwrap();
    let settings = SearchSettings {
        threads: 2,
        ..SearchSettings::default()
    };
    let growth = TreeGrowth {
        tree: TreeSettings::default(),
        r2_below: 0.9999,
        max_rows: 40_000,
        threads: 2,
    };
    for kind in [ModelKind::Hs, ModelKind::Hs10, ModelKind::HwOnly] {
        let mut m = DbnModel::train(&train, kind, &settings).unwrap();
        let trees = m.grow_trees(
            &TransitionSample::of_dataset(&train, kind.lag(), 40_000),
            &TransitionSample::of_dataset(&validation, kind.lag(), 40_000),
            &growth,
            None,
        );
        let pairs: Vec<(&[f64], &[f64])> = test
            .trajectories
            .iter()
            .flat_map(|t| t.transitions(kind.lag()))
            .take(50_000)
            .collect();
        let mut per_var = vec![0.0; m.width()];
        let score_ns = median(
            (0..REPEATS)
                .map(|_| {
                    let t0 = Instant::now();
                    let mut total = 0.0;
                    for (x, y) in &pairs {
                        total += m.score(x, y, &mut per_var);
                    }
                    black_box(total);
                    t0.elapsed().as_nanos() as f64 / pairs.len() as f64
                })
                .collect(),
        );
        // The monitor's per-tick scoring: the NLL with each variable's excess, pushed into the
        // explanation's window (monitor::explanation), against the NLL alone above.
        let mut excess = vec![0.0; m.width()];
        let mut window = monitor::explanation::WindowedExcess::new(m.width(), 50);
        let explained_ns = median(
            (0..REPEATS)
                .map(|_| {
                    let t0 = Instant::now();
                    let mut total = 0.0;
                    for (x, y) in &pairs {
                        total += m.score_with_excess(x, y, &mut per_var, &mut excess);
                        window.push(&excess);
                    }
                    black_box(total);
                    black_box(window.means());
                    t0.elapsed().as_nanos() as f64 / pairs.len() as f64
                })
                .collect(),
        );
        let packed = CompiledModel::new(&m);
        let packed_ns = median(
            (0..REPEATS)
                .map(|_| {
                    let t0 = Instant::now();
                    let mut total = 0.0;
                    for (x, y) in &pairs {
                        total += packed.score_with_excess(x, y, &mut per_var, &mut excess);
                    }
                    black_box(total);
                    t0.elapsed().as_nanos() as f64 / pairs.len() as f64
                })
                .collect(),
        );
        let cold = cold_report(&m, &pairs);
        let tick = tick_report(&m, &test.trajectories[0]);
        let k = 2000;
        let mut scratch = vec![0.0; m.width()];
        let mut out = vec![0.0; k * m.width()];
        let start = test.trajectories[0].row(3000).to_vec();
        let rollout_us = median(
            (0..REPEATS)
                .map(|_| {
                    let t0 = Instant::now();
                    m.rollout(&start, k, &mut scratch, &mut out);
                    black_box(&out);
                    t0.elapsed().as_nanos() as f64 / 1000.0
                })
                .collect(),
        );
        let packed_rollout_us = median(
            (0..REPEATS)
                .map(|_| {
                    let t0 = Instant::now();
                    packed.rollout(&start, k, &mut scratch, &mut out);
                    black_box(&out);
                    t0.elapsed().as_nanos() as f64 / 1000.0
                })
                .collect(),
        );
        println!(
            "{:<7} score   median {score_ns:>7.0} ns/transition ({trees} trees); with the excess and its window {explained_ns:>7.0} ns (ratio {:.2}); packed, with the excess {packed_ns:>7.0} ns   rollout k=2000 median {rollout_us:>8.0} µs, packed {packed_rollout_us:>8.0} µs (ratio {:.2})",
            kind.name(),
            explained_ns / score_ns,
            packed_rollout_us / rollout_us
        );
        println!("        {cold}");
        println!("        {tick}");
    }
    // The covariance pass: chunk Gram products, against one plain product of the same shape.
    let width = train.schema.len();
    let transitions = train.transition_count(1);
    let flops = transitions as f64 * (2 * width * 2 * width) as f64 * 2.0;
    let moments_s = median(
        (0..3)
            .map(|_| {
                let t0 = Instant::now();
                black_box(Moments::of_dataset_parallel(&train, 1, 2));
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let a = DMatrix::<f64>::from_fn(4096, 2 * width, |i, j| ((i * 31 + j * 17) % 101) as f64);
    let gemm_s = median(
        (0..REPEATS)
            .map(|_| {
                let t0 = Instant::now();
                black_box(a.transpose() * &a);
                t0.elapsed().as_secs_f64()
            })
            .collect(),
    );
    let gemm_gflops = 4096.0 * (2 * width * 2 * width) as f64 * 2.0 / gemm_s / 1e9;
    let moments_gflops = flops / moments_s / 1e9;
    println!(
        "moments {transitions} transitions x {} coordinates: median {moments_s:.2} s, {moments_gflops:.1} GFLOP/s on 2 threads; one 4096-row Gram product on 1 thread: {gemm_gflops:.1} GFLOP/s (ratio {:.2} per thread)",
        2 * width,
        moments_gflops / 2.0 / gemm_gflops
    );
}
