//! `models eval`: the paper's empirical evaluation on our simulator, as one command.
//!
//! Test runs come from their own seed stream (never the training runs): `--normal` normal runs
//! and `--events` runs of each event kind (the paper's encoder, sweep and out-of-workspace, and
//! the plant's tendon slip, amplifier saturation and noise burst), simulated in parallel and
//! scored by every model as they finish, so no run is kept whole after it is scored. Then:
//! Table 2 (r² on 20,000 transitions sampled from the normal runs), Table 3 (detection at
//! FPR 0.06 and prediction lead times), the deployable thresholds (each model's calibrated one)
//! with false alarms on these fresh normal runs, the same detection figures for two baselines
//! ([`baseline`]: ridge VAR(1), PCA reconstruction error), ROC curves and example runs as
//! figures, and the raw scores as CSV. Definitions are in [`analysis`], [`metrics`] and [`scoring`].

pub mod analysis;
pub mod baseline;
pub mod csv;
pub mod figures;
pub mod figures_foresight;
pub mod foresight;
pub mod inputs;
pub mod intervals;
pub mod metrics;
pub mod plot;
pub mod report;
pub mod report_baselines;
mod report_cells;
pub mod report_detector;
pub mod report_foresight;
pub mod results;
pub mod scoring;
pub mod whole_detector;

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use clap::Args;
use models::stream::TransitionSample;
use models::{DbnModel, file};
use sabir_protocol::schema::{HARDWARE_LEN, SW_TIP_POSE};
use sabir_protocol::trajectory::LineMotion;

use crate::error::CliError;
use crate::eval::analysis::EvalRun;
use crate::eval::inputs::{Example, Inputs};
use crate::events::{self, LabeledRun, RunKind};
use crate::sabir::sabir_schema;

/// Arguments of `models eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Model files to evaluate (e.g. HS, HS10 and HWOnly).
    #[arg(long = "model", value_name = "FILE", required = true, num_args = 1..)]
    models: Vec<PathBuf>,
    /// Directory for report.md, figures and CSV files.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// A small version (20 normal runs, 2 per event kind) that checks the pipeline.
    #[arg(long)]
    quick: bool,
    /// Normal test runs (default 400; 20 with --quick).
    #[arg(long)]
    normal: Option<usize>,
    /// Test runs per event kind (default 5; 2 with --quick).
    #[arg(long)]
    events: Option<usize>,
    /// Seed of the test runs (drawn from a stream no training run uses).
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// Ticks between two prediction points (rollouts are costly).
    #[arg(long, default_value_t = 100)]
    prediction_stride: usize,
    /// Smoothing window of the detection score, transitions.
    #[arg(long, default_value_t = 50)]
    window: usize,
    /// Normal runs the baselines (ridge VAR(1), PCA) are fitted on, and as many more their
    /// thresholds are calibrated on (default 100; 8 with --quick; 0: no baselines).
    #[arg(long, value_name = "N")]
    baseline_runs: Option<usize>,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Configuration file (the built-in defaults if not given).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

/// Seeds of evaluation runs are this stream XOR `--seed`; training streams use small seeds.
const EVAL_STREAM: u64 = 0xE7A1_5EED_0000_0000;

/// An example run kept for the figures: tip paths, the first model's lookahead prediction at
/// k = 1000 ticks, and smoothed scores.
fn example_of(
    run: &LabeledRun,
    scores: &[Vec<f64>],
    first_model: &DbnModel,
    period_s: f64,
) -> Example {
    let h = 1;
    let k = monitor::tip_lookahead::HORIZONS[h] as usize;
    let mut predicted = vec![[f64::NAN; 3]; run.trajectory.len()];
    if let Some(look) = &first_model.lookahead {
        let set = monitor::tip_lookahead::FeatureSet::for_kind(first_model.kind);
        for row in 0..run.trajectory.len().saturating_sub(k) {
            if let Some((p, _)) =
                crate::lookahead::predicted_and_actual(look, set, run, row, h, period_s)
            {
                predicted[row + k] = p;
            }
        }
    }
    let tip = HARDWARE_LEN + SW_TIP_POSE;
    let t = &run.trajectory;
    let mut reference = Vec::with_capacity(t.len());
    for row in 0..t.len() {
        reference.push(run.plan_at(row).map_or([f64::NAN; 3], |p| {
            let line = LineMotion::from_plan(p);
            let tick = run.first_tick + row as u64;
            let pose = line.pose_at(tick.saturating_sub(p.start_tick) as f64 * period_s);
            [pose[0], pose[1], pose[2]]
        }));
    }
    Example {
        kind: run.spec.kind,
        onset: run.onset,
        measured: (0..t.len())
            .map(|r| [t.row(r)[tip], t.row(r)[tip + 1], t.row(r)[tip + 2]])
            .collect(),
        truth: run.truth.iter().map(|v| [v[0], v[1], v[2]]).collect(),
        reference,
        predicted,
        predicted_ticks: k,
        smoothed: scores.to_vec(),
        period_s,
    }
}

