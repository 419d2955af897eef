//! Why a labeled run could not be simulated.

/// Why a run could not be simulated.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The closed-loop simulation refused the scenario.
    #[error("{kind} run (seed {seed}): {source}")]
    Simulation {
        /// Kind of the run.
        kind: &'static str,
        /// Its seed.
        seed: u64,
        /// What failed.
        source: crate::simulation::SimulationError,
    },
    /// The simulation produced a state the model library cannot hold (a non-finite value): the
    /// configuration drives the simulator outside what it can compute.
    #[error("{kind} run (seed {seed}): the state at tick {tick} is not usable: {detail}")]
    NotFinite {
        /// Kind of the run.
        kind: &'static str,
        /// Its seed.
        seed: u64,
        /// The tick.
        tick: u64,
        /// The library's reason.
        detail: String,
    },
}
