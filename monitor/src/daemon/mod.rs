//! The `monitor` process: the [`crate::scorer::Scorer`] adapted to iceoryx2 topics, and the
//! operator's `monitor watch`.

pub mod alarm_stream;
pub mod cli;
pub mod heartbeat;
mod intake;
pub mod ports;
pub mod predictor_worker;
pub mod run;
mod stale_watch;
pub mod status;
pub mod summary;
pub mod watch;

use sabir_daemon_kit::Failure;
use sabir_protocol::exit::Exit;

/// Why the monitor (or `monitor watch`) failed; each class has its own exit code, the classes
/// every daemon shares are [`Failure`]'s.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// A failure every daemon can have (configuration, key, iceoryx2, IPC, ...).
    #[error(transparent)]
    Common(Failure),
    /// The model file is missing, corrupt or of another schema (exit code 3).
    #[error(transparent)]
    Model(#[from] models::file::ModelFileError),
    /// The model cannot be used as configured (exit code 3).
    #[error(transparent)]
    Scorer(#[from] crate::scorer::ScorerError),
    /// Prediction is on but the model's lookahead predictor cannot be used (exit code 3).
    #[error("{0} (or set monitor.lookahead-prediction = false)")]
    Foresight(#[from] crate::foresight::ForesightError),
}

sabir_daemon_kit::common_failures!(DaemonError);

impl DaemonError {
    /// The documented process exit code of this failure class.
    pub fn exit_code(&self) -> Exit {
        match self {
            DaemonError::Common(f) => f.exit_code(),
            DaemonError::Model(_) | DaemonError::Scorer(_) | DaemonError::Foresight(_) => {
                Exit::BadModel
            }
        }
    }
}

/// Turns any displayable iceoryx2 error into a [`Failure::Runtime`] of this daemon.
pub(crate) fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> DaemonError {
    let failure = sabir_daemon_kit::runtime(context);
    move |e| DaemonError::Common(failure(e))
}
