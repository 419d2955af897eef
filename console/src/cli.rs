//! The command line: `sabir-console [--config FILE] [--prefix P] [--operator-socket PATH]` for
//! this host's rig, `sabir-console --zenoh ENDPOINT --rig R [--tls-ca --tls-cert --tls-key]` for
//! one on another host.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use sabir_bridge::cli::TlsArgs;
use sabir_daemon_kit::config_args::ConfigArgs;
use sabir_protocol::exit::Exit;
use sabir_protocol::runtime::{StopFlag, exit_with, parse_command_line};

use crate::error::ConsoleError;
use crate::feed::Target;

/// The operator console: the robot, its task, the monitor and the alarms on one screen, and the
/// operator's commands (stop, insert, move, home, resume, retract, abort) on single keys. Run it
/// in a terminal of at least 80×24 beside the running services; `q` or Ctrl-C quits. With
/// `--zenoh` and `--rig` it watches a rig on another host through that rig's bridge, and sends
/// only stop, resume, retract and abort (when the bridge takes network commands from this
/// certificate).
#[derive(Debug, Parser)]
#[command(name = "sabir-console", version)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    config: ConfigArgs,
    /// The controller's operator socket, overriding `security.operator-socket`.
    #[arg(long, value_name = "PATH", conflicts_with = "zenoh")]
    operator_socket: Option<PathBuf>,
    /// Watch a rig on another host through Zenoh: its bridge in peer mode, or a router
    /// (`tls/host:port`, with the three `--tls-*` files).
    #[arg(long, value_name = "ENDPOINT", requires = "rig")]
    zenoh: Option<String>,
    /// The rig to watch on Zenoh (its `bridge.rig`).
    #[arg(long, value_name = "NAME", requires = "zenoh")]
    rig: Option<String>,
    #[command(flatten)]
    tls: TlsArgs,
}

/// What else the binary does besides the console.
#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Print the effective configuration and exit.
    PrintConfig(ConfigArgs),
}

/// The rows of the exit-code table this binary uses (listed under `--help`).
pub const EXIT_CODES: [Exit; 5] = [
    Exit::Success,
    Exit::BadCommandLine,
    Exit::BadConfig,
    Exit::IpcSetup,
    Exit::IpcRuntime,
];

fn execute(cli: Cli) -> Result<(), ConsoleError> {
    if let Some(Command::PrintConfig(args)) = cli.command {
        sabir_protocol::out!("{}", args.load()?.effective_toml());
        return Ok(());
    }
    let target = match (cli.zenoh, cli.rig) {
        (Some(endpoint), Some(rig)) => Target::Remote {
            endpoint,
            rig,
            tls: cli.tls.files(),
        },
        _ => {
            let mut loaded = cli.config.load()?;
            if let Some(socket) = cli.operator_socket {
                loaded.config.security.operator_socket = socket;
            }
            Target::Local(Box::new(loaded.config))
        }
    };
    let stop = StopFlag::from_signals();
    crate::app::run(&target, &stop)
}

/// Parses the command line (exit 1 when it is bad), runs the console, and maps a failure to its
/// exit code.
pub fn main() -> ExitCode {
    let cli: Cli = match parse_command_line(&EXIT_CODES) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    exit_with("sabir-console", execute(cli), ConsoleError::exit_code)
}
