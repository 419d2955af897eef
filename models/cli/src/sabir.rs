//! SABiR-specific glue: the state schema as a models schema, state vectors from the closed-loop
//! simulation's ticks, and simulated datasets of normal insert tasks.

use std::sync::Mutex;

use controller::Task;
use controller::simulation::{Scenario, TickRecord, random_insert_task, run_batch};
use models::{Dataset, Trajectory};
use sabir_config::SabirConfig;
use sabir_protocol::schema::{HARDWARE_LEN, STATE_LEN};
use sim_plant::rng::Rng;

pub use monitor::sabir_schema::sabir_schema;

/// The state vector of one simulated tick: hardware sample values, then the software sample.
pub fn state_row(rec: &TickRecord<'_>, out: &mut [f64; STATE_LEN]) {
    let h = rec.hardware;
    out[..5].copy_from_slice(&h.joint_position);
    out[5..10].copy_from_slice(&h.motor_torque);
    out[10..15].copy_from_slice(&h.joint_speed);
    out[HARDWARE_LEN..].copy_from_slice(rec.software);
}

/// Normal insert tasks (random targets from the documented distribution), each recorded from
/// 0.2 s of idling at home before the task to 0.2 s of idling after its return home, on `threads`
/// threads: one trajectory per task.
pub fn simulate_normal(config: &SabirConfig, count: usize, seed: u64, threads: usize) -> Dataset {
    let mut rng = Rng::new(seed, 0xDA7A);
    let scenarios: Vec<Scenario> = (0..count)
        .map(|i| Scenario {
            task: Task::Insert(random_insert_task(config, &mut rng)),
            plant_faults: vec![],
            sweep: None,
            seed: seed.wrapping_mul(1_000_003).wrapping_add(i as u64),
            max_ticks: 60_000,
            stop_after: None,
            idle_before: 400,
            idle_after: 400,
        })
        .collect();
    let trajectories: Vec<Mutex<Trajectory>> = (0..count)
        .map(|_| Mutex::new(Trajectory::new(STATE_LEN)))
        .collect();
    let results = run_batch(config, &scenarios, threads, |i, rec| {
        let mut row = [0.0; STATE_LEN];
        state_row(rec, &mut row);
        trajectories[i]
            .lock()
            .expect("no panic while recording")
            .push(&row)
            .expect("the simulation produces finite rows of the schema's width");
    });
    for r in &results {
        if let Err(e) = r {
            panic!("a normal simulated task failed: {e}");
        }
    }
    let mut data = Dataset::new(sabir_schema());
    data.trajectories = trajectories
        .into_iter()
        .map(|t| t.into_inner().expect("no poison"))
        .collect();
    data
}

/// The simulator as the trees' oracle: runs new random normal tasks and offers their transitions.
pub struct SimulationOracle {
    config: SabirConfig,
    lag: usize,
    rng: Rng,
    trajectories: u64,
}

impl SimulationOracle {
    /// An oracle for transitions `lag` ticks apart.
    pub fn new(config: &SabirConfig, lag: usize, seed: u64) -> Self {
        Self {
            config: config.clone(),
            lag,
            rng: Rng::new(seed, 0x0A7C),
            trajectories: 0,
        }
    }

    /// Trajectories simulated so far.
    pub fn trajectories(&self) -> u64 {
        self.trajectories
    }
}

impl models::tree::Oracle for SimulationOracle {
    fn draw(
        &mut self,
        accept: &dyn Fn(&[f64]) -> bool,
        wanted: usize,
        attempts: usize,
    ) -> Vec<(Vec<f64>, Vec<f64>)> {
        let mut out = Vec::new();
        let mut examined = 0usize;
        while out.len() < wanted && examined < attempts {
            let seed = self.rng.next_u64();
            let data = simulate_normal(&self.config, 1, seed, 1);
            self.trajectories += 1;
            for t in &data.trajectories {
                for (x, y) in t.transitions(self.lag) {
                    examined += 1;
                    if accept(x) {
                        out.push((x.to_vec(), y.to_vec()));
                        if out.len() == wanted {
                            return out;
                        }
                    }
                }
            }
        }
        out
    }
}
