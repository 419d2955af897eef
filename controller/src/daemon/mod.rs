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
mod connect;
pub mod monitor_link;
pub mod operator_socket;
pub mod operators;
pub mod peer;
pub mod ports;
pub mod requests;
pub mod run;
pub mod summary;

use sabir_daemon_kit::Failure;
use sabir_protocol::exit::Exit;

/// Why the controller process (or one of its commands) failed; each class has its own exit code,
/// the classes every daemon shares are [`Failure`]'s.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// A failure every daemon can have (configuration, key, iceoryx2, IPC, refused, no answer).
    #[error(transparent)]
    Common(Failure),
    /// The controller could not be built from the configuration (exit code 2).
    #[error(transparent)]
    Controller(#[from] crate::ControllerError),
    /// The operator group is unknown on this host (exit code 2).
    #[error(transparent)]
    OperatorPolicy(#[from] operators::OperatorPolicyError),
    /// The operator socket could not be set up (exit code 4; 5 if another controller listens).
    #[error(transparent)]
    OperatorSocket(#[from] operator_socket::OperatorSocketError),
    /// A task ended halted while an operator was waiting for it (exit code 9).
    #[error("the task halted: {0}")]
    Halted(String),
}

sabir_daemon_kit::common_failures!(DaemonError);

impl DaemonError {
    /// The documented process exit code of this failure class.
    pub fn exit_code(&self) -> Exit {
        match self {
            DaemonError::Common(f) => f.exit_code(),
            DaemonError::Controller(_) | DaemonError::OperatorPolicy(_) => Exit::BadConfig,
            DaemonError::OperatorSocket(operator_socket::OperatorSocketError::InUse(_)) => {
                Exit::RoleTaken
            }
            DaemonError::OperatorSocket(_) => Exit::IpcSetup,
            DaemonError::Halted(_) => Exit::Halted,
        }
    }

    /// The delegator refused a command (exit code 7).
    pub fn refused(reason: impl Into<String>) -> Self {
        DaemonError::Common(Failure::Refused(reason.into()))
    }
}

/// Turns any displayable iceoryx2 error into a [`Failure::Runtime`] of this daemon.
pub(crate) fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> DaemonError {
    let failure = sabir_daemon_kit::runtime(context);
    move |e| DaemonError::Common(failure(e))
}
