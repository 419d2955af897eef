//! `models train`: trains HS, HS10 or HWOnly on simulated trajectories (`--simulate N`, streamed
//! from the closed-loop simulation, no files) or on a dataset directory (`--data DIR`, from
//! `models generate` or a real robot's recordings), calibrates the threshold on held-out normal
//! runs, writes the model file and prints a summary.
//!
//! Which trajectories play which role:
//!
//! | source | training | tree pruning | held-out r² and threshold | oracle |
//! |---|---|---|---|---|
//! | `--simulate N` | N normal runs (seed S) | N/4 normal runs (another seed) | `--held-out` normal runs (a third seed) | the simulator |
//! | `--data DIR` | 80 % of the normal runs and every event run (the paper trains on data with 1.25 % A&A) | 10 % of the normal runs | the other 10 % of the normal runs | none: a node short of rows becomes a leaf |

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clap::{Args, ValueEnum};
use models::calibration::calibrate;
use models::model::{OracleFactory, TreeGrowth};
use models::tree::{Oracle, TreeSettings};
use models::{Dataset, DbnModel, Group, ModelKind, SearchSettings, file};
use sabir_config::LoadedConfig;
use tracing::info;

use crate::cli::CliError;
use crate::dataset_dir::{self, Split};
use crate::evaluate::r2;
use crate::events::RunKind;
use crate::sabir::{SimulationOracle, simulate_normal};

/// Which model to train.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum KindArg {
    /// All variables, one step.
    Hs,
    /// All variables, ten steps.
    Hs10,
    /// Parameters and hardware only.
    Hwonly,
}

impl From<KindArg> for ModelKind {
    fn from(k: KindArg) -> Self {
        match k {
            KindArg::Hs => ModelKind::Hs,
            KindArg::Hs10 => ModelKind::Hs10,
            KindArg::Hwonly => ModelKind::HwOnly,
        }
    }
}

/// Arguments of `models train`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["simulate", "data"])))]
pub struct TrainArgs {
    /// Configuration file (the built-in defaults if not given).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Number of normal trajectories to simulate for training (streamed, no files).
    #[arg(long, value_name = "N")]
    simulate: Option<usize>,
    /// A dataset directory written by `models generate` (or recordings of a real robot).
    #[arg(long, value_name = "DIR")]
    data: Option<PathBuf>,
    /// With `--simulate`: held-out normal trajectories (another seed) for the r² report and the
    /// threshold.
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
    /// Worker threads for the simulation and the fit.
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
}

/// Training, pruning and held-out data, and where they came from.
struct Sources {
    train: Dataset,
    validation: Dataset,
    held_out: Dataset,
    source: String,
    note: String,
    held_out_note: String,
    events_in_training: usize,
}

fn simulated(args: &TrainArgs, n: usize, loaded: &LoadedConfig) -> Result<Sources, CliError> {
    let c = &loaded.config;
    let t = args.threads;
    info!(
        trajectories = n,
        seed = args.seed,
        "simulating normal training trajectories"
    );
    let train = simulate_normal(c, n, args.seed, t, "training runs")?;
    let validation = simulate_normal(
        c,
        (n / 4).max(2),
        args.seed ^ 0x00BA_D5EE_D000,
        t,
        "pruning runs",
    )?;
    let held_seed = args.seed ^ 0x005E_ED0F_7E57;
    let held_out = simulate_normal(c, args.held_out, held_seed, t, "held-out runs")?;
    Ok(Sources {
        train,
        validation,
        held_out,
        source: "simulation".into(),
        note: format!("config {}; normal insert tasks", loaded.origin.display()),
        held_out_note: format!("{} simulated normal runs, seed {held_seed}", args.held_out),
        events_in_training: 0,
    })
}

fn from_directory(dir: &std::path::Path) -> Result<Sources, CliError> {
    let manifest = dataset_dir::read_manifest(dir)?;
    let runs = dataset_dir::read_runs(dir, &manifest, |_| true)?;
    let events_in_training = runs
        .iter()
        .filter(|r| r.entry.kind != RunKind::Normal)
        .count();
    let held_out = dataset_dir::split(&runs, Split::HeldOut);
    Ok(Sources {
        train: dataset_dir::split(&runs, Split::Train),
        validation: dataset_dir::split(&runs, Split::Validation),
        held_out_note: format!(
            "{} normal runs of {} (every 10th)",
            held_out.trajectories.len(),
            dir.display()
        ),
        held_out,
        source: format!("recordings in {}", dir.display()),
        note: format!(
            "dataset seed {}, made by `{}`; {} runs",
            manifest.seed,
            manifest.created_by,
            manifest.runs.len()
        ),
        events_in_training,
    })
}

