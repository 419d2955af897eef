//! Diagnostic: what late motor commands (a descheduled controller: the plant holds the previous
//! command) do to detection on normal runs, with the state as the controller commanded it and
//! with the voltage the plant actually applied; and what they do to the model's drive checks (a
//! held command breaks the current-against-voltage relation for the ticks it is held).
//!
//! `cargo run --release -p sabir-lab --example late_commands -- MODEL.dbn [RUNS]`

use controller::Task;
use models::file;
use models::relation_check::RelationCheckState;
use models::smoothing::Smoother;
use sabir_lab::events::{IDLE_AFTER, IDLE_BEFORE};
use sabir_lab::late_commands::LateCommands;
use sabir_lab::sabir::{sabir_schema, state_row};
use sabir_lab::simulation::{Scenario, random_insert_task, run_scenario_with_late_commands};
use sabir_protocol::schema::{HARDWARE_LEN, STATE_LEN, SW_INTERMEDIATE, intermediate};
use sim_plant::rng::Rng;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().expect("usage: late_commands MODEL.dbn [RUNS]");
    let runs: u64 = args
        .next()
        .map_or(10, |s| s.parse().expect("RUNS is a number"));
    let model = file::load(path.as_ref(), Some(&sabir_schema())).expect("a model file");
    let threshold = model.calibration.as_ref().map_or(f64::NAN, |c| c.threshold);
    let config = sabir_config::load_or_default(None).unwrap().config;
    let voltage = HARDWARE_LEN + SW_INTERMEDIATE + intermediate::VOLTAGE;
    let lag = model.lag();
    let mut per_var = vec![0.0; model.width()];
    println!(
        "model {} lag {lag}, threshold {threshold:.2}",
        model.kind.name()
    );
    let patterns = [(0.0, 1), (5.0, 3), (10.0, 3), (10.0, 10), (50.0, 3)];
    for (bursts_per_s, max_burst_ticks) in patterns {
        let mut worst = [f64::NEG_INFINITY; 2];
        let mut flagged = [0; 2];
        let mut late_ticks = 0;
        // Per mode (every state; held commands left out, as the monitor does): worst mean
        // over its threshold, runs crossed.
        let mut drive = [(0.0_f64, 0); 2];
        let mut all_ticks = 0;
        for seed in 0..runs {
            let mut rng = Rng::new(4000 + seed, 0x5A7);
            let scenario = Scenario {
                task: Task::Insert(random_insert_task(&config, &mut rng)),
                plant_faults: vec![],
                sweep: None,
                seed: rng.next_u64(),
                max_ticks: 60_000,
                stop_after: None,
                idle_before: IDLE_BEFORE,
                idle_after: IDLE_AFTER,
            };
            let late = LateCommands {
                bursts_per_s,
                max_burst_ticks,
                seed,
            };
            let mut rows: Vec<[f64; STATE_LEN]> = Vec::new();
            let mut applied: Vec<Option<u64>> = Vec::new();
            let mut row = [0.0; STATE_LEN];
            run_scenario_with_late_commands(&config, &scenario, Some(&late), |rec| {
                state_row(rec, &mut row);
                rows.push(row);
                applied.push(rec.applied_command_tick);
            })
            .expect("the scenario runs");
            all_ticks += rows.len();
            for (mode, (worst, flagged)) in drive.iter_mut().enumerate() {
                let Some(check) = &model.relation_check else {
                    break;
                };
                let mut state = RelationCheckState::new(check);
                let mut crossed = false;
                for (r, row) in rows.iter().enumerate() {
                    let held = applied[r].is_some_and(|a| (a as usize) + 1 < r);
                    crossed |= if mode == 1 && held {
                        state.skip(check, row)
                    } else {
                        state.step(check, row)
                    }
                    .is_some();
                    for (m, c) in state.means().iter().zip(&check.relations) {
                        *worst = worst.max(m.abs() / c.threshold);
                    }
                }
                *flagged += usize::from(crossed);
            }
            for corrected in [false, true] {
                let mut smoother = Smoother::new(50);
                let mut max = f64::NEG_INFINITY;
                for r in lag..rows.len() {
                    let mut prev = rows[r - lag];
                    let held = applied[r].filter(|&a| (a as usize) + 1 < r);
                    if corrected
                        && lag == 1
                        && let Some(a) = held
                    {
                        prev[voltage..voltage + 5]
                            .copy_from_slice(&rows[a as usize][voltage..voltage + 5]);
                    }
                    if !corrected && held.is_some() {
                        late_ticks += 1;
                    }
                    let s = smoother.push(model.score(&prev, &rows[r], &mut per_var));
                    if smoother.is_warm() {
                        max = max.max(s);
                    }
                }
                let i = corrected as usize;
                worst[i] = worst[i].max(max);
                flagged[i] += (max >= threshold) as usize;
            }
        }
        println!(
            "{bursts_per_s:>5} bursts/s up to {max_burst_ticks:>2} ticks: {:.3} % late; \
             as commanded: worst {:+.2} nats vs threshold, {}/{runs} runs flagged; \
             as applied: worst {:+.2}, {}/{runs} flagged; \
             drive checks: worst {:.2} × threshold, {}/{runs} runs crossed; \
             held commands left out: worst {:.2}, {}/{runs} crossed",
            100.0 * late_ticks as f64 / all_ticks as f64,
            worst[0] - threshold,
            flagged[0],
            worst[1] - threshold,
            flagged[1],
            drive[0].0,
            drive[0].1,
            drive[1].0,
            drive[1].1
        );
    }
}
