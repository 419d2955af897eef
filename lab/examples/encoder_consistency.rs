//! Scratch measurement: how soon an encoder-versus-tachometer consistency residual sees a
//! frozen encoder, at a threshold no normal run reaches. Per motor and window `W` ticks:
//! `g(t) = q(t) − q(t−W) − dt·Σ (ω(i−1) + ω(i))/2`, the encoder's travel minus the
//! tachometer's integrated travel. Thresholds: the largest |g| per motor over the normal runs,
//! times a margin. Beside the sliding windows, the *stall* residual: the tachometer's
//! integrated travel since the encoder's reading last changed (at most `CAP` ticks back). A
//! working encoder changes its reading within one count of travel, so in normal running it
//! stays within a count however slowly the joint turns; a frozen one accumulates it.
//!
//! `cargo run --release -p sabir-lab --example encoder_consistency -- [NORMAL] [PER_KIND]`

use std::sync::Mutex;

use sabir_lab::batch::simulate_runs;
use sabir_lab::events::{LabeledRun, RunKind, specs};

const WINDOWS: [usize; 5] = [10, 20, 50, 100, 200];

/// The stall residual's longest look back, ticks: past it the accumulation restarts.
const CAP: usize = 4000;

fn stall(run: &LabeledRun, dt: f64) -> Vec<[f64; 5]> {
    let t = &run.trajectory;
    let mut out = vec![[0.0; 5]; t.len()];
    let mut sum = [0.0f64; 5];
    let mut ticks = [0usize; 5];
    for r in 1..t.len() {
        for m in 0..5 {
            if t.row(r)[m] != t.row(r - 1)[m] || ticks[m] >= CAP {
                sum[m] = 0.0;
                ticks[m] = 0;
            } else {
                sum[m] += 0.5 * (t.row(r - 1)[5 + m] + t.row(r)[5 + m]) * dt;
                ticks[m] += 1;
            }
            out[r][m] = sum[m];
        }
    }
    out
}

fn residuals(run: &LabeledRun, w: usize, dt: f64) -> Vec<[f64; 5]> {
    let t = &run.trajectory;
    let mut out = vec![[0.0; 5]; t.len()];
    for (r, o) in out.iter_mut().enumerate().skip(w) {
        for m in 0..5 {
            let travel = t.row(r)[m] - t.row(r - w)[m];
            let integrated: f64 = (r - w + 1..=r)
                .map(|i| 0.5 * (t.row(i - 1)[5 + m] + t.row(i)[5 + m]) * dt)
                .sum();
            o[m] = travel - integrated;
        }
    }
    out
}

fn main() {
    let mut args = std::env::args().skip(1);
    let normal: usize = args.next().map_or(100, |v| v.parse().unwrap());
    let per_kind: usize = args.next().map_or(20, |v| v.parse().unwrap());
    let config = sabir_config::load_or_default(None).unwrap().config;
    let dt = config.clock.period_ns as f64 * 1e-9;
    let ms = dt * 1e3;
    let all = specs(
        normal,
        &[
            (RunKind::Encoder, per_kind),
            (RunKind::EncoderZero, per_kind),
        ],
        2028,
    );
    // Per window: per-motor max |g| over normal runs; per event run: (kind, onset, motor, g).
    let peaks = Mutex::new(vec![[0.0f64; 5]; WINDOWS.len() + 1]);
    let events = Mutex::new(Vec::new());
    simulate_runs(&config, &all, 2, "runs", |_, run| {
        let mut gs: Vec<Vec<[f64; 5]>> = WINDOWS.iter().map(|&w| residuals(&run, w, dt)).collect();
        gs.push(stall(&run, dt));
        if run.spec.kind == RunKind::Normal {
            let mut p = peaks.lock().unwrap();
            for (wi, g) in gs.iter().enumerate() {
                for row in g {
                    for m in 0..5 {
                        p[wi][m] = p[wi][m].max(row[m].abs());
                    }
                }
            }
        } else if let (Some(on), Some(motor)) = (run.onset, run.motor) {
            events.lock().unwrap().push((run.spec.kind, on, motor, gs));
        }
    })
    .unwrap();
    let peaks = peaks.into_inner().unwrap();
    let events = events.into_inner().unwrap();
    let count = std::f64::consts::TAU
        / (config.plant.sensors.encoder_counts_per_rev as f64 * config.plant.drive.gear_ratio);
    println!("one count {count:.3e} rad; {normal} normal runs");
    let names: Vec<String> = WINDOWS
        .iter()
        .map(|w| format!("W = {w}"))
        .chain([format!("stall (cap {CAP})")])
        .collect();
    for (wi, w) in names.iter().enumerate() {
        let p: Vec<String> = peaks[wi]
            .iter()
            .map(|v| format!("{:.2}", v / count))
            .collect();
        println!("{w}: normal max |g| per motor, counts: {}", p.join(" "));
        for margin in [1.0, 1.25, 1.5, 2.0] {
            for kind in [RunKind::Encoder, RunKind::EncoderZero] {
                let mut delays = Vec::new();
                let mut early = 0;
                let mut of = 0;
                for (k, on, motor, gs) in &events {
                    if *k != kind {
                        continue;
                    }
                    of += 1;
                    let th = peaks[wi][*motor] * margin;
                    // Any motor over its threshold: the first crossing.
                    let first = gs[wi]
                        .iter()
                        .position(|row| (0..5).any(|m| row[m].abs() > peaks[wi][m] * margin));
                    let _ = th;
                    match first {
                        Some(r) if r < *on => early += 1,
                        Some(r) => delays.push((r - on) as f64 * ms),
                        None => {}
                    }
                }
                delays.sort_by(f64::total_cmp);
                let q = |p: f64| {
                    if delays.is_empty() {
                        f64::NAN
                    } else {
                        delays[((delays.len() - 1) as f64 * p).round() as usize]
                    }
                };
                println!(
                    "  margin {margin}: {kind:?} detected {}/{of}, median {:.1} ms, p90 {:.1} ms, before onset {early}",
                    delays.len(),
                    q(0.5),
                    q(0.9)
                );
            }
        }
    }
    // The sliding window of DEFAULT and the stall residual together: the first of either.
    let w100 = WINDOWS.iter().position(|&w| w == 100).unwrap();
    let st = WINDOWS.len();
    for margin in [1.25, 1.5] {
        for stall_margin in [1.25, 1.5] {
            let mut delays = Vec::new();
            let mut early = 0;
            let mut of = 0;
            for (k, on, _, gs) in &events {
                if *k != RunKind::Encoder {
                    continue;
                }
                of += 1;
                let over = |r: usize| {
                    (0..5).any(|m| {
                        gs[w100][r][m].abs() > peaks[w100][m] * margin
                            || gs[st][r][m].abs() > peaks[st][m] * stall_margin
                    })
                };
                match (0..gs[w100].len()).find(|&r| over(r)) {
                    Some(r) if r < *on => early += 1,
                    Some(r) => delays.push((r - on) as f64 * ms),
                    None => {}
                }
            }
            delays.sort_by(f64::total_cmp);
            println!(
                "W = 100 at {margin} or stall at {stall_margin}: Encoder detected {}/{of}, before onset {early}, delays {:?}",
                delays.len(),
                delays
            );
        }
    }
}