/// Runs `models eval`.
pub fn eval(args: EvalArgs) -> Result<(), CliError> {
    let t0 = Instant::now();
    let loaded = sabir_config::load_or_default(args.config.as_deref())?;
    let period_s = loaded.config.clock.period_ns as f64 * 1e-9;
    // The monitor's settings at the evaluation's window (thresholds: each model's own).
    let monitor_settings = sabir_config::MonitorConfig {
        window: args.window,
        threshold: None,
        ..loaded.config.monitor.clone()
    };
    let schema = sabir_schema();
    let mut models: Vec<(String, DbnModel)> = Vec::new();
    for path in &args.models {
        let m = file::load(path, Some(&schema))?;
        if m.calibration.is_none() {
            return Err(CliError::Usage(format!(
                "{}: the model has no calibrated threshold (train it with `models train`)",
                path.display()
            )));
        }
        models.push((path.display().to_string(), m));
    }
    std::fs::create_dir_all(&args.out).map_err(|source| {
        crate::dataset_dir::DatasetDirError::Io {
            path: args.out.clone(),
            source,
        }
    })?;
    let baseline_runs = args
        .baseline_runs
        .unwrap_or(if args.quick { 8 } else { 100 });
    let baselines = if baseline_runs == 0 {
        Vec::new()
    } else {
        baseline::fit(
            &loaded.config,
            &schema,
            baseline_runs,
            args.window,
            args.seed,
            args.threads,
        )
        .map_err(|e| match e {
            baseline::BaselineError::Simulation(run) => CliError::Simulation(run),
            other => CliError::Calibration(format!("evaluation baseline: {other}")),
        })?
    };
    let normal = args.normal.unwrap_or(if args.quick { 20 } else { 400 });
    let per_kind = args.events.unwrap_or(if args.quick { 2 } else { 5 });
    let mix: Vec<(RunKind, usize)> = RunKind::ALL[1..].iter().map(|&k| (k, per_kind)).collect();
    let specs = events::specs(normal, &mix, args.seed ^ EVAL_STREAM);
    // r² samples: about 20,000 transitions of the normal runs, for lag 1 and lag 10.
    let stride = (normal * 20_000).div_ceil(20_000).max(1);
    let lags: Vec<usize> = {
        let mut l: Vec<usize> = models.iter().map(|(_, m)| m.lag()).collect();
        l.sort_unstable();
        l.dedup();
        l
    };
    let samples: Vec<Mutex<Vec<Option<TransitionSample>>>> = lags
        .iter()
        .map(|_| Mutex::new(vec![None; specs.len()]))
        .collect();
    let slots: Vec<Mutex<Option<EvalRun>>> = specs.iter().map(|_| Mutex::new(None)).collect();
    let examples: Mutex<Vec<Example>> = Mutex::new(Vec::new());
    crate::batch::simulate_runs(
        &loaded.config,
        &specs,
        args.threads,
        "evaluation runs",
        |i, run| {
            let mut scores = Vec::with_capacity(models.len() + baselines.len());
            for (_, m) in &models {
                let mut predictor = scoring::predictor(m);
                scores.push(scoring::score_run(
                    m,
                    &run,
                    &monitor_settings,
                    loaded.config.clock.period_ns,
                    args.prediction_stride,
                    &mut predictor,
                ));
            }
            // The baselines' scores follow the models' (`Inputs::baselines` names them).
            for b in &baselines {
                scores.push(b.baseline.run_scores(&run.trajectory, args.window));
            }
            if run.spec.kind == RunKind::Normal {
                for (l, lag) in lags.iter().enumerate() {
                    let s =
                        TransitionSample::of_trajectory(&run.trajectory, *lag, stride, i as u64);
                    samples[l].lock().expect("no poison")[i] = Some(s);
                }
            }
            {
                let mut ex = examples.lock().expect("no poison");
                let wanted = matches!(
                    run.spec.kind,
                    RunKind::Normal | RunKind::Encoder | RunKind::Sweep
                );
                // A sweep whose stray is long enough to show (the first may be a short one).
                let wanted = wanted
                    && (run.spec.kind != RunKind::Sweep
                        || run.onset.zip(run.cause).is_some_and(|(o, c)| o - c > 3000));
                if wanted && !ex.iter().any(|e| e.kind == run.spec.kind) {
                    let smoothed: Vec<Vec<f64>> = scores[..models.len()]
                        .iter()
                        .map(|s| s.smoothed.clone())
                        .collect();
                    ex.push(example_of(&run, &smoothed, &models[0].1, period_s));
                }
            }
            *slots[i].lock().expect("no poison") = Some(EvalRun {
                kind: run.spec.kind,
                onset: run.onset,
                end: run.end,
                cause: run.cause,
                scores,
            });
        },
    )?;
    let runs: Vec<EvalRun> = slots
        .into_iter()
        .map(|s| {
            s.into_inner()
                .expect("no poison")
                .expect("every run scored")
        })
        .collect();
    let merged: Vec<TransitionSample> = samples
        .into_iter()
        .map(|m| {
            let mut all = TransitionSample::new(schema.len());
            for s in m.into_inner().expect("no poison").into_iter().flatten() {
                all.append(&s);
            }
            all
        })
        .collect();
    let mut examples = examples.into_inner().expect("no poison");
    examples.sort_by_key(|e| e.kind);
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    report::write(&Inputs {
        out: &args.out,
        models: &models,
        baselines: &baselines,
        runs: &runs,
        samples: lags.iter().copied().zip(merged.iter()).collect(),
        examples: &examples,
        command: &command,
        period_s,
        seed: args.seed,
        normal,
        per_kind,
        prediction_stride: args.prediction_stride,
        window: args.window,
        quick: args.quick,
        started: t0,
    })
    .map_err(|source| crate::dataset_dir::DatasetDirError::Io {
        path: args.out.clone(),
        source,
    })?;
    sabir_protocol::outln!(
        "evaluation written to {} in {:.0} s",
        args.out.join("report.md").display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
