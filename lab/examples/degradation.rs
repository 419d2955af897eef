//! Degradations no fault injection covers: one parameter of one joint off by 30 % from the
//! start of a run (`[plant.joints.<joint>]`, the controller still modelling the common drive),
//! one normal insert task per run, through the monitor's own scorer at the model's deployable
//! thresholds: is it detected within the task, how soon, and is that joint named?
//!
//! `cargo run --release -p sabir-lab --example degradation -- MODEL.dbn [RUNS_PER_CASE] [SEED]`

use std::sync::Mutex;

use models::file;
use monitor::scorer::Scorer;
use sabir_config::{DriveParams, JOINT_KEYS, SabirConfig};
use sabir_lab::batch::simulate_runs;
use sabir_lab::events::specs;
use sabir_lab::sabir::sabir_schema;
use sabir_protocol::{AlarmKind, AlarmState, Cause};

/// A degradation: its name and how it changes a drive.
type Change = (&'static str, fn(&mut DriveParams));

const CHANGES: [Change; 5] = [
    ("torque constant -30 %", |d| d.torque_constant *= 0.7),
    ("resistance +30 %", |d| d.resistance *= 1.3),
    ("tendon stiffness -30 %", |d| d.tendon_stiffness *= 0.7),
    ("tendon damping +30 %", |d| d.tendon_damping *= 1.3),
    ("link damping (friction) +30 %", |d| d.link_damping *= 1.3),
];

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: degradation MODEL.dbn [RUNS_PER_CASE] [SEED]");
    let runs: usize = args.next().map_or(4, |s| s.parse().expect("a number"));
    let seed: u64 = args.next().map_or(31, |s| s.parse().expect("a number"));
    let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
    let base = sabir_config::load_or_default(None)
        .expect("defaults")
        .config;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let period_ms = base.clock.period_ns as f64 * 1e-6;
    println!(
        "model {} ({path}) at its deployable thresholds{}; {runs} insert tasks per joint and change (seed {seed})\n",
        model.kind.name(),
        if model.group_cusum.is_some() {
            " (smoothed NLL and per-group CUSUMs)"
        } else {
            " (smoothed NLL alone)"
        }
    );
    println!(
        "| change | joint | detected | first alarm, s into the run (median) | that joint named |"
    );
    println!("|---|---|---|---|---|");
    let (mut all_detected, mut all_named, mut all_runs) = (0, 0, 0);
    for (name, change) in CHANGES {
        for (j, joint) in JOINT_KEYS.iter().enumerate() {
            let mut config: SabirConfig = base.clone();
            change(&mut config.plant.joints[j].drive);
            let results: Mutex<Vec<Option<(usize, Cause)>>> = Mutex::new(Vec::new());
            simulate_runs(&config, &specs(runs, &[], seed), threads, "", |_, run| {
                let mut scorer =
                    Scorer::new(model.clone(), &config.monitor, config.clock.period_ns, 1)
                        .expect("the model arms");
                let mut first = None;
                for r in 0..run.trajectory.len() {
                    let out = scorer.process(run.first_tick + r as u64, run.trajectory.row(r));
                    if let Some(a) = out.alarms[0]
                        && a.kind == AlarmKind::Detection
                        && a.state == AlarmState::Raised
                    {
                        first = Some((r, a.cause));
                        break;
                    }
                }
                results.lock().expect("no poison").push(first);
            })
            .expect("the runs simulate");
            let results = results.into_inner().expect("no poison");
            let detected: Vec<(usize, Cause)> = results.iter().flatten().copied().collect();
            let named = detected
                .iter()
                .filter(|(_, c)| Some(*c) == Cause::motor(j))
                .count();
            let mut at: Vec<f64> = detected
                .iter()
                .map(|(r, _)| *r as f64 * period_ms * 1e-3)
                .collect();
            at.sort_by(f64::total_cmp);
            let median = at.get(at.len() / 2).copied().unwrap_or(f64::NAN);
            println!(
                "| {name} | {joint} | {} / {runs} | {median:.2} | {named} / {} |",
                detected.len(),
                detected.len()
            );
            all_detected += detected.len();
            all_named += named;
            all_runs += runs;
        }
    }
    println!(
        "\nall: {all_detected} of {all_runs} runs detected, the degraded joint named in {all_named} of them"
    );
}
