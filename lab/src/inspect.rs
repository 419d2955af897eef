//! `models inspect`: a model file's kind, schema, training data, threshold, lookahead predictor
//! and its prediction thresholds, training envelope, Sparse Candidate rounds and every CPD, as text or (with `--json`) every parameter as JSON.

use std::path::Path;

use models::tree::TreeNode;
use models::{Cpd, file};

/// Prints the model file at `path`.
pub fn inspect(path: &Path, json: bool) -> Result<(), file::ModelFileError> {
    let m = file::load(path, None)?;
    if json {
        sabir_protocol::outln!(
            "{}",
            serde_json::to_string_pretty(&m).expect("a model serializes to JSON")
        );
        return Ok(());
    }
    sabir_protocol::outln!(
        "model {} (lag {}, tick period {} µs), schema {:016x} of {} variables",
        m.kind.name(),
        m.lag(),
        m.tick_period_ns as f64 / 1000.0,
        m.schema.hash(),
        m.schema.len()
    );
    sabir_protocol::outln!(
        "trained on {} transitions of {} trajectories from {} (seed {}): {}",
        m.training_transitions,
        m.manifest.trajectories,
        m.manifest.source,
        m.manifest.seed,
        m.manifest.note
    );
    match &m.calibration {
        Some(c) => sabir_protocol::outln!(
            "threshold {:.3} (window {}, beta {}, {} runs, {}) from {}",
            c.threshold,
            c.window,
            c.beta,
            c.runs,
            c.method(),
            c.source
        ),
        None => sabir_protocol::outln!("not calibrated"),
    }
    match &m.lookahead {
        Some(l) => {
            let thresholds: Vec<String> = l
                .horizons
                .iter()
                .zip(&l.calibration)
                .map(|(k, c)| match c {
                    Some(c) => format!(
                        "k = {k}: {:.3} ({} runs, beta {}, {})",
                        c.threshold,
                        c.runs,
                        c.beta,
                        c.method()
                    ),
                    None => format!("k = {k}: not calibrated"),
                })
                .collect();
            sabir_protocol::outln!(
                "lookahead predictor {} ({} features: {}; {} contexts): prediction thresholds {}",
                l.feature_set,
                l.features.len(),
                l.features.join(", "),
                l.contexts,
                thresholds.join(", ")
            );
            for (h, k) in l.horizons.iter().enumerate() {
                let sigmas: Vec<String> = (0..l.targets.len())
                    .map(|j| format!("{:.3}", l.fit(h, l.contexts as usize, j).sigma))
                    .collect();
                sabir_protocol::outln!(
                    "  k = {k}: pooled σ of {} = {} (per phase: {} of {} with a fit of their own)",
                    l.targets.join(", "),
                    sigmas.join(", "),
                    (0..l.contexts as usize)
                        .filter(|&c| l.fits[l.fit_index(h, c, 0)].samples > 0)
                        .count(),
                    l.contexts
                );
            }
        }
        None => sabir_protocol::outln!("no lookahead predictor (prediction off)"),
    }
    match &m.envelope {
        Some(e) => {
            sabir_protocol::outln!(
                "training envelope of {} task parameters, from {} rows{} (allowed: the range widened by {} of its span each side):",
                e.variables.len(),
                e.rows,
                e.gate.map_or(String::new(), |g| format!(
                    " where `{}` is non-zero",
                    m.schema.variables[g as usize].name
                )),
                models::envelope::ENVELOPE_MARGIN
            );
            for (k, &v) in e.variables.iter().enumerate() {
                let (lo, hi) = e.allowed(k);
                sabir_protocol::outln!(
                    "  {} [{:.4}, {:.4}] {} (allowed [{:.4}, {:.4}])",
                    m.schema.variables[v as usize].name,
                    e.low[k],
                    e.high[k],
                    m.schema.variables[v as usize].unit,
                    lo,
                    hi
                );
            }
        }
        None => sabir_protocol::outln!(
            "no training envelope (a format-4 file): the monitor does not check task parameters"
        ),
    }
    match &m.group_cusum {
        Some(c) => {
            sabir_protocol::outln!(
                "per-group CUSUMs (allowance {} σ), P(false alarm per normal run) <= {} together, standardized on {} held-out runs, thresholds from {}:",
                c.allowance,
                c.beta,
                c.standardization_runs,
                c.calibration_runs
            );
            for g in &c.groups {
                sabir_protocol::outln!(
                    "  {} ({} variables): excess mean {:.3} σ {:.3}, threshold {:.2}{}",
                    g.definition.name,
                    g.definition.variables.len(),
                    g.mean,
                    g.sd,
                    g.threshold,
                    g.tail.map_or(String::new(), |t| format!(
                        " (extrapolated from the top {} maxima over {:.2}: mean excess {:.2}, free shape estimate {:.2})",
                        t.excesses,
                        t.u,
                        t.scale,
                        t.shape_estimate
                    ))
                );
            }
        }
        None => sabir_protocol::outln!(
            "no per-group CUSUMs: the smoothed NLL alone detects (trained with --no-cusum, or a file of format 5 or older)"
        ),
    }
    match &m.rate_check {
        Some(c) => {
            sabir_protocol::outln!(
                "rate checks over {} ticks, thresholds {} × the largest residual of {} held-out runs:",
                c.window,
                c.guard,
                c.calibration_runs
            );
            for p in &c.pairs {
                sabir_protocol::outln!(
                    "  {}: largest normal |g| {:.3e}, threshold {:.3e}",
                    p.pair.name,
                    p.largest_normal,
                    p.threshold
                );
            }
        }
        None => sabir_protocol::outln!(
            "no rate checks (trained with --no-rate-check, too few held-out runs, or a file of format 6 or older)"
        ),
    }
    match &m.relation_check {
        Some(c) => {
            sabir_protocol::outln!(
                "drive checks over {} ticks, thresholds {} × the largest mean residual of {} held-out runs:",
                c.window,
                c.guard,
                c.calibration_runs
            );
            for r in &c.relations {
                let f = &r.fitted;
                sabir_protocol::outln!(
                    "  {}: coefficients {:?} (inputs, then intercept), residual deviation {:.3e} over {} rows; largest normal |mean z| {:.3}, threshold {:.3}",
                    f.relation.name,
                    f.coefficients
                        .iter()
                        .map(|a| format!("{a:.4e}"))
                        .collect::<Vec<_>>(),
                    f.sigma,
                    f.rows,
                    r.largest_normal,
                    r.threshold
                );
            }
        }
        None => sabir_protocol::outln!(
            "no drive checks (trained with --no-drive-check, too few held-out runs, or a file of format 7 or older)"
        ),
    }
    for r in &m.rounds {
        sabir_protocol::outln!(
            "  round {}: log-likelihood {:.1}, {} parent sets changed",
            r.round,
            r.log_likelihood,
            r.changed
        );
    }
    let width = m.schema.len();
    // A variable of the later slice (an intra-slice edge) is marked `(t+1)`.
    let name = |p: u16| {
        let p = p as usize;
        if p < width {
            m.schema.variables[p].name.clone()
        } else {
            format!("{}(t+1)", m.schema.variables[p - width].name)
        }
    };
    for (v, cpd) in m.schema.variables.iter().zip(&m.cpds) {
        match cpd {
            None => sabir_protocol::outln!("  {:<28} {:?}: not predicted", v.name, v.group),
            Some(Cpd::Linear(c)) => {
                let names: Vec<String> = c.parents.iter().map(|&p| name(p)).collect();
                sabir_protocol::outln!(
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
                sabir_protocol::outln!(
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
