//! The scorer's compute per tick, hot, for model files side by side: one simulated normal run
//! scored `REPEATS` times through `monitor::scorer::Scorer` (what `monitor run` uses), the time
//! per tick of each pass; median and best pass. What a statistic added to the detection costs,
//! without the real-time bench's scheduling noise.
//!
//! `cargo run --release -p sabir-lab --example scorer_cost -- MODEL.dbn...`

use std::time::Instant;

use models::file;
use monitor::scorer::Scorer;
use sabir_lab::events::{self, RunKind};
use sabir_lab::sabir::sabir_schema;

const REPEATS: usize = 15;

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).collect();
    assert!(!paths.is_empty(), "usage: scorer_cost MODEL.dbn...");
    let config = sabir_config::load_or_default(None).unwrap().config;
    let spec = events::specs(1, &[], 77)[0];
    assert_eq!(spec.kind, RunKind::Normal);
    let run = events::simulate_run(&config, spec).unwrap();
    let ticks = run.trajectory.len();
    for path in &paths {
        let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
        let mut per_tick_ns = Vec::with_capacity(REPEATS);
        let mut alarms = 0;
        for _ in 0..REPEATS {
            let mut s = Scorer::new(model.clone(), &config.monitor, config.clock.period_ns, 1)
                .expect("the model arms");
            let t0 = Instant::now();
            for r in 0..ticks {
                let out = s.process(run.first_tick + r as u64, run.trajectory.row(r));
                alarms += out.alarms.iter().flatten().count();
            }
            per_tick_ns.push(t0.elapsed().as_nanos() as f64 / ticks as f64);
        }
        per_tick_ns.sort_by(f64::total_cmp);
        println!(
            "{path}: {ticks} ticks × {REPEATS}; per tick median {:.0} ns, best {:.0} ns; rate checks {}, drive checks {}; alarms {alarms}",
            per_tick_ns[REPEATS / 2],
            per_tick_ns[0],
            if model.rate_check.is_some() {
                "on"
            } else {
                "none"
            },
            if model.relation_check.is_some() {
                "on"
            } else {
                "none"
            }
        );
    }
}
