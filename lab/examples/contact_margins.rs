//! The margins the monitor's contact check (`monitor/src/contact_check.rs`) rests on, from the
//! simulator: on normal runs, the largest depth estimate before the insert phase and the tip's
//! largest distance from the planned insertion line while a depth estimate is above 0.05 mm; on
//! staged sweeps, the phase the graze happens in.
//!
//! `cargo run --release -p sabir-lab --example contact_margins -- [--normal N] [--sweeps K] [--seed S]`

use std::sync::Mutex;

use sabir_lab::batch::simulate_runs;
use sabir_lab::events::{RunKind, specs};
use sabir_lab::sabir::sabir_schema;
use sabir_protocol::MotionKind;

fn main() {
    let (mut normal, mut sweeps, mut seed) = (400usize, 20usize, 2027u64);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let value = args
            .next()
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or_else(|| panic!("{a} needs a number"));
        match a.as_str() {
            "--normal" => normal = value as usize,
            "--sweeps" => sweeps = value as usize,
            "--seed" => seed = value,
            other => panic!("unknown argument {other}"),
        }
    }
    let config = sabir_config::load_or_default(None)
        .expect("defaults")
        .config;
    let schema = sabir_schema();
    let at = |name: &str| {
        schema
            .variables
            .iter()
            .position(|v| v.name == name)
            .unwrap_or_else(|| panic!("{name} in the schema"))
    };
    let (phase, force, geometry) = (
        at("phase"),
        at("depth_from_force"),
        at("depth_from_geometry"),
    );
    let (insertion, tip) = (at("insertion_x"), at("tip_x"));
    // The tip's distance from the line through the insertion point along its unit axis.
    let off_line = |row: &[f64]| {
        let d = [row[insertion + 3], row[insertion + 4], row[insertion + 5]];
        let v: [f64; 3] = std::array::from_fn(|k| row[tip + k] - row[insertion + k]);
        let along: f64 = (0..3).map(|k| v[k] * d[k]).sum();
        (0..3)
            .map(|k| (v[k] - along * d[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let before_insertion = |row: &[f64]| {
        [MotionKind::Ready, MotionKind::Align, MotionKind::Approach]
            .iter()
            .any(|&k| row[phase] == f64::from(k as u32))
    };
    let all = specs(normal, &[(RunKind::Sweep, sweeps)], seed);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    // (largest depth before insertion, largest distance off the line in the tissue)
    let normal_margins = Mutex::new((0.0f64, 0.0f64));
    let graze_phases = Mutex::new((0usize, 0usize));
    simulate_runs(&config, &all, threads, "runs", |_, run| {
        let t = &run.trajectory;
        let depth = |r: usize| t.row(r)[force].max(t.row(r)[geometry]);
        if run.spec.kind == RunKind::Normal {
            let (mut before, mut off) = (0.0f64, 0.0f64);
            for r in 0..t.len() {
                if before_insertion(t.row(r)) {
                    before = before.max(depth(r));
                }
                if depth(r) > 0.05 {
                    off = off.max(off_line(t.row(r)));
                }
            }
            let mut m = normal_margins.lock().expect("no poison");
            *m = (m.0.max(before), m.1.max(off));
        } else if let Some(onset) = run.onset {
            let mut g = graze_phases.lock().expect("no poison");
            if before_insertion(t.row(onset)) {
                g.0 += 1;
            } else {
                g.1 += 1;
            }
        }
    })
    .expect("the runs simulate");
    let (before, off) = normal_margins.into_inner().expect("no poison");
    let (approach, later) = graze_phases.into_inner().expect("no poison");
    println!("{normal} normal runs, {sweeps} sweeps (seed {seed})");
    println!("normal runs: largest depth estimate before the insert phase {before:.4} mm");
    println!(
        "normal runs: largest distance of the tip from the insertion line in the tissue {off:.4} mm"
    );
    println!("sweeps: grazes before the insert phase {approach}, after it began {later}");
}
