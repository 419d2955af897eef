//! The `controller` process: robot proxy over iceoryx2, the [`crate::Controller`], and the task
//! delegator's control service, as one process ticked by the plant's hardware samples.
//!
//! - [`ports`]: the services and ports it opens.
//! - [`run`]: the loop (it follows the plant's clock, realtime or lockstep, without spinning).
//! - [`monitor_link`]: which heartbeats and alarms of the monitor the delegator believes.
//! - [`requests`]: what each operator command does, and who may send it ([`operators`]).
//! - [`operator_socket`]: the Unix socket operator requests arrive on, with their senders'
//!   credentials ([`peer`]).
//! - [`client`]: the operator side (`controller task|status|ack`).
//! - [`cli`]: command-line options and exit codes.

pub mod cli;
pub mod client;
pub mod monitor_link;
pub mod operator_socket;
pub mod operators;
pub mod peer;
pub mod ports;
pub mod requests;
pub mod run;

use sabir_protocol::exit::Exit;
use sabir_protocol::ipc::IpcError;

/// Why the controller process (or one of its commands) failed; each class has its own exit code.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The configuration could not be loaded (exit code 2).
    #[error(transparent)]
    Config(#[from] sabir_config::ConfigError),
    /// The controller could not be built from the configuration (exit code 2).
    #[error(transparent)]
    Controller(#[from] crate::ControllerError),
    /// The key that authenticates the monitor's streams is missing or unusable (exit code 2).
    #[error(transparent)]
    Key(#[from] sabir_protocol::auth::KeyError),
    /// The operator group is unknown on this host (exit code 2).
    #[error(transparent)]
    OperatorPolicy(#[from] operators::OperatorPolicyError),
    /// iceoryx2 could not be set up (exit code 4).
    #[error(transparent)]
    Ipc(IpcError),
    /// The operator socket could not be set up (exit code 4; 5 if another controller listens).
    #[error(transparent)]
    OperatorSocket(#[from] operator_socket::OperatorSocketError),
    /// Another live controller already serves this prefix (exit code 5).
    #[error("{0}")]
    AlreadyRunning(IpcError),
    /// Publishing or receiving failed while running (exit code 6).
    #[error("inter-process communication failed while running: {0}")]
    Runtime(String),
    /// The delegator refused the command (exit code 7).
    #[error("refused: {0}")]
    Refused(String),
    /// No controller answered (exit code 8).
    #[error(
        "no controller answered on the operator socket `{socket}`: {detail} (is it running with this configuration?)"
    )]
    NoAnswer {
        /// The operator socket's path.
        socket: String,
        /// What happened: nobody listens, no permission, no reply in time, ...
        detail: String,
    },
    /// A task ended halted while an operator was waiting for it (exit code 9).
    #[error("the task halted: {0}")]
    Halted(String),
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
            DaemonError::Config(_)
            | DaemonError::Controller(_)
            | DaemonError::Key(_)
            | DaemonError::OperatorPolicy(_) => Exit::BadConfig,
            DaemonError::Ipc(_) => Exit::IpcSetup,
            DaemonError::OperatorSocket(operator_socket::OperatorSocketError::InUse(_)) => {
                Exit::RoleTaken
            }
            DaemonError::OperatorSocket(_) => Exit::IpcSetup,
            DaemonError::AlreadyRunning(_) => Exit::RoleTaken,
            DaemonError::Runtime(_) => Exit::IpcRuntime,
            DaemonError::Refused(_) => Exit::Refused,
            DaemonError::NoAnswer { .. } => Exit::NoAnswer,
            DaemonError::Halted(_) => Exit::Halted,
        }
    }
}

/// Turns any displayable iceoryx2 error into a [`DaemonError::Runtime`].
pub(crate) fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> DaemonError {
    move |e| DaemonError::Runtime(format!("{context}: {e}"))
}
