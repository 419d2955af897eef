//! Diagnostic: how far a model's k-step mean rollout drifts from what the simulator actually
//! did, per variable, from states along normal runs. Prints the tip position error at a few
//! horizons and the variables whose rollout error (in units of their spread in the data) is
//! largest at the longest horizon: where the composed one-step map is unstable.
//!
//! `cargo run --release -p sabir-lab --example rollout_drift -- MODEL.dbn [RUNS]`

use models::file;
use sabir_lab::sabir::{sabir_schema, simulate_normal};
use sabir_protocol::schema::{HARDWARE_LEN, SW_TIP_POSE};

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().expect("usage: rollout_drift MODEL.dbn [RUNS]");
    let runs: usize = args
        .next()
        .map_or(4, |s| s.parse().expect("RUNS is a number"));
    let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
    let config = sabir_config::load_or_default(None).unwrap().config;
    let data = simulate_normal(&config, runs, 777, 2, "").unwrap();
    let w = model.width();
    let lag = model.lag();
    let horizons = [10usize, 100, 1000, 2000];
    let report: usize = std::env::var("DRIFT_AT").map_or(2000, |s| s.parse().expect("DRIFT_AT"));
    let steps = horizons[horizons.len() - 1] / lag;
    let mut scratch = vec![0.0; w];
    let mut out = vec![0.0; steps * w];
    // Spread of each variable in the data, for scaling errors.
    let mut spread = vec![0.0f64; w];
    let mut mean = vec![0.0f64; w];
    let mut n = 0.0;
    for t in &data.trajectories {
        for r in 0..t.len() {
            n += 1.0;
            for i in 0..w {
                mean[i] += t.row(r)[i];
            }
        }
    }
    mean.iter_mut().for_each(|m| *m /= n);
    for t in &data.trajectories {
        for r in 0..t.len() {
            for i in 0..w {
                spread[i] += (t.row(r)[i] - mean[i]).powi(2) / n;
            }
        }
    }
    spread.iter_mut().for_each(|s| *s = s.sqrt().max(1e-12));
    let tip = HARDWARE_LEN + SW_TIP_POSE;
    let mut tip_err = vec![Vec::new(); horizons.len()];
    let mut var_err = vec![0.0f64; w];
    let mut starts = 0;
    for t in &data.trajectories {
        for start in (400..t.len().saturating_sub(horizons[3] + 1)).step_by(1000) {
            model.rollout(t.row(start), steps, &mut scratch, &mut out);
            for (h, &k) in horizons.iter().enumerate() {
                let j = k / lag - 1;
                let truth = t.row(start + k);
                let e: f64 = (0..3)
                    .map(|a| (out[j * w + tip + a] - truth[tip + a]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                tip_err[h].push(if e.is_finite() { e } else { f64::INFINITY });
            }
            let j = report / lag - 1;
            let truth = t.row(start + report);
            for i in 0..w {
                let e = ((out[j * w + i] - truth[i]) / spread[i]).abs();
                var_err[i] += if e.is_finite() { e } else { 1e300 };
            }
            starts += 1;
        }
    }
    println!(
        "model {} (lag {lag}), {starts} rollouts from {runs} normal runs",
        model.kind.name()
    );
    for (h, &k) in horizons.iter().enumerate() {
        let mut e = tip_err[h].clone();
        e.sort_by(f64::total_cmp);
        println!(
            "  k = {k:>4}: tip position error median {:.3e} mm, 90th percentile {:.3e} mm",
            e[e.len() / 2],
            e[e.len() * 9 / 10]
        );
    }
    let mut worst: Vec<(f64, &str)> = var_err
        .iter()
        .zip(&model.schema.variables)
        .map(|(e, v)| (e / starts as f64, v.name.as_str()))
        .collect();
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!("  largest mean |error| / spread at k = {report} (DRIFT_AT):");
    for (e, name) in worst.iter().take(10) {
        println!("    {name:<28} {e:.3e}");
    }
}
