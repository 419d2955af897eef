//! Why the console failed, each class with its documented exit code.

use sabir_daemon_kit::Failure;
use sabir_protocol::exit::Exit;

/// A console failure.
#[derive(Debug, thiserror::Error)]
pub enum ConsoleError {
    /// Configuration, iceoryx2 set-up or a running port (the shared classes and their codes).
    #[error(transparent)]
    Common(Failure),
    /// Standard input or output is not a terminal (exit code 1: the console is interactive;
    /// scripts use `controller` and `monitor watch`).
    #[error(
        "{0} is not a terminal: the console is interactive (scripts use `controller status` and `monitor watch`)"
    )]
    NotATerminal(&'static str),
    /// The remote rig could not be reached: no session to the endpoint, a TLS file that cannot
    /// work, a rig name that names more than one (the bridge's classes and codes).
    #[error("remote rig: {0}")]
    Remote(#[from] sabir_bridge::error::BridgeError),
    /// The terminal could not be set up, read or drawn to (exit code 6).
    #[error("the terminal: {0}")]
    Terminal(#[from] std::io::Error),
}

sabir_daemon_kit::common_failures!(ConsoleError);

impl ConsoleError {
    /// The documented process exit code of this failure class.
    pub fn exit_code(&self) -> Exit {
        match self {
            ConsoleError::Common(f) => f.exit_code(),
            ConsoleError::NotATerminal(_) => Exit::BadCommandLine,
            ConsoleError::Remote(e) => e.exit_code(),
            ConsoleError::Terminal(_) => Exit::IpcRuntime,
        }
    }
}
