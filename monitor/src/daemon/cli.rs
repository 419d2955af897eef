//! Command-line interface of `monitor`.
//!
//! Exit codes: 0 success; 1 bad command line; 2 bad configuration; 3 model file missing, corrupt,
//! of another schema or not calibrated; 4 IPC set-up failed; 5 another monitor already runs on
//! this prefix; 6 IPC failed while running.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use sabir_config::LoadedConfig;
use sabir_protocol::exit::Exit;
use sabir_protocol::runtime::{StopFlag, exit_with, init_logging, parse_command_line};

use super::DaemonError;
use super::loaded_model::load_model;
use super::run::run;
use super::watch::watch;
use sabir_daemon_kit::ConfigArgs;

/// The online safety monitor: scores every transition of the robot against a trained DBN and
/// publishes alarms, status and a heartbeat over iceoryx2.
#[derive(Debug, Parser)]
#[command(name = "monitor", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the monitor on `<prefix>/plant/hardware` and `<prefix>/controller/software`.
    Run {
        #[command(flatten)]
        config: ConfigArgs,
        /// The model file (from `models train`).
        #[arg(long, value_name = "FILE")]
        model: PathBuf,
        /// Detection threshold in nats, overriding the model's calibrated one.
        #[arg(long)]
        threshold: Option<f64>,
        /// Directory for incident files, overriding `monitor.incident-dir`.
        #[arg(long, value_name = "DIR")]
        incident_dir: Option<PathBuf>,
        /// The key file the heartbeat and alarms are signed with, overriding
        /// `security.key-file`.
        #[arg(long, value_name = "FILE")]
        key_file: Option<PathBuf>,
        /// Record the whole session (every scored state, its scores, the plans, the alarms)
        /// into a new file in this directory, overriding `monitor.record-dir`.
        #[arg(long, value_name = "DIR")]
        record_dir: Option<PathBuf>,
    },
    /// Run a recording (a session file of `monitor run`, a run of `models generate`, an
    /// incident file) through the monitor's scoring and alarm logic, offline: prints every
    /// alarm decision and writes the incident files the daemon would have written.
    Replay {
        /// The recording (MCAP).
        recording: PathBuf,
        #[command(flatten)]
        config: ConfigArgs,
        /// The model file; by default the one a session file names.
        #[arg(long, value_name = "FILE")]
        model: Option<PathBuf>,
        /// Detection threshold in nats, overriding the model's calibrated one.
        #[arg(long)]
        threshold: Option<f64>,
        /// Write incident files into this directory (none by default).
        #[arg(long, value_name = "DIR")]
        incident_dir: Option<PathBuf>,
        /// Write the replay's states, scores, plans and alarms to this MCAP file.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Print alarms as they arrive and a live status line.
    Watch {
        #[command(flatten)]
        config: ConfigArgs,
        /// Stop after this many seconds.
        #[arg(long)]
        max_seconds: Option<f64>,
    },
    /// Print the effective configuration and exit.
    PrintConfig(ConfigArgs),
    /// Write a new random key for `security.key-file` (mode 0600; never over an existing file).
    Keygen {
        /// Where to write it.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
    },
}

fn load(args: &ConfigArgs) -> Result<LoadedConfig, DaemonError> {
    Ok(sabir_config::load_with_prefix(
        args.config.as_deref(),
        args.prefix.as_deref(),
    )?)
}

fn execute(cli: Cli) -> Result<(), DaemonError> {
    match cli.command {
        Command::PrintConfig(args) => {
            sabir_protocol::out!("{}", load(&args)?.effective_toml());
            Ok(())
        }
        Command::Keygen { out } => {
            sabir_protocol::auth::StreamKey::generate(&out)?;
            sabir_protocol::outln!("key written to {} (mode 0600)", out.display());
            Ok(())
        }
        Command::Run {
            config,
            model,
            threshold,
            incident_dir,
            key_file,
            record_dir,
        } => {
            // The overrides are validated like the file's values (a NaN threshold is refused).
            let loaded = sabir_config::load_with_overrides(config.config.as_deref(), |raw| {
                if let Some(prefix) = &config.prefix {
                    raw.ipc.prefix = prefix.clone();
                }
                if threshold.is_some() {
                    raw.monitor.threshold = threshold;
                }
                if let Some(dir) = &incident_dir {
                    raw.monitor.incident_dir = dir.display().to_string();
                }
                if let Some(key) = &key_file {
                    raw.security.key_file = key.display().to_string();
                }
                if let Some(dir) = &record_dir {
                    raw.monitor.record_dir = dir.display().to_string();
                }
            })?;
            let cfg = loaded.config.clone();
            let model = load_model(&model)?;
            let stop = StopFlag::from_signals();
            run(&cfg, &loaded.effective_toml(), model, &stop)?;
            Ok(())
        }
        Command::Replay {
            recording,
            config,
            model,
            threshold,
            incident_dir,
            out,
        } => super::replay_cli::replay_command(
            &recording,
            &config,
            model.as_deref(),
            threshold,
            incident_dir,
            out,
        ),
        Command::Watch {
            config,
            max_seconds,
        } => {
            let loaded = load(&config)?;
            let stop = StopFlag::from_signals();
            watch(&loaded.config, &stop, max_seconds)
        }
    }
}

/// Parses the command line (exit 1 when it is bad), runs the command, and maps a failure to its
/// exit code.
pub fn main() -> ExitCode {
    let cli: Cli = match parse_command_line(&EXIT_CODES) {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    init_logging();
    exit_with("monitor", execute(cli), DaemonError::exit_code)
}

/// The rows of the exit-code table this binary uses (listed under `--help`).
pub const EXIT_CODES: [Exit; 7] = [
    Exit::Success,
    Exit::BadCommandLine,
    Exit::BadConfig,
    Exit::BadModel,
    Exit::IpcSetup,
    Exit::RoleTaken,
    Exit::IpcRuntime,
];
