//! The command line: `sabir-bridge run [--config FILE] [--prefix P] [--metrics-listen ADDR]
//! [--rig NAME] [--key-file FILE] [--max-seconds S]`,
//! `sabir-bridge print-config`, and on other hosts `sabir-bridge watch|fleet --zenoh ENDPOINT`
//! `sabir-bridge command --zenoh ENDPOINT --rig R stop|resume|retract|abort` and
//! `sabir-bridge router --listen ENDPOINT [--allow-rig/--allow-read/--allow-command CN]` (each with `--tls-ca --tls-cert --tls-key` for
//! `tls/` endpoints).

use std::process::ExitCode;

use clap::Parser;
use sabir_config::TlsFiles;
use sabir_daemon_kit::config_args::ConfigArgs;
use sabir_protocol::exit::Exit;
use sabir_protocol::runtime::{StopFlag, exit_with, init_logging_quieting, parse_command_line};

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
        /// A Zenoh endpoint to connect to: a bridge in peer mode or a router (`tls/host:port`,
        /// or `tcp/host:port` on a closed network).
        #[arg(long, value_name = "ENDPOINT")]
        zenoh: String,
        #[command(flatten)]
        tls: TlsArgs,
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
        #[command(flatten)]
        tls: TlsArgs,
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
    /// Send one operator command to a rig whose bridge takes them (`bridge.zenoh-commands`),
    /// signed with --tls-cert and --tls-key for that rig, now, once, and print its delegator's
    /// answer and who the bridge took as the signer (exit 7 when the delegator refuses, 8 when
    /// nothing answers or the bridge does not take the signature).
    #[command(name = "command")]
    Operate {
        /// A Zenoh endpoint to connect to.
        #[arg(long, value_name = "ENDPOINT")]
        zenoh: String,
        #[command(flatten)]
        tls: TlsArgs,
        /// The rig, by name (a command goes to one rig).
        #[arg(long)]
        rig: String,
        /// How long to wait for the answer, ms.
        #[arg(long, value_name = "MS", default_value_t = 3000)]
        timeout_ms: u64,
        /// What to do: `stop` (halt now), or after a halt `resume`, `retract` or `abort`.
        #[arg(value_parser = ["stop", "resume", "retract", "abort"])]
        command: String,
    },
    /// Route Zenoh between hosts (rigs' bridges in client mode, watchers, fleet listings) until
    /// stopped: for a lab without a zenohd.
    Router {
        /// An endpoint to listen on (repeatable), e.g. `tls/0.0.0.0:7447`.
        #[arg(long, value_name = "ENDPOINT", required = true)]
        listen: Vec<String>,
        #[command(flatten)]
        tls: TlsArgs,
        #[command(flatten)]
        access: RouterAccessArgs,
        /// Stop after this many seconds.
        #[arg(long, value_name = "S")]
        max_seconds: Option<f64>,
    },
}

/// Who may do what through the router, by certificate common name. With any name given, a
/// certificate named in no list reads and sends nothing.
#[derive(Debug, clap::Args)]
struct RouterAccessArgs {
    /// A rig's bridge (publishes, answers queries); repeatable.
    #[arg(long, value_name = "CN")]
    allow_rig: Vec<String>,
    /// A reader (watch, fleet, incident store); repeatable.
    #[arg(long, value_name = "CN")]
    allow_read: Vec<String>,
    /// A reader that may also send operator commands; repeatable.
    #[arg(long, value_name = "CN")]
    allow_command: Vec<String>,
}

/// The certificates of a `tls/` endpoint: this end's and the CA the far end's must be signed
/// by (PEM files; all three or none).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct TlsArgs {
    /// The CA the far end's certificate must be signed by.
    #[arg(long, value_name = "FILE", requires_all = ["tls_cert", "tls_key"])]
    tls_ca: Option<std::path::PathBuf>,
    /// This end's certificate, signed by a CA the far end trusts.
    #[arg(long, value_name = "FILE", requires_all = ["tls_ca", "tls_key"])]
    tls_cert: Option<std::path::PathBuf>,
    /// This end's private key (readable by its owner only).
    #[arg(long, value_name = "FILE", requires_all = ["tls_ca", "tls_cert"])]
    tls_key: Option<std::path::PathBuf>,
}

impl TlsArgs {
    /// The three files, when all were given.
    pub fn files(&self) -> Option<TlsFiles> {
        match (&self.tls_ca, &self.tls_cert, &self.tls_key) {
            (Some(ca), Some(cert), Some(key)) => Some(TlsFiles {
                ca: ca.clone(),
                cert: cert.clone(),
                key: key.clone(),
            }),
            _ => None,
        }
    }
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
    /// Serve the Foxglove WebSocket protocol on this address and port, overriding
    /// `bridge.foxglove-listen` (port 0: one the system chooses, printed at start; "" serves
    /// none).
    #[arg(long, value_name = "ADDR")]
    foxglove_listen: Option<String>,
    /// Let the Foxglove server listen on an address other hosts reach (it has no
    /// authentication), overriding `bridge.foxglove-allow-remote`; without it such an address is
    /// refused.
    #[arg(long)]
    foxglove_allow_remote: bool,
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
pub const EXIT_CODES: [Exit; 7] = [
    Exit::Success,
    Exit::BadCommandLine,
    Exit::BadConfig,
    Exit::IpcSetup,
    Exit::IpcRuntime,
    Exit::Refused,
    Exit::NoAnswer,
];

fn execute(cli: Cli) -> Result<(), BridgeError> {
    match cli.command {
        Command::Watch {
            zenoh,
            tls,
            rig,
            max_seconds,
        } => crate::remote::watch(
            &zenoh,
            tls.files().as_ref(),
            rig.as_deref(),
            &StopFlag::from_signals(),
            max_seconds,
        ),
        Command::Fleet {
            zenoh,
            tls,
            timeout_ms,
            follow,
            max_seconds,
        } => crate::remote::fleet(
            &zenoh,
            tls.files().as_ref(),
            std::time::Duration::from_millis(timeout_ms),
            follow,
            &StopFlag::from_signals(),
            max_seconds,
        ),
        Command::Router {
            listen,
            tls,
            access,
            max_seconds,
        } => crate::router::route(
            &listen,
            tls.files().as_ref(),
            crate::acl::AccessRules::for_router(
                &access.allow_rig,
                &access.allow_read,
                &access.allow_command,
            )?
            .as_ref(),
            &StopFlag::from_signals(),
            max_seconds,
        ),
        Command::Operate {
            zenoh,
            tls,
            rig,
            timeout_ms,
            command,
        } => crate::remote::command(
            &zenoh,
            tls.files().as_ref(),
            &rig,
            crate::network_command::NetworkCommand::from_name(&command)
                .expect("clap admits only the four names"),
            std::time::Duration::from_millis(timeout_ms),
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
                if let Some(listen) = &args.foxglove_listen {
                    raw.bridge.foxglove_listen = listen.clone();
                }
                if args.foxglove_allow_remote {
                    raw.bridge.foxglove_allow_remote = true;
                }
                if let Some(rig) = &args.rig {
                    raw.bridge.rig = rig.clone();
                }
                if let Some(key) = &args.key_file {
                    raw.security.key_file = key.display().to_string();
                }
            })?;
            init_logging_quieting(&crate::foxglove_live::QUIET_LOG_TARGETS);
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
