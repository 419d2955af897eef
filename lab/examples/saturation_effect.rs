//! Diagnostic: what an amplifier saturation does to an insertion, and whether a model sees it.
//! For each run (a random insert task, the same plant seed with and without the fault) and each
//! saturation level, it prints how often the controller's commanded voltage on the faulty motor
//! exceeded the reduced limit after the onset (the only ticks where the fault changes anything),
//! how far the true needle tip moved away from the fault-free twin, and the highest smoothed NLL
//! after the onset against the model's calibrated threshold.
//!
//! `cargo run --release -p sabir-lab --example saturation_effect -- MODEL.dbn [RUNS]`

use controller::Task;
use models::file;
use models::smoothing::Smoother;
use sabir_lab::events::{AFTER_ONSET, IDLE_AFTER, IDLE_BEFORE};
use sabir_lab::sabir::{sabir_schema, state_row};
use sabir_lab::simulation::{PlantFault, Scenario, random_insert_task, run_scenario};
use sabir_protocol::FaultKind;
use sabir_protocol::schema::{HARDWARE_LEN, STATE_LEN, SW_INTERMEDIATE, intermediate};
use sim_plant::rng::Rng;

/// Saturation levels, as fractions of the voltage limit.
const LEVELS: [f64; 6] = [0.2, 0.1, 0.05, 0.02, 0.01, 0.005];

/// One run's rows and true tip positions.
struct Run {
    rows: Vec<[f64; STATE_LEN]>,
    tips: Vec<[f64; 3]>,
}

fn simulate(config: &sabir_config::SabirConfig, scenario: &Scenario) -> Run {
    let mut run = Run {
        rows: Vec::new(),
        tips: Vec::new(),
    };
    let mut row = [0.0; STATE_LEN];
    run_scenario(config, scenario, |rec| {
        state_row(rec, &mut row);
        run.rows.push(row);
        let tip = rec.truth.needle.tip;
        run.tips.push([tip.x, tip.y, tip.z]);
    })
    .expect("the scenario runs");
    run
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: saturation_effect MODEL.dbn [RUNS]");
    let runs: u64 = args
        .next()
        .map_or(6, |s| s.parse().expect("RUNS is a number"));
    let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
    let threshold = model.calibration.as_ref().map_or(f64::NAN, |c| c.threshold);
    let config = sabir_config::load_or_default(None).unwrap().config;
    let limit = config.plant.drive.voltage_limit;
    let voltage = HARDWARE_LEN + SW_INTERMEDIATE + intermediate::VOLTAGE;
    let lag = model.lag();
    let mut per_var = vec![0.0; model.width()];
    println!(
        "model {} (calibrated threshold {threshold:.1} nats), voltage limit {limit} V",
        model.kind.name()
    );
    println!("run motor level  clipped-ticks  max|V| before  tip-deviation-mm  max-smoothed-NLL");
    for seed in 0..runs {
        let mut rng = Rng::new(1000 + seed, 0x5A7);
        let task = Task::Insert(random_insert_task(&config, &mut rng));
        let motor = (seed % 5) as u32;
        let onset = IDLE_BEFORE + 1000 + (rng.uniform() * 8000.0) as u64;
        let base = Scenario {
            task,
            plant_faults: vec![],
            sweep: None,
            seed: rng.next_u64(),
            max_ticks: onset + AFTER_ONSET,
            stop_after: None,
            idle_before: IDLE_BEFORE,
            idle_after: IDLE_AFTER,
        };
        let twin = simulate(&config, &base);
        let onset_row = onset as usize;
        let before = twin.rows[..onset_row.min(twin.rows.len())]
            .iter()
            .map(|r| r[voltage + motor as usize].abs())
            .fold(0.0, f64::max);
        for level in LEVELS {
            let mut scenario = base.clone();
            scenario.plant_faults.push(PlantFault::new(
                FaultKind::TorqueSaturation,
                motor,
                0,
                level,
                onset,
                0,
            ));
            let faulty = simulate(&config, &scenario);
            let clipped = faulty.rows[onset_row.min(faulty.rows.len())..]
                .iter()
                .filter(|r| r[voltage + motor as usize].abs() > level * limit)
                .count();
            let deviation = faulty
                .tips
                .iter()
                .zip(&twin.tips)
                .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
                .fold(0.0, f64::max);
            let mut smoother = Smoother::new(50);
            let mut max_nll = f64::NEG_INFINITY;
            for r in lag..faulty.rows.len() {
                let s = smoother.push(model.score(
                    &faulty.rows[r - lag],
                    &faulty.rows[r],
                    &mut per_var,
                ));
                if r >= onset_row && smoother.is_warm() {
                    max_nll = max_nll.max(s);
                }
            }
            println!(
                "{seed:>3} {motor:>5} {:>4.1}%  {clipped:>6}/{:<6}  {before:>8.2} V  {deviation:>12.3}  {max_nll:>10.1}{}",
                level * 100.0,
                faulty.rows.len().saturating_sub(onset_row),
                if max_nll > threshold { "  ALARM" } else { "" }
            );
        }
    }
}
