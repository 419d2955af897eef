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
//!
//! Training and pruning runs are streamed: each is folded into the transition moments and a
//! strided sample (about `--tree-rows` transitions) as soon as it is simulated or read, so
//! memory does not grow with the number of runs. Held-out runs are simulated or read after
//! training and scored one at a time (their maxima set the threshold, a random sample gives r²).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use clap::{Args, ValueEnum};
use models::calibration::calibrate_maxima;
use models::lookahead::LookaheadFitter;
use models::model::{OracleFactory, TreeGrowth};
use models::parallel::parallel_map;
use models::stream::{TrainingInput, TrainingInputBuilder, TransitionSample};
use models::tree::{Oracle, TreeSettings};
use models::{DbnModel, Group, ModelKind, SearchSettings, file};
use monitor::tip_lookahead::FeatureSet;
use sabir_config::LoadedConfig;
use std::sync::Mutex;
use tracing::info;

use crate::dataset_dir::{self, Split};
use crate::error::CliError;
use crate::evaluate::r2_of_pairs;
use crate::events::{Progress, RunKind, simulate_runs, specs};
use crate::held_out::{HeldOut, held_out_pass};
use crate::lookahead;
use crate::sabir::{SimulationOracle, sabir_schema};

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
    /// Bound on the probability that a normal run raises any alarm (calibration); it holds
    /// when there are at least 1/beta − 1 held-out runs.
    #[arg(long, default_value_t = 0.01)]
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
    /// Ridge of every regression, relative to each parent's variance: larger values shrink the
    /// opposing weights of near-collinear parents, trading one-step fit for stable rollouts.
    #[arg(long, default_value_t = models::linear::DEFAULT_RIDGE)]
    ridge: f64,
    /// Write the model without a threshold when it cannot be calibrated (too few held-out runs)
    /// instead of failing. `monitor run` refuses such a model; it is for inspection and
    /// experiments only.
    #[arg(long)]
    uncalibrated: bool,
    /// Let software variables also condition on the same tick's hardware variables
    /// (intra-slice edges): the controller computes its software state from that tick's
    /// reading. Trees are not grown for such variables.
    #[arg(long)]
    intra_slice: bool,
}

/// Training, pruning and held-out data, and where they came from. Training and pruning data are
/// streamed into moments and samples; held-out runs are produced after training.
struct Sources {
    train: TrainingInput,
    validation: TransitionSample,
    held_out: HeldOut,
    source: String,
    note: String,
    held_out_note: String,
    events_in_training: usize,
    /// The tick period of the data, ns.
    period_ns: u64,
    /// The lookahead's training samples (simulated runs only: recordings hold no plans).
    lookahead: Option<LookaheadFitter>,
}

/// Rows of a typical normal run, for choosing sampling strides before the runs exist.
pub(crate) const ROWS_PER_RUN: usize = 20_000;

fn simulated(
    args: &TrainArgs,
    n: usize,
    loaded: &LoadedConfig,
    kind: ModelKind,
) -> Result<Sources, CliError> {
    let lag = kind.lag();
    let c = &loaded.config;
    let t = args.threads;
    let schema = sabir_schema();
    info!(
        trajectories = n,
        seed = args.seed,
        "simulating normal training trajectories"
    );
    let period_s = c.clock.period_ns as f64 * 1e-9;
    let set = FeatureSet::for_kind(kind);
    let stream = |count: usize,
                  seed: u64,
                  label: &str,
                  fitter: Option<&Mutex<LookaheadFitter>>|
     -> Result<TrainingInput, CliError> {
        let stride = TrainingInputBuilder::stride_for(count, ROWS_PER_RUN, args.tree_rows);
        let builder = TrainingInputBuilder::new(schema.clone(), lag, count, stride);
        simulate_runs(c, &specs(count, &[], seed), t, label, |i, run| {
            builder.add(i, &run.trajectory);
            if let Some(f) = fitter {
                let mut own = lookahead::fitter(set);
                lookahead::add_samples(&run, set, period_s, &mut own);
                f.lock().expect("no poison").merge(&own);
            }
        })?;
        Ok(builder.finish())
    };
    let fitter = Mutex::new(lookahead::fitter(set));
    let train = stream(n, args.seed, "training runs", Some(&fitter))?;
    let validation = stream(
        (n / 4).max(2),
        args.seed ^ 0x00BA_D5EE_D000,
        "pruning runs",
        None,
    )?;
    let held_seed = args.seed ^ 0x005E_ED0F_7E57;
    Ok(Sources {
        train,
        validation: validation.sample,
        held_out: HeldOut::Simulated {
            count: args.held_out,
            seed: held_seed,
        },
        source: "simulation".into(),
        note: format!("config {}; normal insert tasks", loaded.origin.display()),
        held_out_note: format!("{} simulated normal runs, seed {held_seed}", args.held_out),
        events_in_training: 0,
        period_ns: loaded.config.clock.period_ns,
        lookahead: Some(fitter.into_inner().expect("no poison")),
    })
}

