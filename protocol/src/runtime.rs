//! What every binary does the same way: the command line parsed with the one exit-code table
//! ([`crate::exit`]), logging, output to a pipe that may close, and a stop flag set by SIGINT
//! and SIGTERM.

use std::sync::Arc;

use crate::exit::Exit;
use std::sync::atomic::{AtomicBool, Ordering};

/// Parses the command line of `C`, with the exit codes `codes` listed under `--help`. `--help`
/// and `--version` print and return `Err(0)`; anything clap refuses prints clap's message and
/// returns `Err(1)` ([`Exit::BadCommandLine`]; clap's own default would be 2, which this table
/// gives to a bad configuration).
pub fn parse_command_line<C: clap::Parser>(codes: &[Exit]) -> Result<C, std::process::ExitCode> {
    let command = C::command().after_help(Exit::help_epilogue(codes));
    match command
        .try_get_matches()
        .and_then(|m| C::from_arg_matches(&m))
    {
        Ok(cli) => Ok(cli),
        Err(e) => {
            // Printing help into a closed pipe is not an error worth reporting.
            let _ = e.print();
            Err(match e.kind() {
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion => {
                    Exit::Success.into()
                }
                _ => Exit::BadCommandLine.into(),
            })
        }
    }
}

/// Writes formatted output to stdout. A reader that closed its end of the pipe (`| head`) wanted
/// no more: the process ends at once with exit code 0 instead of panicking as `println!` does.
/// Any other write error is reported on stderr and ends the process with code 1.
pub fn write_stdout(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        let _ = writeln!(
            std::io::stderr(),
            "error: cannot write to standard output: {e}"
        );
        std::process::exit(1);
    }
}

/// `println!` for command output: see [`write_stdout`] (a closed pipe ends the process with 0).
#[macro_export]
macro_rules! outln {
    () => { $crate::runtime::write_stdout(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::runtime::write_stdout(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `print!` for command output: see [`write_stdout`].
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => { $crate::runtime::write_stdout(format_args!($($arg)*)) };
}

/// Sets up logging to stderr, filtered by `RUST_LOG` (default `info`). Call once, first thing.
pub fn init_logging() {
    init_logging_quieting(&[]);
}

/// [`init_logging`], with the log targets `quiet` (a dependency's modules whose messages are
/// not news to an operator) off whatever `RUST_LOG` says.
pub fn init_logging_quieting(quiet: &[&str]) {
    let mut filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    for target in quiet {
        if let Ok(directive) = format!("{target}=off").parse() {
            filter = filter.add_directive(directive);
        }
    }
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

/// Runs a command and maps its failure to the process exit code: prints `<program>: error: …` to
/// stderr and exits with `code(&error)` (a row of [`Exit`]). Every binary's `main` is this.
pub fn exit_with<E: std::fmt::Display>(
    program: &str,
    result: Result<(), E>,
    code: impl Fn(&E) -> Exit,
) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // A closed stderr must not turn an error exit into a panic.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "{program}: error: {e}");
            code(&e).into()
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
