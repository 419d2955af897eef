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

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use models::calibration::calibrate_maxima_with_tail;
use models::training::{OracleFactory, TreeGrowth};
use models::tree::{Oracle, TreeSettings};
use models::{DbnModel, Group, ModelKind, SearchSettings, file};
use monitor::tip_lookahead::FeatureSet;
use tracing::info;

use crate::error::CliError;
use crate::evaluate::r2_of_pairs;
use crate::held_out::{GuardedChecks, held_out_pass};
use crate::lookahead;
use crate::sabir::SimulationOracle;
pub use crate::train_args::{KindArg, TrainArgs};
use crate::train_sources::{from_directory, simulated};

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
    for (flag, guard) in [
        ("--rate-guard", args.rate_guard),
        ("--drive-guard", args.drive_guard),
    ] {
        // Below 1 a threshold sits under residuals the normal held-out runs reached.
        if !(guard.is_finite() && guard >= 1.0) {
            return Err(CliError::Usage(format!(
                "{flag} must be a number of at least 1 (a threshold over the largest normal residual), got {guard}"
            )));
        }
    }
    if !(args.cusum_allowance.is_finite() && args.cusum_allowance > 0.0) {
        return Err(CliError::Usage(format!(
            "--cusum-allowance must be a positive number, got {}",
            args.cusum_allowance
        )));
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
    let mut groups = if args.no_cusum {
        Vec::new()
    } else {
        monitor::sabir_schema::cusum_groups(&m)
    };
    // Recordings are not topped up by extrapolation: the CUSUMs run only where the held-out
    // runs bound each group's share (β/2 over G groups) by their order statistics alone.
    let cusum_runs_needed = (2.0 * groups.len() as f64 / args.beta - 1.0).ceil() as usize;
    let cusum_runs = src.held_out.count() - src.held_out.count() / 4;
    if args.data.is_some() && !groups.is_empty() && cusum_runs < cusum_runs_needed {
        info!(
            "per-group CUSUMs off: {cusum_runs} held-out runs of the recordings cannot calibrate              them (they need {cusum_runs_needed}); detection by the smoothed NLL alone"
        );
        groups.clear();
    }
    let checks = GuardedChecks {
        pairs: if args.no_rate_check {
            Vec::new()
        } else {
            monitor::sabir_schema::rate_pairs()
        },
        window: models::rate_check::DEFAULT_WINDOW,
        period_s: src.period_ns as f64 * 1e-9,
        relations: src.train.relations.clone().unwrap_or_default(),
        relation_window: models::relation_check::DEFAULT_WINDOW,
    };
    if !args.no_drive_check && checks.relations.is_empty() {
        info!("the drive relations cannot be fitted on the training runs: no drive checks");
    }
    let held = held_out_pass(
        &m,
        &src.held_out,
        &loaded,
        args.window,
        args.threads,
        &groups,
        &checks,
    )?;
    // Beside the model's bound: each pair exceeds its largest normal residual in at most one
    // new normal run in n + 1 by the order statistics; the guard keeps it far rarer.
    m.rate_check = models::rate_check::RateCheck::calibrate(
        &checks.pairs,
        checks.window,
        checks.period_s,
        args.rate_guard,
        &held.rate_maxima,
    );
    // Fitted on the training runs, calibrated on the held-out ones: the same guard argument.
    m.relation_check = models::relation_check::RelationCheck::calibrate(
        &checks.relations,
        checks.relation_window,
        args.drive_guard,
        &held.relation_maxima,
    );
    // The smoothed NLL and the per-group CUSUMs share the bound: β/2 each (a union bound).
    // Too few held-out runs for the CUSUMs: the smoothed NLL alone, at the whole β.
    m.group_cusum = models::group_cusum::GroupCusum::calibrate(
        &groups,
        args.cusum_allowance,
        args.beta / 2.0,
        &held.group_series,
    );
    let nll_beta = if m.group_cusum.is_some() {
        args.beta / 2.0
    } else {
        args.beta
    };
    let held_sample = held.sample;
    let lookahead_line = lookahead::calibrate(
        &mut m,
        &held.lookahead_maxima,
        args.beta,
        &src.held_out_note,
    );
    // Too few held-out runs for the asked β: the threshold is extrapolated from the maxima's tail
    // (the largest maximum alone would be exceeded by about one normal run in m + 1).
    let cal = calibrate_maxima_with_tail(held.maxima, args.window, nll_beta, &src.held_out_note);
    let calibrated = cal.runs > 0 && cal.threshold.is_finite();
    if !calibrated && !args.uncalibrated {
        return Err(CliError::Calibration(format!(
            "no threshold can be calibrated from {} held-out normal run(s) with a finite score; \
             nothing was written to {} (give more runs, or --uncalibrated for a model the monitor refuses)",
            cal.runs,
            args.out.display()
        )));
    }
    // Recordings cannot be topped up with simulated runs (a threshold for a real robot from the
    // simulator's runs would mean nothing): too few for the bound asked is a refusal.
    if args.data.is_some() && calibrated && !cal.bound_holds && !args.uncalibrated {
        return Err(CliError::Calibration(format!(
            "{} held-out normal run(s) from {} cannot bound the false-alarm rate at beta = {}: \
             that needs at least {} (1/beta - 1); nothing was written to {} (record more normal \
             runs, raise --beta to at least {:.4}, or --uncalibrated for a model the monitor refuses)",
            cal.runs,
            src.source,
            nll_beta,
            (1.0 / nll_beta - 1.0).ceil(),
            args.out.display(),
            1.0 / (cal.runs as f64 + 1.0)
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
            nll_beta,
            match (cal.bound_holds, &cal.tail) {
                (true, _) => String::new(),
                (false, Some(t)) => format!(
                    " NOT guaranteed: too few runs for this beta, extrapolated from the top {} \
                     maxima's exponential tail (mean excess {:.3})",
                    t.excesses, t.scale
                ),
                (false, None) => " NOT guaranteed (too few runs for this beta)".to_owned(),
            }
        )
    };
    m.calibration = calibrated.then_some(cal);
    let cusum_line = match &m.group_cusum {
        None => "  per-group CUSUMs: none (the smoothed NLL alone detects)".to_owned(),
        Some(c) => format!(
            "  per-group CUSUMs (allowance {} σ) of {}: P(false alarm per normal run) <= {} together, standardized on {} held-out runs, thresholds from {}{}",
            c.allowance,
            c.groups
                .iter()
                .filter(|g| g.threshold.is_finite())
                .map(|g| format!("{} {:.1}", g.definition.name, g.threshold))
                .collect::<Vec<_>>()
                .join(", "),
            c.beta,
            c.standardization_runs,
            c.calibration_runs,
            if c.groups.iter().any(|g| g.tail.is_some()) {
                " (extrapolated from the maxima's exponential tail where the runs are too few)"
            } else {
                ""
            }
        ),
    };
    let rate_line = match &m.rate_check {
        None => "  rate checks: none".to_owned(),
        Some(c) => format!(
            "  rate checks (window {} ticks, {} × the largest residual of {} held-out runs): {}",
            c.window,
            c.guard,
            c.calibration_runs,
            c.pairs
                .iter()
                .map(|p| format!("{} {:.3e}", p.pair.name, p.threshold))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let drive_line = match &m.relation_check {
        None => "  drive checks: none".to_owned(),
        Some(c) => format!(
            "  drive checks (mean residual over {} ticks, {} × the largest of {} held-out runs): {}",
            c.window,
            c.guard,
            c.calibration_runs,
            c.relations
                .iter()
                .map(|r| format!("{} {:.3}", r.fitted.relation.name, r.threshold))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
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
    sabir_protocol::outln!("{cusum_line}");
    sabir_protocol::outln!("{rate_line}");
    sabir_protocol::outln!("{drive_line}");
    sabir_protocol::outln!("{lookahead_line}");
    Ok(())
}
