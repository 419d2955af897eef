//! The command line of `models train`: which model, from which runs, with which settings.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use models::ModelKind;
use models::tree::TreeSettings;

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
    pub(crate) config: Option<PathBuf>,
    /// Number of normal trajectories to simulate for training (streamed, no files).
    #[arg(long, value_name = "N")]
    pub(crate) simulate: Option<usize>,
    /// A dataset directory written by `models generate` (or recordings of a real robot).
    #[arg(long, value_name = "DIR")]
    pub(crate) data: Option<PathBuf>,
    /// With `--simulate`: held-out normal trajectories (another seed) for the r² report and the
    /// threshold.
    #[arg(long, default_value_t = 20)]
    pub(crate) held_out: usize,
    /// Bound on the probability that a normal run raises any alarm (calibration); it holds
    /// when there are at least 1/beta − 1 held-out runs.
    #[arg(long, default_value_t = 0.01)]
    pub(crate) beta: f64,
    /// Smoothing window of the score, transitions.
    #[arg(long, default_value_t = 50)]
    pub(crate) window: usize,
    /// Which model.
    #[arg(long, value_enum)]
    pub(crate) model: KindArg,
    /// Where to write the model file.
    #[arg(long, value_name = "FILE")]
    pub(crate) out: PathBuf,
    /// Seed of the simulated data.
    #[arg(long, default_value_t = 1)]
    pub(crate) seed: u64,
    /// Candidate-set size per variable (Sparse Candidate k).
    #[arg(long, default_value_t = 12)]
    pub(crate) candidates: usize,
    /// Parent limit per variable.
    #[arg(long, default_value_t = 6)]
    pub(crate) max_parents: usize,
    /// Worker threads for the simulation and the fit.
    #[arg(long, default_value_t = 2)]
    pub(crate) threads: usize,
    /// Try a model tree for every variable whose linear training r² is below this (1 for all,
    /// 0 for none); held-out pruning keeps a tree only where it helps.
    #[arg(long, default_value_t = 0.9999)]
    pub(crate) tree_r2_below: f64,
    /// Transitions a tree is grown on (and pruned on), at most.
    #[arg(long, default_value_t = 40_000)]
    pub(crate) tree_rows: usize,
    /// Disable the simulator as oracle for tree nodes short of rows.
    #[arg(long)]
    pub(crate) no_oracle: bool,
    /// Most parents of a tree leaf, chosen per leaf (0: the CPD's parents).
    #[arg(long, default_value_t = TreeSettings::default().leaf_parents)]
    pub(crate) leaf_parents: usize,
    /// Log-likelihood gain per ln(rows) a leaf parent must bring.
    #[arg(long, default_value_t = TreeSettings::default().leaf_penalty)]
    pub(crate) leaf_penalty: f64,
    /// Ridge of every regression, relative to each parent's variance: larger values shrink the
    /// opposing weights of near-collinear parents, trading one-step fit for stable rollouts.
    #[arg(long, default_value_t = models::linear::DEFAULT_RIDGE)]
    pub(crate) ridge: f64,
    /// Allowance k (in σ of a group's excess) of the per-group CUSUMs that detect beside the
    /// smoothed NLL (one per motor and subsystem; the smoothed NLL and the CUSUMs share the
    /// bound beta half and half).
    #[arg(long, default_value_t = models::group_cusum::DEFAULT_ALLOWANCE)]
    pub(crate) cusum_allowance: f64,
    /// Detect by the smoothed NLL alone (the paper's detector), at the whole bound beta.
    #[arg(long)]
    pub(crate) no_cusum: bool,
    /// No rate checks (each joint's encoder against its tachometer, calibrated on the
    /// held-out runs beside the model's bound).
    #[arg(long)]
    pub(crate) no_rate_check: bool,
    /// Each rate check's threshold over the largest residual of the held-out runs (at least
    /// 1): raise it for a tachometer with a scale error or drift, which the held-out runs of a
    /// short calibration may not show in full.
    #[arg(long, default_value_t = models::rate_check::DEFAULT_GUARD)]
    pub(crate) rate_guard: f64,
    /// No drive checks (each motor's current against its voltage and speed, fitted on the
    /// training runs and calibrated on the held-out runs beside the model's bound).
    #[arg(long)]
    pub(crate) no_drive_check: bool,
    /// Each drive check's threshold over the largest windowed residual of the held-out runs
    /// (at least 1).
    #[arg(long, default_value_t = models::relation_check::DEFAULT_GUARD)]
    pub(crate) drive_guard: f64,
    /// Write the model without a threshold when it cannot be calibrated (too few held-out runs)
    /// instead of failing. `monitor run` refuses such a model; it is for inspection and
    /// experiments only.
    #[arg(long)]
    pub(crate) uncalibrated: bool,
    /// Let software variables also condition on the same tick's hardware variables
    /// (intra-slice edges): the controller computes its software state from that tick's
    /// reading. Trees are not grown for such variables.
    #[arg(long)]
    pub(crate) intra_slice: bool,
}
