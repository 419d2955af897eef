//! The plumbing the three daemons (`sim-plant`, `controller`, `monitor`) share, written once:
//!
//! - [`failure`]: the failure classes every daemon and client has (configuration, key, iceoryx2
//!   set-up, a role another process holds, IPC while running, a refused request, no answer),
//!   each with its row of the one exit-code table (`sabir_protocol::exit`).
//! - [`config_args`]: `--config FILE` and `--prefix P`, as every command takes them.
//!
//! Each daemon's own error enum wraps [`Failure`] and adds what only it can fail at (the plant's
//! parameters, the controller's gains, the monitor's model), so the exit code of a shared class
//! cannot drift between daemons.

pub mod config_args;
pub mod failure;

pub use config_args::ConfigArgs;
pub use failure::{Failure, runtime};
