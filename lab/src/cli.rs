//! Command-line interface of `models`. Exit codes: the one table of `sabir_protocol::exit`, by
//! [`CliError::exit_code`].

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use sabir_protocol::exit::Exit;
use sabir_protocol::runtime::{exit_with, init_logging, parse_command_line};

use crate::error::CliError;
use crate::eval::{EvalArgs, eval};
use crate::generate::{GenerateArgs, generate};
use crate::inspect::inspect;
use crate::plot_incident::{PlotIncidentArgs, plot_incident};
use crate::train::{TrainArgs, train};

/// Generate datasets, train and inspect DBN models of the SABiR's hardware and software state.
#[derive(Debug, Parser)]
#[command(name = "models", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate normal and event runs and write them as MCAP recordings with a manifest.
    Generate(GenerateArgs),
    /// Train a model on simulated trajectories or on a dataset directory.
    Train(TrainArgs),
    /// Evaluate models as the paper does (r², detection and prediction ROC, lead times) and at
    /// their deployable thresholds; writes a report, figures and raw scores.
    Eval(EvalArgs),
    /// Plot a monitor incident file: smoothed NLL, threshold, alarm, onset, named variables.
    PlotIncident(PlotIncidentArgs),
    /// Print the effective configuration (used by the simulations) and exit.
    PrintConfig {
        /// Configuration file (the built-in defaults if not given).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
    },
    /// Print a model file's kind, schema, parents per variable and training data.
    Inspect {
        /// The model file.
        file: PathBuf,
        /// Every CPD's parameters as JSON.
        #[arg(long)]
        json: bool,
    },
}

fn execute(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Generate(args) => generate(args),
        Command::Train(args) => train(args),
        Command::Eval(args) => eval(args),
        Command::PlotIncident(args) => plot_incident(args).map(|_| ()),
        Command::PrintConfig { config } => {
            sabir_protocol::out!(
                "{}",
                sabir_config::load_or_default(config.as_deref())?.effective_toml()
            );
            Ok(())
        }
        Command::Inspect { file, json } => Ok(inspect(&file, json)?),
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
    exit_with("models", execute(cli), CliError::exit_code)
}

/// The rows of the exit-code table this binary uses (listed under `--help`).
pub const EXIT_CODES: [Exit; 7] = [
    Exit::Success,
    Exit::BadCommandLine,
    Exit::BadConfig,
    Exit::BadModel,
    Exit::TrainingFailed,
    Exit::Dataset,
    Exit::Simulation,
];
