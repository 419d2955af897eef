//! The `sim-plant` process: the [`crate::Plant`] adapted to iceoryx2 topics.
//!
//! - [`ports`]: the services and ports it opens.
//! - [`run`]: the tick loop in the `realtime` and `lockstep` clocks.
//! - [`inject`]: the client side of fault injection (`sim-plant inject`).
//! - [`cli`]: command-line options and the mapping of errors to exit codes.

pub mod cli;
pub mod inject;
pub mod ports;
pub mod run;

use sabir_protocol::exit::Exit;
use sabir_protocol::ipc::IpcError;

/// Why the daemon (or one of its commands) failed. Each variant has its own process exit code
/// ([`DaemonError::exit_code`]) so that systemd and operators can tell failures apart.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The configuration could not be loaded (exit code 2).
    #[error(transparent)]
    Config(#[from] sabir_config::ConfigError),
    /// The plant could not be built from the configuration (exit code 2).
    #[error(transparent)]
    Plant(#[from] crate::PlantError),
    /// Another live `sim-plant` already serves this prefix (exit code 4).
    #[error("{0}")]
    AlreadyRunning(IpcError),
    /// iceoryx2 could not be set up (exit code 3).
    #[error(transparent)]
    Ipc(IpcError),
    /// Publishing or receiving failed while running (exit code 5).
    #[error("inter-process communication failed while running: {0}")]
    Runtime(String),
    /// A fault request was refused by the plant (exit code 6).
    #[error("the plant refused the fault request: {0}")]
    FaultRefused(&'static str),
    /// No plant answered a fault request in time (exit code 7).
    #[error(
        "no sim-plant answered on `{service}` within {timeout_ms} ms (is it running with this prefix?)"
    )]
    NoAnswer {
        /// The fault service's name.
        service: String,
        /// How long we waited.
        timeout_ms: u64,
    },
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
            DaemonError::Config(_) | DaemonError::Plant(_) => Exit::BadConfig,
            DaemonError::Ipc(_) => Exit::IpcSetup,
            DaemonError::AlreadyRunning(_) => Exit::RoleTaken,
            DaemonError::Runtime(_) => Exit::IpcRuntime,
            DaemonError::FaultRefused(_) => Exit::Refused,
            DaemonError::NoAnswer { .. } => Exit::NoAnswer,
        }
    }
}

/// Turns any displayable iceoryx2 error into a [`DaemonError::Runtime`].
pub(crate) fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> DaemonError {
    move |e| DaemonError::Runtime(format!("{context}: {e}"))
}
