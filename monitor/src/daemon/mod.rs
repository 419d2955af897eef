//! The `monitor` process: the [`crate::analysis::Analysis`] adapted to iceoryx2 topics, the
//! operator's `monitor watch`, and `monitor replay`.

pub mod alarm_stream;
pub mod cli;
pub mod heartbeat;
mod intake;
pub mod loaded_model;
pub mod ports;
pub mod predictor_worker;
mod replay_cli;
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
    /// The model cannot be used as configured, or prediction is on but its lookahead predictor
    /// cannot be used (exit code 3).
    #[error(transparent)]
    Analysis(#[from] crate::analysis::AnalysisError),
    /// The session recording (`monitor.record-dir`) cannot be started (exit code 2).
    #[error("monitor.record-dir: {0}")]
    Session(#[from] models::recording::RecordingError),
    /// `monitor replay` failed: an unreadable recording, one of another schema, an output
    /// that cannot be written (exit code 3).
    #[error(transparent)]
    Replay(#[from] crate::replay::ReplayError),
}

sabir_daemon_kit::common_failures!(DaemonError);

impl DaemonError {
    /// The documented process exit code of this failure class.
    pub fn exit_code(&self) -> Exit {
        match self {
            DaemonError::Common(f) => f.exit_code(),
            DaemonError::Model(_) | DaemonError::Analysis(_) | DaemonError::Replay(_) => {
                Exit::BadModel
            }
            DaemonError::Session(_) => Exit::BadConfig,
        }
    }
}

/// Turns any displayable iceoryx2 error into a [`Failure::Runtime`] of this daemon.
pub(crate) fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> DaemonError {
    let failure = sabir_daemon_kit::runtime(context);
    move |e| DaemonError::Common(failure(e))
}
