//! Why a `models` command failed, and its exit code. Every command returns it; the command
//! line ([`crate::cli`]) maps it to the process's exit code.

use models::file;
use sabir_protocol::exit::Exit;

use crate::dataset_dir::DatasetDirError;
use crate::events::RunError;

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A command-line value is unusable.
    #[error("{0}")]
    Usage(String),
    /// The configuration is bad.
    #[error(transparent)]
    Config(#[from] sabir_config::ConfigError),
    /// A model file could not be read or written.
    #[error(transparent)]
    File(#[from] file::ModelFileError),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] models::TrainError),
    /// No threshold could be calibrated (and `--uncalibrated` was not given).
    #[error("calibration failed: {0}")]
    Calibration(String),
    /// A dataset directory could not be read or written.
    #[error(transparent)]
    Dataset(#[from] DatasetDirError),
    /// A simulation failed.
    #[error(transparent)]
    Simulation(#[from] RunError),
}

impl CliError {
    /// The row of the exit-code table this failure exits with.
    pub fn exit_code(&self) -> Exit {
        match self {
            CliError::Usage(_) => Exit::BadCommandLine,
            CliError::Config(_) => Exit::BadConfig,
            CliError::File(_) => Exit::BadModel,
            CliError::Train(_) | CliError::Calibration(_) => Exit::TrainingFailed,
            CliError::Dataset(_) => Exit::Dataset,
            CliError::Simulation(_) => Exit::Simulation,
        }
    }
}
