//! Plant speed: cost per tick and multiple of real time, in free space and with the needle in
//! tissue (both blocks punctured, inserting slowly), in one process on one core.
//!
//! Run with `cargo bench -p sim-plant --bench plant`. Prints the median of 11 repeats.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use sim_plant::Plant;
use sim_plant::kinematics::Joints;

const TICKS: usize = 20_000;
const REPEATS: usize = 11;

/// Joint references for `TICKS` ticks of a straight insertion from `from` to `to` (mm along x).
fn references(plant: &Plant, from: f64, to: f64) -> Vec<Joints> {
    (0..TICKS)
        .map(|k| {
            let x = from + (to - from) * k as f64 / TICKS as f64;
            plant
                .kinematics()
                .inverse(&common::straight_at(plant, x))
                .unwrap()
        })
        .collect()
}

fn measure(name: &str, start: &Plant, refs: &[Joints]) -> f64 {
    let mut per_tick = Vec::with_capacity(REPEATS);
    for _ in 0..REPEATS {
        let mut plant = start.clone();
        let t0 = Instant::now();
        for q in refs {
            let cmd = common::servo(&plant, q);
            plant.step(black_box(&cmd));
        }
        black_box(plant.reading());
        per_tick.push(t0.elapsed().as_nanos() as f64 / refs.len() as f64);
    }
    per_tick.sort_by(f64::total_cmp);
    let median = per_tick[REPEATS / 2];
    println!(
        "{name:<40} median {median:>8.0} ns/tick  (min {:>6.0}, max {:>6.0})  {:>7.1}x real time",
        per_tick[0],
        per_tick[REPEATS - 1],
        500_000.0 / median
    );
    median
}

fn main() {
    let free = common::plant();
    let free_refs = references(&free, 80.0, 85.0);
    measure("free space (1 exact step per tick)", &free, &free_refs);

    let mut inserted = common::plant();
    let target = common::straight_at(&inserted, 110.0);
    common::move_to(&mut inserted, &target, 10.0, 200, |_| {});
    assert_eq!(
        inserted.tissue().punctures(),
        [1, 1],
        "needle in both blocks"
    );
    let refs = references(&inserted, 110.0, 112.0);
    let substeps = inserted.config().substeps;
    let cost = measure(
        &format!("needle in tissue ({substeps} sub-steps per tick)"),
        &inserted,
        &refs,
    );
    let target_x = 100.0;
    println!(
        "target: >= {target_x}x real time with the needle in tissue: {}",
        if 500_000.0 / cost >= target_x {
            "met"
        } else {
            "NOT met"
        }
    );
}
