//! What every daemon does the same way at start-up: logging, and a stop flag set by SIGINT and
//! SIGTERM.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Sets up logging to stderr, filtered by `RUST_LOG` (default `info`). Call once, first thing.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

/// Runs a command and maps its failure to the process exit code: prints `<program>: error: …` to
/// stderr and exits with `code(&error)`. Every binary's `main` is this.
pub fn exit_with<E: std::fmt::Display>(
    program: &str,
    result: Result<(), E>,
    code: impl Fn(&E) -> u8,
) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{program}: error: {e}");
            std::process::ExitCode::from(code(&e))
        }
    }
}

/// A flag that turns true when the process is asked to stop (SIGINT or SIGTERM).
#[derive(Debug, Clone, Default)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// A flag wired to SIGINT and SIGTERM. Only one process-wide handler can exist; a second call
    /// returns a flag that only [`StopFlag::request`] sets.
    pub fn from_signals() -> Self {
        let flag = Self::default();
        let inner = flag.0.clone();
        if ctrlc::set_handler(move || inner.store(true, Ordering::SeqCst)).is_err() {
            tracing::warn!(
                "a signal handler was already installed; Ctrl-C will not stop this loop"
            );
        }
        flag
    }

    /// Whether a stop was requested.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Requests a stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}
