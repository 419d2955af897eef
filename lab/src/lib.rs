//! The SABiR lab, the `models` command: training data from the closed-loop simulation (the only
//! part of the modelling that knows SABiR or links the simulator), training with the simulator as
//! oracle, evaluation of the monitor, plots, and inspection of model files. It sits above the
//! robot-agnostic `models` library and the monitor it evaluates.

pub mod batch;
pub mod cli;
pub mod dataset_dir;
pub mod error;
pub mod eval;
pub mod evaluate;
pub mod events;
pub mod generate;
pub mod held_out;
pub mod in_process;
pub mod inspect;
pub mod late_commands;
pub mod lookahead;
pub mod plot_incident;
pub mod run_error;
pub mod run_layout;
pub mod sabir;
pub mod simulation;
pub mod state;
pub mod sweep_staging;
pub mod train;
pub mod train_args;
pub mod train_sources;
