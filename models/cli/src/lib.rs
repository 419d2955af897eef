//! The `models` command: SABiR training data from the closed-loop simulation (the only part of the
//! models that knows SABiR or links the simulator), training, and inspection of model files.

pub mod cli;
pub mod dataset_dir;
pub mod eval;
pub mod evaluate;
pub mod events;
pub mod generate;
pub mod inspect;
pub mod plot_incident;
pub mod sabir;
pub mod train;
