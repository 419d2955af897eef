//! Diagnostic: why a model's mean rollouts diverge. A lag-1 model's one-step mean is linear in
//! the earlier state within one leaf of each tree, `x' = A x + b`; a rollout composes it, so it
//! diverges when the spectral radius of `A` exceeds 1. At states along a normal run this prints
//! that radius (estimated by power iteration) and the variables that carry the dominant mode: which
//! loop of the learned dynamics amplifies. Intra-slice parents are folded in (a software child's
//! weight on a same-tick hardware variable times that variable's row).
//!
//! `cargo run --release -p sabir-lab --example rollout_spectrum -- MODEL.dbn`

use models::{Cpd, file};
use nalgebra::DMatrix;
use sabir_lab::sabir::{sabir_schema, simulate_normal};

/// The linear map of the one-step mean at `state` (the leaves that `state` selects).
fn one_step_map(model: &models::DbnModel, state: &[f64]) -> DMatrix<f64> {
    let n = model.width();
    let mut a = DMatrix::zeros(n, n);
    let linear_at = |i: usize| match &model.cpds[i] {
        Some(Cpd::Linear(l)) => Some(l.clone()),
        Some(Cpd::Tree(t)) => Some(t.leaf(state).clone()),
        None => None,
    };
    // Earlier-slice rows first (hardware and any variable without later-slice parents).
    for i in 0..n {
        match linear_at(i) {
            None => a[(i, i)] = 1.0,
            Some(l) => {
                for (&p, &w) in l.parents.iter().zip(&l.weights) {
                    if (p as usize) < n {
                        a[(i, p as usize)] += w;
                    }
                }
            }
        }
    }
    // Later-slice parents: substitute that variable's own (earlier-slice) row.
    let rows = a.clone();
    for i in 0..n {
        if let Some(l) = linear_at(i) {
            for (&p, &w) in l.parents.iter().zip(&l.weights) {
                let p = p as usize;
                if p >= n {
                    for j in 0..n {
                        a[(i, j)] += w * rows[(p - n, j)];
                    }
                }
            }
        }
    }
    a
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: rollout_spectrum MODEL.dbn");
    let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
    assert_eq!(model.lag(), 1, "a lag-1 model (HS or HWOnly)");
    let config = sabir_config::load_or_default(None).unwrap().config;
    let data = simulate_normal(&config, 1, 777, 1, "").unwrap();
    let names: Vec<String> = model
        .schema
        .variables
        .iter()
        .map(|v| v.name.clone())
        .collect();
    let t = &data.trajectories[0];
    println!("model {}, states along one normal run", model.kind.name());
    for row in (200..t.len()).step_by(t.len() / 6) {
        let a = one_step_map(&model, t.row(row));
        // Power iteration: the mean log growth per step estimates ln(spectral radius) (the
        // Gelfand limit); the vector it settles on carries the dominant mode (its magnitudes
        // are meaningful even when the mode rotates).
        let n = a.nrows();
        let mut v = nalgebra::DVector::from_fn(n, |i, _| 1.0 + (i as f64 * 0.618).fract());
        v /= v.norm();
        let (mut log_growth, mut steps) = (0.0, 0);
        for k in 0..400 {
            let w = &a * &v;
            let norm = w.norm();
            if !norm.is_finite() || norm == 0.0 {
                break;
            }
            if k >= 100 {
                log_growth += norm.ln();
                steps += 1;
            }
            v = w / norm;
        }
        let radius = (log_growth / steps.max(1) as f64).exp();
        let mut top: Vec<(usize, f64)> = v.iter().map(|x| x.abs()).enumerate().collect();
        top.sort_by(|x, y| y.1.total_cmp(&x.1));
        let carried: Vec<String> = top
            .iter()
            .take(6)
            .map(|(i, m)| format!("{} {m:.2}", names[*i]))
            .collect();
        println!(
            "  row {row:>6}: spectral radius {radius:.4}; dominant mode: {}",
            carried.join(", ")
        );
    }
}