fn from_directory(args: &TrainArgs, dir: &Path, lag: usize) -> Result<Sources, CliError> {
    let manifest = dataset_dir::read_manifest(dir)?;
    let schema = sabir_schema();
    let stream = |which: Split| -> Result<TrainingInput, CliError> {
        let runs = dataset_dir::runs_in(&manifest, which);
        let rows: usize = runs.iter().map(|(_, e)| e.rows).sum();
        let stride = rows.div_ceil(args.tree_rows.max(1)).max(1);
        let builder = TrainingInputBuilder::new(schema.clone(), lag, runs.len(), stride);
        let progress = Progress::new(&format!("reading {which:?} runs"), runs.len());
        let done = AtomicUsize::new(0);
        let results = parallel_map(runs.len(), args.threads, &|k| {
            let r = dataset_dir::read_run(dir, runs[k].1).map(|t| builder.add(k, &t));
            progress.show(done.fetch_add(1, Ordering::Relaxed) + 1);
            r
        });
        progress.finish();
        results.into_iter().collect::<Result<Vec<()>, _>>()?;
        Ok(builder.finish())
    };
    let train = stream(Split::Train)?;
    let validation = stream(Split::Validation)?;
    let held: Vec<dataset_dir::RunEntry> = dataset_dir::runs_in(&manifest, Split::HeldOut)
        .into_iter()
        .map(|(_, e)| e.clone())
        .collect();
    let events_in_training = dataset_dir::runs_in(&manifest, Split::Train)
        .iter()
        .filter(|(_, e)| e.kind != RunKind::Normal)
        .count();
    Ok(Sources {
        train,
        validation: validation.sample,
        held_out_note: format!(
            "{} normal runs of {} (every 10th)",
            held.len(),
            dir.display()
        ),
        held_out: HeldOut::Recorded {
            dir: dir.to_owned(),
            entries: held,
        },
        source: format!("recordings in {}", dir.display()),
        note: format!(
            "dataset seed {}, made by `{}`; {} runs",
            manifest.seed,
            manifest.created_by,
            manifest.runs.len()
        ),
        events_in_training,
        period_ns: manifest.period_ns,
        lookahead: None,
    })
}

