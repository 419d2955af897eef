//! The failure classes every daemon and its clients share, and their exit codes.

use sabir_protocol::exit::Exit;
use sabir_protocol::ipc::IpcError;

/// A failure any daemon (or its client commands) can have.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// The configuration could not be loaded or is invalid (exit code 2).
    #[error(transparent)]
    Config(#[from] sabir_config::ConfigError),
    /// The key that authenticates the monitor's streams is missing or unusable (exit code 2).
    #[error(transparent)]
    Key(#[from] sabir_protocol::auth::KeyError),
    /// iceoryx2 could not be set up (exit code 4).
    #[error(transparent)]
    Ipc(IpcError),
    /// Another live process already holds this daemon's role on the prefix (exit code 5).
    #[error("{0}")]
    AlreadyRunning(IpcError),
    /// Publishing or receiving failed while running (exit code 6).
    #[error("inter-process communication failed while running: {0}")]
    Runtime(String),
    /// The daemon refused a request (exit code 7).
    #[error("refused: {0}")]
    Refused(String),
    /// No daemon answered a request (exit code 8).
    #[error("no {daemon} answered on `{at}`: {detail} (is it running with this configuration?)")]
    NoAnswer {
        /// Which daemon was asked.
        daemon: &'static str,
        /// Where it was asked: a service name or a socket path.
        at: String,
        /// What happened: nobody listens, no permission, no reply in time, ...
        detail: String,
    },
}

impl From<IpcError> for Failure {
    fn from(e: IpcError) -> Self {
        match e {
            IpcError::RoleTaken { .. } => Failure::AlreadyRunning(e),
            other => Failure::Ipc(other),
        }
    }
}

impl Failure {
    /// The row of the exit-code table this failure exits with.
    pub fn exit_code(&self) -> Exit {
        match self {
            Failure::Config(_) | Failure::Key(_) => Exit::BadConfig,
            Failure::Ipc(_) => Exit::IpcSetup,
            Failure::AlreadyRunning(_) => Exit::RoleTaken,
            Failure::Runtime(_) => Exit::IpcRuntime,
            Failure::Refused(_) => Exit::Refused,
            Failure::NoAnswer { .. } => Exit::NoAnswer,
        }
    }
}

/// Turns any displayable error of a running port into a [`Failure::Runtime`] that names what was
/// being done: `.map_err(runtime("receiving alarms"))?`.
pub fn runtime<E: std::fmt::Display>(context: &'static str) -> impl Fn(E) -> Failure {
    move |e| Failure::Runtime(format!("{context}: {e}"))
}

/// Implements `From` for a daemon's error enum `$error` (which has a `Common(Failure)` variant)
/// from every error type a shared failure class wraps, so `?` works on them directly.
#[macro_export]
macro_rules! common_failures {
    ($error:ty) => {
        impl From<$crate::Failure> for $error {
            fn from(e: $crate::Failure) -> Self {
                Self::Common(e)
            }
        }
        impl From<sabir_protocol::ipc::IpcError> for $error {
            fn from(e: sabir_protocol::ipc::IpcError) -> Self {
                Self::Common(e.into())
            }
        }
        impl From<sabir_config::ConfigError> for $error {
            fn from(e: sabir_config::ConfigError) -> Self {
                Self::Common(e.into())
            }
        }
        impl From<sabir_protocol::auth::KeyError> for $error {
            fn from(e: sabir_protocol::auth::KeyError) -> Self {
                Self::Common(e.into())
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shared_class_has_its_row() {
        let role = IpcError::RoleTaken {
            service: "p/plant/hardware".into(),
            prefix: "p".into(),
        };
        assert_eq!(Failure::from(role).exit_code(), Exit::RoleTaken);
        let node = IpcError::Node {
            node: "n".into(),
            detail: "d".into(),
        };
        assert_eq!(Failure::from(node).exit_code(), Exit::IpcSetup);
        assert_eq!(
            runtime("receiving")("gone").to_string(),
            "inter-process communication failed while running: receiving: gone"
        );
        assert_eq!(Failure::Refused("x".into()).exit_code(), Exit::Refused);
        let none = Failure::NoAnswer {
            daemon: "controller",
            at: "/run/sabir/control.sock".into(),
            detail: "nobody listens on it".into(),
        };
        assert_eq!(none.exit_code(), Exit::NoAnswer);
        assert!(
            none.to_string()
                .starts_with("no controller answered on `/run/sabir/control.sock`")
        );
        let key = sabir_protocol::auth::StreamKey::from_config(None).unwrap_err();
        assert_eq!(Failure::from(key).exit_code(), Exit::BadConfig);
    }
}
