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
use super::run::run;
use super::watch::watch;
use crate::sabir_schema::sabir_schema;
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
            })?;
            let cfg = loaded.config.clone();
            let bytes =
                std::fs::read(&model).map_err(|source| models::file::ModelFileError::Io {
                    path: model.clone(),
                    source,
                })?;
            let m = models::file::decode(&bytes, Some(&sabir_schema())).map_err(|e| {
                models::file::ModelFileError::InFile {
                    path: model.clone(),
                    source: Box::new(e),
                }
            })?;
            let hash = u64::from(models::file::crc32(&bytes)) << 32 | bytes.len() as u64;
            let identity = format!("{} {:016x} ({} bytes)", model.display(), hash, bytes.len());
            let stop = StopFlag::from_signals();
            run(&cfg, &loaded.effective_toml(), m, &identity, hash, &stop)?;
            Ok(())
        }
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
