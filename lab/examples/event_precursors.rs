//! Diagnostic: how early could any predictor know an event is coming? Each event run is compared
//! with its fault-free twin (the same seed, so the same task, plant noise and controller): the
//! first row at which any state variable differs is the earliest moment the event leaves a trace
//! in what the monitor sees. Before it, the two runs are bit-identical, so no score computed from
//! the state can tell them apart: a prediction ROC over points earlier than that is at chance
//! by construction.
//!
//! `cargo run --release -p sabir-lab --example event_precursors -- [RUNS_PER_KIND]`

use sabir_lab::events::{RunKind, RunSpec, simulate_run};
use sabir_lab::sabir::sabir_schema;

fn main() {
    let runs: u64 = std::env::args()
        .nth(1)
        .map_or(5, |s| s.parse().expect("RUNS_PER_KIND is a number"));
    let config = sabir_config::load_or_default(None).unwrap().config;
    let names: Vec<String> = sabir_schema()
        .variables
        .into_iter()
        .map(|v| v.name)
        .collect();
    println!("kind      seed  onset-row  first-differing-row  rows-ahead-of-onset  first-variable");
    for kind in [
        RunKind::Sweep,
        RunKind::Encoder,
        RunKind::Slip,
        RunKind::Noise,
    ] {
        for seed in 0..runs {
            let seed = 9000 + seed;
            let event = simulate_run(&config, RunSpec { kind, seed }).expect("the event run");
            let twin = simulate_run(
                &config,
                RunSpec {
                    kind: RunKind::Normal,
                    seed,
                },
            )
            .expect("the twin run");
            let (a, b) = (&event.trajectory, &twin.trajectory);
            let first = (0..a.len().min(b.len())).find_map(|r| {
                let (x, y) = (a.row(r), b.row(r));
                (0..x.len())
                    .find(|&i| x[i].to_bits() != y[i].to_bits())
                    .map(|i| (r, i))
            });
            let onset = event.onset.map_or("-".into(), |o| o.to_string());
            match first {
                Some((row, var)) => println!(
                    "{:<8} {seed:>5}  {onset:>9}  {row:>19}  {:>19}  {}",
                    kind.name(),
                    event
                        .onset
                        .map_or("-".into(), |o| (o as i64 - row as i64).to_string()),
                    names[var]
                ),
                None => println!(
                    "{:<8} {seed:>5}  {onset:>9}  {:>19}  {:>19}  -",
                    kind.name(),
                    "never",
                    "-"
                ),
            }
        }
    }
}