/// Runs `models train`.
pub fn train(args: TrainArgs) -> Result<(), CliError> {
    let loaded = sabir_config::load_or_default(args.config.as_deref())?;
    if !(args.beta > 0.0 && args.beta < 1.0) {
        return Err(CliError::Usage(format!(
            "--beta must be in (0, 1), got {}",
            args.beta
        )));
    }
    if args.window == 0 {
        return Err(CliError::Usage("--window must be at least 1".into()));
    }
    let kind = ModelKind::from(args.model);
    let t0 = Instant::now();
    let src = match (&args.data, args.simulate) {
        (Some(dir), _) => from_directory(&args, dir, kind.lag())?,
        (None, Some(n)) => simulated(&args, n, &loaded, kind)?,
        (None, None) => unreachable!("clap requires a source"),
    };
    if src.held_out.count() == 0 && !args.uncalibrated {
        // Known before any training: say so now rather than after minutes of fitting.
        return Err(CliError::Calibration(format!(
            "no held-out normal runs to calibrate a threshold on; nothing was written to {} \
             (give more runs or --held-out N, or --uncalibrated for a model the monitor refuses)",
            args.out.display()
        )));
    }
    let t_data = t0.elapsed();
    let settings = SearchSettings {
        candidates: args.candidates,
        max_parents: args.max_parents,
        threads: args.threads,
        ridge: args.ridge,
        intra_slice: args.intra_slice,
        ..SearchSettings::default()
    };
    let t1 = Instant::now();
    let mut m = DbnModel::train_on(&src.train, kind, &settings)?;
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
            ridge: args.ridge,
            ..TreeSettings::default()
        },
        r2_below: args.tree_r2_below,
        max_rows: args.tree_rows,
        threads: args.threads,
    };
    let trees = m.grow_trees(
        &src.train.sample,
        &src.validation,
        &growth,
        use_oracle.then_some(&make_oracle as &OracleFactory<'_>),
    );
    let t_fit = t1.elapsed();
    m.manifest.source = src.source.clone();
    m.manifest.seed = args.seed;
    m.manifest.note = src.note.clone();
    m.tick_period_ns = src.period_ns;
    m.lookahead = match &src.lookahead {
        Some(fitter) => Some(
            lookahead::fit(FeatureSet::for_kind(kind), fitter).map_err(|e| {
                CliError::Calibration(format!(
                    "the lookahead predictor cannot be fitted: {e}; nothing was written to {}",
                    args.out.display()
                ))
            })?,
        ),
        None => {
            info!(
                "recordings hold no plans: no lookahead predictor (prediction off for this model)"
            );
            None
        }
    };
    let held = held_out_pass(&m, &src.held_out, &loaded, args.window, args.threads)?;
    let held_sample = held.sample;
    let lookahead_line = lookahead::calibrate(
        &mut m,
        &held.lookahead_maxima,
        args.beta,
        &src.held_out_note,
    );
    let cal = calibrate_maxima(held.maxima, args.window, args.beta, &src.held_out_note);
    let calibrated = cal.runs > 0 && cal.threshold.is_finite();
    if !calibrated && !args.uncalibrated {
        return Err(CliError::Calibration(format!(
            "no threshold can be calibrated from {} held-out normal run(s) with a finite score; \
             nothing was written to {} (give more runs, or --uncalibrated for a model the monitor refuses)",
            cal.runs,
            args.out.display()
        )));
    }
    let calibration_line = if !calibrated {
        "  NOT calibrated (--uncalibrated): `monitor run` refuses this model".to_owned()
    } else {
        format!(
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
        )
    };
    m.calibration = calibrated.then_some(cal);
    file::save(&m, &args.out)?;
    let fit = r2_of_pairs(&m, held_sample.iter());
    let parents: Vec<usize> = m
        .cpds
        .iter()
        .flatten()
        .filter_map(|c| c.linear())
        .map(|c| c.parents.len())
        .collect();
    sabir_protocol::outln!("model {} written to {}", kind.name(), args.out.display());
    sabir_protocol::outln!(
        "  training: {} trajectories ({} with events), {} transitions from {}",
        src.train.trajectories,
        src.events_in_training,
        m.training_transitions,
        src.source
    );
    sabir_protocol::outln!(
        "  time: data (simulation or reading, moments, samples) {:.1} s, Sparse Candidate {:.1} s ({} rounds), trees {:.1} s, on {} threads",
        t_data.as_secs_f64(),
        t_structure.as_secs_f64(),
        m.rounds.len(),
        (t_fit - t_structure).as_secs_f64(),
        args.threads
    );
    sabir_protocol::outln!(
        "  {trees} model trees kept after pruning; the oracle simulated {} extra trajectories",
        oracle_runs.load(Ordering::Relaxed)
    );
    sabir_protocol::outln!(
        "  {} linear CPDs, parents per variable: mean {:.1}, max {}",
        parents.len(),
        parents.iter().sum::<usize>() as f64 / parents.len().max(1) as f64,
        parents.iter().max().unwrap_or(&0)
    );
    sabir_protocol::outln!(
        "  held-out r² on {} transitions of {} normal trajectories: hardware {:.4}, software {:.4}, all {:.4} (persistence baseline, all: {:.4})",
        fit.transitions,
        src.held_out.count(),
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
            sabir_protocol::outln!("  lowest held-out r², {group:?}: {}", listed.join(", "));
        }
    }
    sabir_protocol::outln!("{calibration_line}");
    sabir_protocol::outln!("{lookahead_line}");
    Ok(())
}
