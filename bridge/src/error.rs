//! Why the bridge failed, each class with its documented exit code.

use std::net::SocketAddr;
use std::path::PathBuf;

use sabir_daemon_kit::Failure;
use sabir_protocol::exit::Exit;

/// A bridge failure.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// Configuration, key, iceoryx2 set-up or a running port (the shared classes and their
    /// codes).
    #[error(transparent)]
    Common(Failure),
    /// The metrics endpoint could not listen (exit code 4, like any other IPC set-up failure:
    /// the address is taken or not this host's).
    #[error("cannot serve metrics on {addr}: {source}")]
    Listen {
        /// The address asked for (`bridge.metrics-listen`).
        addr: SocketAddr,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The Zenoh session could not be opened or declared (exit code 4: an endpoint taken or
    /// malformed, or a router unreachable in client mode).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// The Foxglove server could not start (exit code 4: the address is taken or not this
    /// host's).
    #[error("foxglove: {0}")]
    Foxglove(String),
    /// Access rules that cannot be applied: a certificate name empty or in two lists, or
    /// names given without TLS (exit code 1: the router's command line is wrong).
    #[error("access rules: {0}")]
    Access(String),
    /// A rig name that does not name one rig (empty, a wildcard, a `/`): exit code 1, the
    /// command line is wrong.
    #[error("rig {0:?}: name one rig exactly (no wildcard, no `/`)")]
    BadRig(String),
    /// A rig's delegator refused a network command (exit code 7).
    #[error("{0}")]
    Refused(String),
    /// A network command got no answer: no rig's bridge takes commands under that name, this
    /// certificate may not send them, or the rig's controller did not answer (exit code 8).
    #[error("{0}")]
    NoAnswer(String),
    /// A certificate, key or CA file that cannot sign or check operator commands (exit code
    /// 2, a configuration an operator must fix).
    #[error("signed commands: {0}")]
    Signing(#[from] crate::signed_command::SignerError),
    /// A TLS file that cannot work (exit code 2, a configuration an operator must fix).
    #[error("zenoh TLS {what} `{}`: {problem}", path.display())]
    Tls {
        /// Which file: "CA certificate", "certificate" or "private key".
        what: &'static str,
        /// Its path.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
}

sabir_daemon_kit::common_failures!(BridgeError);

impl BridgeError {
    /// The documented process exit code of this failure class.
    pub fn exit_code(&self) -> Exit {
        match self {
            BridgeError::Common(f) => f.exit_code(),
            BridgeError::Listen { .. } | BridgeError::Zenoh(_) | BridgeError::Foxglove(_) => {
                Exit::IpcSetup
            }
            BridgeError::Tls { .. } | BridgeError::Signing(_) => Exit::BadConfig,
            BridgeError::Access(_) | BridgeError::BadRig(_) => Exit::BadCommandLine,
            BridgeError::Refused(_) => Exit::Refused,
            BridgeError::NoAnswer(_) => Exit::NoAnswer,
        }
    }
}
