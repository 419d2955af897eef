//! Command-line interface of `models`.
//!
//! Exit codes: 0 success; 1 bad command line; 2 bad configuration; 3 a model file could not be
//! read or written (or is corrupt); 4 training failed.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand, ValueEnum};
use models::calibration::calibrate;
use models::tree::{TreeNode, TreeSettings};
use models::{Cpd, DbnModel, ModelKind, SearchSettings, file};
use sabir_protocol::runtime::{exit_with, init_logging};
use tracing::info;

use crate::evaluate::r2;
use crate::sabir::{SimulationOracle, simulate_normal};

/// Train and inspect DBN models of the SABiR's hardware and software state.
#[derive(Debug, Parser)]
#[command(name = "models", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum KindArg {
    /// All variables, one step.
    Hs,
    /// All variables, ten steps.
    Hs10,
    /// Parameters and hardware only.
    Hwonly,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train a model on normal trajectories simulated in closed loop (plant + controller).
    Train {
        /// Configuration file (the built-in defaults if not given).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Number of normal trajectories to simulate for training.
        #[arg(long, value_name = "N")]
        simulate: usize,
        /// Held-out normal trajectories (another seed) for the r² report and the threshold.
        #[arg(long, default_value_t = 20)]
        held_out: usize,
        /// Bound on the probability that a normal run raises any alarm (calibration).
        #[arg(long, default_value_t = 0.05)]
        beta: f64,
        /// Smoothing window of the score, transitions.
        #[arg(long, default_value_t = 50)]
        window: usize,
        /// Which model.
        #[arg(long, value_enum)]
        model: KindArg,
        /// Where to write the model file.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Seed of the simulated data.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Candidate-set size per variable (Sparse Candidate k).
        #[arg(long, default_value_t = 12)]
        candidates: usize,
        /// Parent limit per variable.
        #[arg(long, default_value_t = 6)]
        max_parents: usize,
        /// Worker threads for the simulation.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Try a model tree for every variable whose linear training r² is below this (1 for all,
        /// 0 for none); held-out pruning keeps a tree only where it helps.
        #[arg(long, default_value_t = 0.9999)]
        tree_r2_below: f64,
        /// Transitions a tree is grown on (and pruned on), at most.
        #[arg(long, default_value_t = 40_000)]
        tree_rows: usize,
        /// Disable the simulator as oracle for tree nodes short of rows.
        #[arg(long)]
        no_oracle: bool,
        /// Most parents of a tree leaf, chosen per leaf (0: the CPD's parents).
        #[arg(long, default_value_t = TreeSettings::default().leaf_parents)]
        leaf_parents: usize,
        /// Log-likelihood gain per ln(rows) a leaf parent must bring.
        #[arg(long, default_value_t = TreeSettings::default().leaf_penalty)]
        leaf_penalty: f64,
    },
    /// Print the effective configuration (used by `train`'s simulation) and exit.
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

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error(transparent)]
    Config(#[from] sabir_config::ConfigError),
    #[error(transparent)]
    File(#[from] file::ModelFileError),
    #[error(transparent)]
    Train(#[from] models::TrainError),
}

impl CliError {
    fn exit_code(&self) -> u8 {
        match self {
            CliError::Config(_) => 2,
            CliError::File(_) => 3,
            CliError::Train(_) => 4,
        }
    }
}

fn execute(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::PrintConfig { config } => {
            print!(
                "{}",
                sabir_config::load_or_default(config.as_deref())?.effective_toml()
            );
            Ok(())
        }
        Command::Train {
            config,
            simulate,
            held_out,
            beta,
            window,
            model,
            out,
            seed,
            candidates,
            max_parents,
            threads,
            tree_r2_below,
            tree_rows,
            no_oracle,
            leaf_parents,
            leaf_penalty,
        } => {
            let loaded = sabir_config::load_or_default(config.as_deref())?;
            let kind = match model {
                KindArg::Hs => ModelKind::Hs,
                KindArg::Hs10 => ModelKind::Hs10,
                KindArg::Hwonly => ModelKind::HwOnly,
            };
            let t0 = Instant::now();
            info!(
                trajectories = simulate,
                seed, "simulating normal training trajectories"
            );
            let train = simulate_normal(&loaded.config, simulate, seed, threads);
            let t_sim = t0.elapsed();
            let settings = SearchSettings {
                candidates,
                max_parents,
                ..SearchSettings::default()
            };
            let t1 = Instant::now();
            let mut m = DbnModel::train(&train, kind, &settings)?;
            let validation = simulate_normal(
                &loaded.config,
                (simulate / 4).max(2),
                seed ^ 0x00BA_D5EE_D000,
                threads,
            );
            let mut oracle =
                SimulationOracle::new(&loaded.config, kind.lag(), seed ^ 0x0000_0A7C_1E00);
            let oracle_ref: Option<&mut dyn models::tree::Oracle> =
                if no_oracle { None } else { Some(&mut oracle) };
            let trees = m.grow_trees(
                &train,
                &validation,
                &TreeSettings {
                    leaf_parents,
                    leaf_penalty,
                    ..TreeSettings::default()
                },
                tree_r2_below,
                tree_rows,
                oracle_ref,
            );
            let t_train = t1.elapsed();
            m.manifest.source = "simulation".into();
            m.manifest.seed = seed;
            m.manifest.note = format!("config {}; normal insert tasks", loaded.origin.display());
            let held_seed = seed ^ 0x005E_ED0F_7E57;
            let test = simulate_normal(&loaded.config, held_out, held_seed, threads);
            let cal = calibrate(
                &m,
                &test,
                window,
                beta,
                &format!("{held_out} simulated normal runs, seed {held_seed}"),
            );
            let calibration_line = format!(
                "  threshold {:.2} nats (smoothed over {window}) from {} held-out runs: P(false alarm per normal run) <= {beta}{}",
                cal.threshold,
                cal.runs,
                if cal.bound_holds {
                    ""
                } else {
                    " NOT guaranteed (too few runs for this beta)"
                }
            );
            m.calibration = Some(cal);
            file::save(&m, &out)?;
            let fit = r2(&m, &test, 20_000);
            let parents: Vec<usize> = m
                .cpds
                .iter()
                .flatten()
                .filter_map(|c| c.linear())
                .map(|c| c.parents.len())
                .collect();
            println!("model {} written to {}", kind.name(), out.display());
            println!(
                "  training: {} trajectories, {} transitions; simulation {:.1} s, fit {:.1} s; {} Sparse Candidate rounds",
                train.trajectories.len(),
                m.training_transitions,
                t_sim.as_secs_f64(),
                t_train.as_secs_f64(),
                m.rounds.len()
            );
            println!(
                "  {trees} model trees kept after pruning; the oracle simulated {} extra trajectories",
                oracle.trajectories()
            );
            println!(
                "  {} linear CPDs, parents per variable: mean {:.1}, max {}",
                parents.len(),
                parents.iter().sum::<usize>() as f64 / parents.len().max(1) as f64,
                parents.iter().max().unwrap_or(&0)
            );
            println!(
                "  held-out r² on {} transitions of {} normal trajectories: hardware {:.4}, software {:.4}, all {:.4} (persistence baseline, all: {:.4})",
                fit.transitions,
                test.trajectories.len(),
                fit.hardware,
                fit.software,
                fit.all,
                fit.persistence_all
            );
            for group in [models::Group::Hardware, models::Group::Software] {
                let mut worst: Vec<(f64, &str)> = fit
                    .per_variable
                    .iter()
                    .zip(&m.schema.variables)
                    .filter(|(r, v)| r.is_finite() && v.group == group)
                    .map(|(r, v)| (*r, v.name.as_str()))
                    .collect();
                worst.sort_by(|a, b| a.0.total_cmp(&b.0));
                let listed: Vec<String> = worst
                    .iter()
                    .take(8)
                    .map(|(r, n)| format!("{n} {r:.4}"))
                    .collect();
                if !listed.is_empty() {
                    println!("  lowest held-out r², {group:?}: {}", listed.join(", "));
                }
            }
            println!("{calibration_line}");
            Ok(())
        }
        Command::Inspect { file: path, json } => {
            let m = file::load(&path, None)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&m).expect("a model serializes to JSON")
                );
                return Ok(());
            }
            println!(
                "model {} (lag {}), schema {:016x} of {} variables",
                m.kind.name(),
                m.lag(),
                m.schema.hash(),
                m.schema.len()
            );
            println!(
                "trained on {} transitions of {} trajectories from {} (seed {}): {}",
                m.training_transitions,
                m.manifest.trajectories,
                m.manifest.source,
                m.manifest.seed,
                m.manifest.note
            );
            match &m.calibration {
                Some(c) => println!(
                    "threshold {:.3} (window {}, beta {}, {} runs{}) from {}",
                    c.threshold,
                    c.window,
                    c.beta,
                    c.runs,
                    if c.bound_holds {
                        ""
                    } else {
                        ", bound not guaranteed"
                    },
                    c.source
                ),
                None => println!("not calibrated"),
            }
            for r in &m.rounds {
                println!(
                    "  round {}: log-likelihood {:.1}, {} parent sets changed",
                    r.round, r.log_likelihood, r.changed
                );
            }
            let name = |p: u16| m.schema.variables[p as usize].name.as_str();
            for (v, cpd) in m.schema.variables.iter().zip(&m.cpds) {
                match cpd {
                    None => println!("  {:<28} {:?}: not predicted", v.name, v.group),
                    Some(Cpd::Linear(c)) => {
                        let names: Vec<&str> = c.parents.iter().map(|&p| name(p)).collect();
                        println!(
                            "  {:<28} {:?}: linear-Gaussian, sigma {:.3e} {}, train r² {:.5}, parents {}",
                            v.name,
                            v.group,
                            c.sigma,
                            v.unit,
                            c.train_r2,
                            names.join(", ")
                        );
                    }
                    Some(Cpd::Tree(t)) => {
                        let tests: Vec<String> = t
                            .nodes
                            .iter()
                            .filter_map(|n| match n {
                                TreeNode::Split { var, threshold, .. } => {
                                    Some(format!("{} <= {threshold:.4}", name(*var)))
                                }
                                TreeNode::Leaf(_) => None,
                            })
                            .collect();
                        println!(
                            "  {:<28} {:?}: model tree, {} leaves, tests {}",
                            v.name,
                            v.group,
                            t.leaves(),
                            tests.join("; ")
                        );
                    }
                }
            }
            Ok(())
        }
    }
}

/// Parses the command line, runs the command, and maps a failure to its exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
    exit_with("models", execute(cli), CliError::exit_code)
}
