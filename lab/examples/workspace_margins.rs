//! The margins a kinematic check of the monitor would rest on, from the simulator: on normal
//! runs, whether the controller's inverse kinematics ever fails and how close its joint
//! targets and the encoders come to the joint limits; on out-of-workspace targets (an
//! unreachable entry point, the delegator's check removed), when each of those first happens
//! after the plan (the event's onset).
//!
//! `cargo run --release -p sabir-lab --example workspace_margins -- [--normal N] [--events K] [--seed S]`

use std::sync::Mutex;

use sabir_lab::batch::simulate_runs;
use sabir_lab::events::{RunKind, specs};
use sabir_lab::sabir::sabir_schema;

fn main() {
    let (mut normal, mut events, mut seed) = (400usize, 20usize, 2027u64);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let value = args
            .next()
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or_else(|| panic!("{a} needs a number"));
        match a.as_str() {
            "--normal" => normal = value as usize,
            "--events" => events = value as usize,
            "--seed" => seed = value,
            other => panic!("unknown argument {other}"),
        }
    }
    let config = sabir_config::load_or_default(None)
        .expect("defaults")
        .config;
    let g = &config.plant.geometry;
    let schema = sabir_schema();
    let at = |name: &str| {
        schema
            .variables
            .iter()
            .position(|v| v.name == name)
            .unwrap_or_else(|| panic!("{name} in the schema"))
    };
    let (ik_failed, target) = (at("ik_failed"), at("joint_target_front1"));
    // How far inside its limits joint value `q` of joint `j` is, rad (negative: beyond).
    let margin = |j: usize, q: f64| (q - g.joint_min[j]).min(g.joint_max[j] - q);
    let row_margins = |row: &[f64]| {
        let targets = (0..5)
            .map(|j| margin(j, row[target + j]))
            .fold(f64::INFINITY, f64::min);
        let encoders = (0..5)
            .map(|j| margin(j, row[j]))
            .fold(f64::INFINITY, f64::min);
        (targets, encoders)
    };
    let all = specs(normal, &[(RunKind::Oow, events)], seed);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    // Normal runs: IK failures, least target margin, least encoder margin (rad).
    let normal_figures = Mutex::new((0usize, f64::INFINITY, f64::INFINITY));
    // Events: rows after the onset of the first IK failure, of a target beyond a limit.
    let event_rows: Mutex<Vec<(Option<usize>, Option<usize>)>> = Mutex::new(Vec::new());
    simulate_runs(&config, &all, threads, "runs", |_, run| {
        let t = &run.trajectory;
        if run.spec.kind == RunKind::Normal {
            let mut failed = false;
            let (mut tm, mut em) = (f64::INFINITY, f64::INFINITY);
            for r in 0..t.len() {
                failed |= t.row(r)[ik_failed] != 0.0;
                let (a, b) = row_margins(t.row(r));
                tm = tm.min(a);
                em = em.min(b);
            }
            let mut n = normal_figures.lock().expect("no poison");
            n.0 += usize::from(failed);
            n.1 = n.1.min(tm);
            n.2 = n.2.min(em);
        } else if let Some(on) = run.onset {
            let first_ik = (on..t.len()).find(|&r| t.row(r)[ik_failed] != 0.0);
            let first_beyond = (on..t.len()).find(|&r| row_margins(t.row(r)).0 < 0.0);
            event_rows
                .lock()
                .expect("no poison")
                .push((first_ik.map(|r| r - on), first_beyond.map(|r| r - on)));
        }
    })
    .expect("the runs simulate");
    let (failed, tm, em) = normal_figures.into_inner().expect("no poison");
    let ms = config.clock.period_ns as f64 * 1e-6;
    println!(
        "{normal} normal runs (seed {seed}): inverse kinematics failed in {failed}; least joint-target margin to a limit {:.2} deg, least encoder margin {:.2} deg",
        tm.to_degrees(),
        em.to_degrees()
    );
    let mut rows = event_rows.into_inner().expect("no poison");
    rows.sort_by_key(|r| r.0.or(r.1));
    let show = |r: Option<usize>| r.map_or("never".to_owned(), |r| format!("{:.1}", r as f64 * ms));
    println!(
        "{} out-of-workspace targets: ms after the plan to the first IK failure / first joint target beyond a limit:",
        rows.len()
    );
    for (ik, beyond) in &rows {
        println!("  {} / {}", show(*ik), show(*beyond));
    }
}
