//! The `monitor` process: the [`crate::scorer::Scorer`] adapted to iceoryx2 topics, and the
//! operator's `monitor watch`.

pub mod cli;
pub mod run;
pub mod watch;

use sabir_protocol::exit::Exit;
use sabir_protocol::ipc::IpcError;

/// Why the monitor (or `monitor watch`) failed; each class has its own exit code.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The configuration could not be loaded (exit code 2).
    #[error(transparent)]
    Config(#[from] sabir_config::ConfigError),
    /// The key that authenticates the monitor's streams is missing or unusable (exit code 2).
    #[error(transparent)]
    Key(#[from] sabir_protocol::auth::KeyError),
    /// The model file is missing, corrupt or of another schema (exit code 3).
    #[error(transparent)]
    Model(#[from] models::file::ModelFileError),
    /// The model cannot be used as configured (exit code 3).
    #[error(transparent)]
    Scorer(#[from] crate::scorer::ScorerError),
    /// iceoryx2 could not be set up (exit code 4).
    #[error(transparent)]
    Ipc(IpcError),
    /// Another live monitor already serves this prefix (exit code 5).
    #[error("{0}")]
    AlreadyRunning(IpcError),
    /// Publishing or receiving failed while running (exit code 6).
    #[error("inter-process communication failed while running: {0}")]
    Runtime(String),
}

impl From<IpcError> for DaemonError {
    fn from(e: IpcError) -> Self {
        match e {
            IpcError::RoleTaken { .. } => DaemonError::AlreadyRunning(e),
            other => DaemonError::Ipc(other),
        }
    }
}

impl DaemonError {
    /// The documented process exit code of this failure class.
    pub fn exit_code(&self) -> Exit {
        match self {
            DaemonError::Config(_) | DaemonError::Key(_) => Exit::BadConfig,
            DaemonError::Model(_) | DaemonError::Scorer(_) => Exit::BadModel,
            DaemonError::Ipc(_) => Exit::IpcSetup,
            DaemonError::AlreadyRunning(_) => Exit::RoleTaken,
            DaemonError::Runtime(_) => Exit::IpcRuntime,
        }
    }
}

/// Turns any displayable iceoryx2 error into a [`DaemonError::Runtime`].
pub(crate) fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> DaemonError {
    move |e| DaemonError::Runtime(format!("{context}: {e}"))
}
