//! The command line: `sabir-bridge run [--config FILE] [--prefix P] [--metrics-listen ADDR]
//! [--rig NAME] [--key-file FILE] [--max-seconds S]`,
//! `sabir-bridge print-config`.

use std::process::ExitCode;

use clap::Parser;
use sabir_daemon_kit::config_args::ConfigArgs;
use sabir_protocol::exit::Exit;
use sabir_protocol::runtime::{StopFlag, exit_with, init_logging, parse_command_line};

use crate::error::BridgeError;
use crate::run::{RunOptions, run};

/// The rig's bridge off the shared memory: reads the monitor's status, heartbeat and alarms
/// like any other subscriber (never on the 2 kHz path) and serves them as OpenMetrics text at
/// `http://<bridge.metrics-listen>/metrics`, with a summary line for `systemctl status`; with
/// `bridge.zenoh-mode` it puts the rig on Zenoh (`sabir/<rig>/...`), where `watch` and `fleet`
/// follow it from other hosts.
#[derive(Debug, Parser)]
#[command(name = "sabir-bridge", version)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// What the bridge does.
#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Run the bridge until stopped (SIGINT, SIGTERM).
    Run(RunArgs),
    /// Print the effective configuration and exit.
    PrintConfig(ConfigArgs),
    /// Follow a remote rig's alarms and status over Zenoh (what `monitor watch` shows on the
    /// rig's own host).
    Watch {
        /// A Zenoh endpoint to connect to: a bridge in peer mode or a router (`tcp/host:port`).
        #[arg(long, value_name = "ENDPOINT")]
        zenoh: String,
        /// Only this rig (every rig on the network when not given).
        #[arg(long)]
        rig: Option<String>,
        /// Stop after this many seconds.
        #[arg(long, value_name = "S")]
        max_seconds: Option<f64>,
    },
    /// List every rig whose bridge is on the Zenoh network: its monitor's state, counters and
    /// newest alarm.
    Fleet {
        /// A Zenoh endpoint to connect to.
        #[arg(long, value_name = "ENDPOINT")]
        zenoh: String,
        /// How long to wait for the rigs' answers, ms.
        #[arg(long, value_name = "MS", default_value_t = 500)]
        timeout_ms: u64,
        /// Keep listing (about every 0.2 s); a rig whose bridge leaves stays listed as gone.
        #[arg(long)]
        follow: bool,
        /// With --follow, stop after this many seconds.
        #[arg(long, value_name = "S")]
        max_seconds: Option<f64>,
    },
}

/// `sabir-bridge run`.
#[derive(Debug, clap::Args)]
struct RunArgs {
    #[command(flatten)]
    config: ConfigArgs,
    /// Serve the metrics on this address and port, overriding `bridge.metrics-listen` (port 0:
    /// one the system chooses, printed at start; "" serves none).
    #[arg(long, value_name = "ADDR")]
    metrics_listen: Option<String>,
    /// Name the rig in what the bridge serves, overriding `bridge.rig`.
    #[arg(long)]
    rig: Option<String>,
    /// The key file the monitor's heartbeat and alarms are verified with, overriding
    /// `security.key-file` (without one they are passed on unverified, and the metrics say so).
    #[arg(long, value_name = "FILE")]
    key_file: Option<std::path::PathBuf>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    max_seconds: Option<f64>,
}

/// The rows of the exit-code table this binary uses (listed under `--help`).
pub const EXIT_CODES: [Exit; 5] = [
    Exit::Success,
    Exit::BadCommandLine,
    Exit::BadConfig,
    Exit::IpcSetup,
    Exit::IpcRuntime,
];

fn execute(cli: Cli) -> Result<(), BridgeError> {
    match cli.command {
        Command::Watch {
            zenoh,
            rig,
            max_seconds,
        } => crate::remote::watch(
            &zenoh,
            rig.as_deref(),
            &StopFlag::from_signals(),
            max_seconds,
        ),
        Command::Fleet {
            zenoh,
            timeout_ms,
            follow,
            max_seconds,
        } => crate::remote::fleet(
            &zenoh,
            std::time::Duration::from_millis(timeout_ms),
            follow,
            &StopFlag::from_signals(),
            max_seconds,
        ),
        Command::PrintConfig(args) => {
            sabir_protocol::out!("{}", args.load()?.effective_toml());
            Ok(())
        }
        Command::Run(args) => {
            // The overrides go through the configuration's own validation.
            let loaded = sabir_config::load_with_overrides(args.config.config.as_deref(), |raw| {
                if let Some(prefix) = &args.config.prefix {
                    raw.ipc.prefix = prefix.clone();
                }
                if let Some(listen) = &args.metrics_listen {
                    raw.bridge.metrics_listen = listen.clone();
                }
                if let Some(rig) = &args.rig {
                    raw.bridge.rig = rig.clone();
                }
                if let Some(key) = &args.key_file {
                    raw.security.key_file = key.display().to_string();
                }
            })?;
            init_logging();
            let stop = StopFlag::from_signals();
            run(
                &loaded.config,
                &stop,
                &RunOptions {
                    max_seconds: args.max_seconds,
                },
            )
        }
    }
}

/// Parses the command line (exit 1 when it is bad), runs the bridge, and maps a failure to its
/// exit code.
pub fn main() -> ExitCode {
    let cli: Cli = match parse_command_line(&EXIT_CODES) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    exit_with("sabir-bridge", execute(cli), BridgeError::exit_code)
}
