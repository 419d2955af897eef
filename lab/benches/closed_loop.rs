//! Closed-loop speed: plant and controller in one process (the in-process robot proxy), as a
//! multiple of real time, over whole insert tasks and over the part with the needle in tissue.
//!
//! Run with `cargo bench -p controller --bench closed_loop`. Prints the median of 7 repeats.

use std::time::Instant;

use controller::Task;
use sabir_lab::simulation::{Scenario, random_insert_task, run_scenario};
use sabir_protocol::MotionKind;
use sabir_protocol::schema;
use sim_plant::rng::Rng;

const REPEATS: usize = 7;

fn main() {
    let config = sabir_config::load_or_default(None).unwrap().config;
    let mut rng = Rng::new(11, 0);
    let task = random_insert_task(&config, &mut rng);
    let scenario = Scenario {
        task: Task::Insert(task),
        plant_faults: vec![],
        sweep: None,
        seed: 5,
        max_ticks: 100_000,
        stop_after: None,
        idle_before: 0,
        idle_after: 0,
    };
    let mut whole = Vec::new();
    let mut in_tissue = Vec::new();
    for _ in 0..REPEATS {
        let mut ticks_in_tissue = 0u64;
        let mut tissue_ns = 0u128;
        let mut last = Instant::now();
        let t0 = Instant::now();
        let outcome = run_scenario(&config, &scenario, |rec| {
            let now = Instant::now();
            let inserted = rec.truth.wrench.inserted[0] > 0.0
                && (rec.software[schema::SW_PHASE] as u32) >= MotionKind::Insert as u32;
            if inserted {
                ticks_in_tissue += 1;
                tissue_ns += (now - last).as_nanos();
            }
            last = now;
        })
        .unwrap();
        let ns = t0.elapsed().as_nanos() as f64 / outcome.ticks as f64;
        whole.push(ns);
        in_tissue.push(tissue_ns as f64 / ticks_in_tissue.max(1) as f64);
    }
    whole.sort_by(f64::total_cmp);
    in_tissue.sort_by(f64::total_cmp);
    let (w, t) = (whole[REPEATS / 2], in_tissue[REPEATS / 2]);
    println!(
        "closed loop, whole insert task       median {w:>7.0} ns/tick  {:>6.1}x real time",
        500_000.0 / w
    );
    println!(
        "closed loop, needle in tissue        median {t:>7.0} ns/tick  {:>6.1}x real time",
        500_000.0 / t
    );
    println!(
        "target: >= 50x real time with the needle in tissue: {}",
        if 500_000.0 / t >= 50.0 {
            "met"
        } else {
            "NOT met"
        }
    );
}
