//! SABiR-specific glue: the state schema as a models schema, state vectors from the closed-loop
//! simulation's ticks, and simulated datasets of normal insert tasks.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use models::{Dataset, Trajectory};
use sabir_config::SabirConfig;
use sim_plant::rng::Rng;

use crate::batch::simulate_all;
use crate::events::{RunError, specs};

pub use crate::state::state_row;
pub use monitor::sabir_schema::sabir_schema;

/// Normal insert tasks (random targets from the documented distribution), each recorded from
/// 0.2 s of idling at home before the task to 0.2 s of idling after its return home, on `threads`
/// threads: one trajectory per task. `label` names the progress line (empty: none).
pub fn simulate_normal(
    config: &SabirConfig,
    count: usize,
    seed: u64,
    threads: usize,
    label: &str,
) -> Result<Dataset, RunError> {
    let runs = simulate_all(config, &specs(count, &[], seed), threads, label)?;
    Ok(dataset_of(runs.into_iter().map(|r| r.trajectory)))
}

/// A SABiR dataset of trajectories.
pub fn dataset_of(trajectories: impl Iterator<Item = Trajectory>) -> Dataset {
    let mut data = Dataset::new(sabir_schema());
    data.trajectories = trajectories.collect();
    data
}

/// The simulator as the trees' oracle: runs new random normal tasks and offers their transitions.
pub struct SimulationOracle {
    config: SabirConfig,
    lag: usize,
    rng: Rng,
    trajectories: Arc<AtomicU64>,
}

impl SimulationOracle {
    /// An oracle for transitions `lag` ticks apart drawing from stream `seed`, counting the
    /// trajectories it simulates into `trajectories` (shared by the oracles of one training).
    pub fn new(config: &SabirConfig, lag: usize, seed: u64, trajectories: Arc<AtomicU64>) -> Self {
        Self {
            config: config.clone(),
            lag,
            rng: Rng::new(seed, 0x0A7C),
            trajectories,
        }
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
            let Ok(data) = simulate_normal(&self.config, 1, seed, 1, "") else {
                break;
            };
            self.trajectories.fetch_add(1, Ordering::Relaxed);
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