/// Runs `models train`.
pub fn train(args: TrainArgs) -> Result<(), CliError> {
    let loaded = sabir_config::load_or_default(args.config.as_deref())?;
    let kind = ModelKind::from(args.model);
    let t0 = Instant::now();
    let src = match (&args.data, args.simulate) {
        (Some(dir), _) => from_directory(dir)?,
        (None, Some(n)) => simulated(&args, n, &loaded)?,
        (None, None) => unreachable!("clap requires a source"),
    };
    let t_data = t0.elapsed();
    let settings = SearchSettings {
        candidates: args.candidates,
        max_parents: args.max_parents,
        threads: args.threads,
        ..SearchSettings::default()
    };
    let t1 = Instant::now();
    let mut m = DbnModel::train(&src.train, kind, &settings)?;
    let t_structure = t1.elapsed();
    let oracle_runs = Arc::new(AtomicU64::new(0));
    let use_oracle = !args.no_oracle && args.data.is_none();
    if args.data.is_some() {
        info!("training from recordings: no oracle, a tree node short of rows becomes a leaf");
    }
    let make_oracle = |variable: usize| -> Box<dyn Oracle + Send> {
        Box::new(SimulationOracle::new(
            &loaded.config,
            kind.lag(),
            args.seed ^ 0x0A7C_1E00 ^ ((variable as u64) << 32),
            oracle_runs.clone(),
        ))
    };
    let growth = TreeGrowth {
        tree: TreeSettings {
            leaf_parents: args.leaf_parents,
            leaf_penalty: args.leaf_penalty,
            ..TreeSettings::default()
        },
        r2_below: args.tree_r2_below,
        max_rows: args.tree_rows,
        threads: args.threads,
    };
    let trees = m.grow_trees(
        &src.train,
        &src.validation,
        &growth,
        use_oracle.then_some(&make_oracle as &OracleFactory<'_>),
    );
    let t_fit = t1.elapsed();
    m.manifest.source = src.source.clone();
    m.manifest.seed = args.seed;
    m.manifest.note = src.note.clone();
    let cal = calibrate(
        &m,
        &src.held_out,
        args.window,
        args.beta,
        &src.held_out_note,
    );
    let calibration_line = format!(
        "  threshold {:.2} nats (smoothed over {}) from {} held-out runs: P(false alarm per normal run) <= {}{}",
        cal.threshold,
        args.window,
        cal.runs,
        args.beta,
        if cal.bound_holds {
            ""
        } else {
            " NOT guaranteed (too few runs for this beta)"
        }
    );
    m.calibration = Some(cal);
    file::save(&m, &args.out)?;
    let fit = r2(&m, &src.held_out, 20_000);
    let parents: Vec<usize> = m
        .cpds
        .iter()
        .flatten()
        .filter_map(|c| c.linear())
        .map(|c| c.parents.len())
        .collect();
    println!("model {} written to {}", kind.name(), args.out.display());
    println!(
        "  training: {} trajectories ({} with events), {} transitions from {}",
        src.train.trajectories.len(),
        src.events_in_training,
        m.training_transitions,
        src.source
    );
    println!(
        "  time: data {:.1} s, moments and Sparse Candidate {:.1} s ({} rounds), trees {:.1} s, on {} threads",
        t_data.as_secs_f64(),
        t_structure.as_secs_f64(),
        m.rounds.len(),
        (t_fit - t_structure).as_secs_f64(),
        args.threads
    );
    println!(
        "  {trees} model trees kept after pruning; the oracle simulated {} extra trajectories",
        oracle_runs.load(Ordering::Relaxed)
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
        src.held_out.trajectories.len(),
        fit.hardware,
        fit.software,
        fit.all,
        fit.persistence_all
    );
    for group in [Group::Hardware, Group::Software] {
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
