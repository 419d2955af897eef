//! The `sim-plant` process: the [`crate::Plant`] adapted to iceoryx2 topics.
//!
//! - [`ports`]: the services and ports it opens.
//! - [`run`]: the tick loop in the `realtime` and `lockstep` clocks.
//! - [`inject`]: the client side of fault injection (`sim-plant inject`).
//! - [`contact`]: the ground truth's witness of tissue contact (`sim-plant contact`).
//! - [`cli`]: command-line options and the mapping of errors to exit codes.

pub mod cli;
pub mod contact;
pub mod inject;
pub mod ports;
pub mod run;

use sabir_daemon_kit::Failure;
use sabir_protocol::exit::Exit;

/// Why the daemon (or one of its commands) failed. Each variant has its own process exit code
/// ([`DaemonError::exit_code`]) so that systemd and operators can tell failures apart; the classes
/// every daemon shares are [`Failure`]'s.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// A failure every daemon can have (configuration, iceoryx2, IPC, no answer, ...).
    #[error(transparent)]
    Common(Failure),
    /// The plant could not be built from the configuration (exit code 2).
    #[error(transparent)]
    Plant(#[from] crate::PlantError),
    /// A fault request was refused by the plant (exit code 7).
    #[error("the plant refused the fault request: {0}")]
    FaultRefused(&'static str),
}

sabir_daemon_kit::common_failures!(DaemonError);

impl DaemonError {
    /// The documented process exit code of this failure class.
    pub fn exit_code(&self) -> Exit {
        match self {
            DaemonError::Common(f) => f.exit_code(),
            DaemonError::Plant(_) => Exit::BadConfig,
            DaemonError::FaultRefused(_) => Exit::Refused,
        }
    }
}

/// Turns any displayable iceoryx2 error into a [`Failure::Runtime`] of this daemon.
pub(crate) fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> DaemonError {
    let failure = sabir_daemon_kit::runtime(context);
    move |e| DaemonError::Common(failure(e))
}
