//! The training envelope, measured: the task parameters' ranges from normal training runs (the
//! rows where a task runs, as `models train` takes them), then how many fresh normal runs and
//! how many out-of-workspace runs fall outside it, and when (rows after the event's onset: the
//! illegal target's first plan).
//!
//! `cargo run --release -p sabir-lab --example envelope -- [TRAIN_RUNS] [FRESH_RUNS] [OOW_RUNS]`

use models::envelope::EnvelopeBuilder;
use sabir_lab::batch::simulate_all;
use sabir_lab::events::{LabeledRun, RunKind, specs};
use sabir_lab::sabir::sabir_schema;
use sabir_lab::train_sources::envelope_variables;
use sabir_protocol::schema::{HARDWARE_LEN, SW_ACTION};

fn first_outside(e: &models::envelope::Envelope, run: &LabeledRun) -> Option<(usize, u16)> {
    (0..run.trajectory.len()).find_map(|r| e.check(run.trajectory.row(r)).map(|v| (r, v.variable)))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut next = |default: usize| {
        args.next()
            .map_or(default, |s| s.parse().expect("counts are numbers"))
    };
    let (train, fresh, oow) = (next(200), next(200), next(20));
    let config = sabir_config::load_or_default(None)
        .expect("the default configuration")
        .config;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let schema = sabir_schema();
    let training = simulate_all(&config, &specs(train, &[], 1), threads, "training runs")
        .expect("the runs simulate");
    let mut builder =
        EnvelopeBuilder::of_variables(&envelope_variables(), Some(HARDWARE_LEN + SW_ACTION));
    for run in &training {
        builder.add_trajectory(&run.trajectory);
    }
    let envelope = builder.finish().expect("task rows");
    println!(
        "envelope of {} task parameters from {train} normal runs ({} task rows):",
        envelope.variables.len(),
        envelope.rows
    );
    for (k, &v) in envelope.variables.iter().enumerate() {
        let (lo, hi) = envelope.allowed(k);
        println!(
            "  {:<16} [{:>10.4}, {:>10.4}] allowed [{:>10.4}, {:>10.4}] {}",
            schema.variables[v as usize].name,
            envelope.low[k],
            envelope.high[k],
            lo,
            hi,
            schema.variables[v as usize].unit
        );
    }
    let test = simulate_all(
        &config,
        &specs(fresh, &[(RunKind::Oow, oow)], 2026),
        threads,
        "test runs",
    )
    .expect("the runs simulate");
    let name = |v: u16| schema.variables[v as usize].name.clone();
    let normal: Vec<&LabeledRun> = test
        .iter()
        .filter(|r| r.spec.kind == RunKind::Normal)
        .collect();
    let flagged: Vec<String> = normal
        .iter()
        .filter_map(|r| first_outside(&envelope, r).map(|(_, v)| name(v)))
        .collect();
    println!(
        "\nfresh normal runs outside the envelope: {}/{} {:?}",
        flagged.len(),
        normal.len(),
        flagged
    );
    let mut at_onset = 0;
    let mut lines = Vec::new();
    let oows: Vec<&LabeledRun> = test
        .iter()
        .filter(|r| r.spec.kind == RunKind::Oow)
        .collect();
    for run in &oows {
        match (first_outside(&envelope, run), run.onset) {
            (Some((row, v)), Some(onset)) => {
                at_onset += usize::from(row <= onset);
                lines.push(format!(
                    "{} at onset{:+} rows",
                    name(v),
                    row as i64 - onset as i64
                ));
            }
            (None, _) => lines.push("not flagged".into()),
            (Some((row, v)), None) => lines.push(format!("{} at row {row}, no onset", name(v))),
        }
    }
    println!(
        "out-of-workspace runs flagged at their onset (the illegal target's first plan): {at_onset}/{}",
        oows.len()
    );
    for l in lines {
        println!("  {l}");
    }
}
