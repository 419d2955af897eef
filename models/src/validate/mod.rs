//! Semantic validation of a decoded model: what a checksum cannot vouch for. A model file whose
//! body was changed and whose CRC was recomputed decodes; this decides whether it can be trusted
//! to score. A model that passes scores every transition of finite state values (the monitor
//! refuses states beyond ±1e9 as invalid) with a finite NLL, in time bounded by the tree depth.
//!
//! Checked: the variable count and which variables have CPDs (exactly those the model kind
//! predicts); every parent index in range (earlier slice, or a later-slice variable that itself
//! depends on the earlier slice only); weights and intercepts finite and bounded; σ finite,
//! positive and bounded, `ln σ` and `1/σ` consistent with it; trees stored parent before child
//! (so no cycle), every node but the root with exactly one parent, depth at most
//! [`MAX_TREE_DEPTH`], split variables in range and thresholds not NaN; candidate indices in
//! range; a calibration's threshold, window, β and maxima meaningful; the tick period known; a
//! lookahead's dimensions consistent and bounded, its weights finite and σ positive.

mod sections;

use crate::linear::{LinearGaussian, SIGMA_ABSOLUTE_FLOOR};
use crate::model::{Cpd, DbnModel};
use crate::tree::{ModelTree, TreeNode};
use sections::{
    check_calibration, check_envelope, check_group_cusum, check_lookahead, check_rate_check,
    check_relation_check,
};

/// Deepest tree a model file may hold (training grows at most `TreeSettings::max_depth`, 8 by
/// default); bounds the cost of scoring one transition.
pub const MAX_TREE_DEPTH: usize = 64;

/// Largest magnitude of a weight or intercept: with states bounded by 1e9 and a few hundred
/// parents, every mean stays far from overflow.
pub const MAX_COEFFICIENT: f64 = 1e100;

/// Largest σ a CPD may have (a σ this wide scores nothing; beyond it, a damaged file).
pub const MAX_SIGMA: f64 = 1e100;

/// Relative tolerance of `ln σ` and `1/σ` against σ.
const CONSISTENCY: f64 = 1e-9;

/// What is wrong with a model's content, naming the variable (and tree node) it is in.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelInvalid {
    /// The number of CPDs differs from the number of variables.
    #[error("{cpds} CPDs for {variables} variables")]
    CpdCount {
        /// CPDs stored.
        cpds: usize,
        /// Variables in the schema.
        variables: usize,
    },
    /// A variable the model kind predicts has no CPD, or one it does not predict has one.
    #[error("variable `{variable}`: {reason}")]
    CpdPresence {
        /// The variable.
        variable: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// A CPD's content is not meaningful.
    #[error("variable `{variable}`{}: {reason}", node.map(|n| format!(", tree node {n}")).unwrap_or_default())]
    Cpd {
        /// The variable.
        variable: String,
        /// The tree node, for a tree.
        node: Option<usize>,
        /// What is wrong, with the offending value.
        reason: String,
    },
    /// A Sparse Candidate candidate index is out of range.
    #[error("variable `{variable}`: candidate index {index} is out of range")]
    Candidate {
        /// The variable.
        variable: String,
        /// The index.
        index: u16,
    },
    /// The stored calibration is not meaningful.
    #[error("calibration: {0}")]
    Calibration(String),
    /// The lookahead predictor is not meaningful.
    #[error("lookahead: {0}")]
    Lookahead(String),
    /// The per-group CUSUMs are not meaningful.
    #[error("group CUSUMs: {0}")]
    GroupCusum(String),
    /// The rate checks cannot run.
    #[error("rate checks: {0}")]
    RateCheck(String),
    /// The relation checks cannot run.
    #[error("relation checks: {0}")]
    RelationCheck(String),
    /// The training envelope is not meaningful.
    #[error("envelope: {0}")]
    Envelope(String),
    /// The tick period the model was trained at is unknown.
    #[error("the model does not say its tick period (trained by an older `models train`?)")]
    NoTickPeriod,
}

/// Checks `model` for meaning (see the module documentation).
pub fn validate(model: &DbnModel) -> Result<(), ModelInvalid> {
    let width = model.schema.len();
    if model.cpds.len() != width {
        return Err(ModelInvalid::CpdCount {
            cpds: model.cpds.len(),
            variables: width,
        });
    }
    if model.tick_period_ns == 0 {
        return Err(ModelInvalid::NoTickPeriod);
    }
    for (i, (cpd, var)) in model.cpds.iter().zip(&model.schema.variables).enumerate() {
        let predicted = model.kind.predicts(var.group);
        match (cpd, predicted) {
            (None, true) => {
                return Err(ModelInvalid::CpdPresence {
                    variable: var.name.clone(),
                    reason: "the model kind predicts it, but it has no CPD",
                });
            }
            (Some(_), false) => {
                return Err(ModelInvalid::CpdPresence {
                    variable: var.name.clone(),
                    reason: "the model kind does not predict it, but it has a CPD",
                });
            }
            _ => {}
        }
        let fail = |node: Option<usize>, reason: String| ModelInvalid::Cpd {
            variable: var.name.clone(),
            node,
            reason,
        };
        match cpd {
            None => {}
            Some(Cpd::Linear(l)) => {
                check_linear(l, |p| later_parent_ok(model, width, p)).map_err(|r| fail(None, r))?;
            }
            Some(Cpd::Tree(t)) => check_tree(t, width, &fail)?,
        }
        if let Some(&index) = model
            .candidates
            .get(i)
            .and_then(|c| c.iter().find(|&&c| c as usize >= 2 * width))
        {
            return Err(ModelInvalid::Candidate {
                variable: var.name.clone(),
                index,
            });
        }
    }
    if model.candidates.len() > width {
        return Err(ModelInvalid::Calibration(format!(
            "{} candidate sets for {width} variables",
            model.candidates.len()
        )));
    }
    if let Some(c) = &model.calibration {
        check_calibration(c).map_err(ModelInvalid::Calibration)?;
    }
    if let Some(l) = &model.lookahead {
        check_lookahead(l).map_err(ModelInvalid::Lookahead)?;
    }
    if let Some(e) = &model.envelope {
        check_envelope(e, width).map_err(ModelInvalid::Envelope)?;
    }
    if let Some(c) = &model.group_cusum {
        check_group_cusum(c, width).map_err(ModelInvalid::GroupCusum)?;
    }
    if let Some(c) = &model.rate_check {
        check_rate_check(c, width).map_err(ModelInvalid::RateCheck)?;
    }
    if let Some(c) = &model.relation_check {
        check_relation_check(c, width).map_err(ModelInvalid::RelationCheck)?;
    }
    Ok(())
}

/// Whether parent coordinate `p` is usable: an earlier-slice variable, or a later-slice one
/// (`width + j`) naming a modeled variable that depends on the earlier slice only (scoring
/// computes those first; no cycle).
fn later_parent_ok(model: &DbnModel, width: usize, p: usize) -> bool {
    p < width
        || p < 2 * width
            && model
                .cpds
                .get(p - width)
                .and_then(|c| c.as_ref())
                .is_some_and(|c| !c.has_later_parent(width))
}

fn check_linear(l: &LinearGaussian, later_ok: impl Fn(usize) -> bool) -> Result<(), String> {
    if l.parents.len() != l.weights.len() {
        return Err(format!(
            "{} parents but {} weights",
            l.parents.len(),
            l.weights.len()
        ));
    }
    for (&p, &w) in l.parents.iter().zip(&l.weights) {
        if !(w.is_finite() && w.abs() <= MAX_COEFFICIENT) {
            return Err(format!(
                "weight {w} of parent {p} is not a bounded finite number"
            ));
        }
        if !later_ok(p as usize) {
            return Err(format!("parent index {p} is out of range or forms a cycle"));
        }
    }
    if !(l.intercept.is_finite() && l.intercept.abs() <= MAX_COEFFICIENT) {
        return Err(format!(
            "intercept {} is not a bounded finite number",
            l.intercept
        ));
    }
    if !(l.sigma.is_finite() && l.sigma >= SIGMA_ABSOLUTE_FLOOR && l.sigma <= MAX_SIGMA) {
        return Err(format!(
            "σ {} is not in [{SIGMA_ABSOLUTE_FLOOR:e}, {MAX_SIGMA:e}]",
            l.sigma
        ));
    }
    let close = |a: f64, b: f64| (a - b).abs() <= CONSISTENCY * b.abs().max(1.0);
    if !close(l.log_sigma, l.sigma.ln()) {
        return Err(format!(
            "ln σ is stored as {} but σ = {} gives {}",
            l.log_sigma,
            l.sigma,
            l.sigma.ln()
        ));
    }
    if !(l.inv_sigma.is_finite() && (l.inv_sigma * l.sigma - 1.0).abs() <= CONSISTENCY) {
        return Err(format!(
            "1/σ is stored as {} but σ = {}",
            l.inv_sigma, l.sigma
        ));
    }
    Ok(())
}

fn check_tree(
    t: &ModelTree,
    width: usize,
    fail: &impl Fn(Option<usize>, String) -> ModelInvalid,
) -> Result<(), ModelInvalid> {
    let n = t.nodes.len();
    if n == 0 {
        return Err(fail(None, "a tree without nodes".into()));
    }
    // Stored parent before child (as training writes them, in preorder): every child index is
    // greater than its parent's, so following children always ends.
    let mut parents = vec![0u32; n];
    let mut depth = vec![0usize; n];
    for (i, node) in t.nodes.iter().enumerate() {
        match node {
            TreeNode::Split {
                var,
                threshold,
                left,
                right,
            } => {
                if *var as usize >= width {
                    return Err(fail(
                        Some(i),
                        format!("split variable {var} is out of range"),
                    ));
                }
                if threshold.is_nan() {
                    return Err(fail(Some(i), "split threshold is NaN".into()));
                }
                for &c in [left, right] {
                    let c = c as usize;
                    if c <= i || c >= n {
                        return Err(fail(
                            Some(i),
                            format!(
                                "child {c} does not follow its parent within {n} nodes (a cycle or a dangling reference)"
                            ),
                        ));
                    }
                    parents[c] += 1;
                    depth[c] = depth[i] + 1;
                    if depth[c] > MAX_TREE_DEPTH {
                        return Err(fail(
                            Some(c),
                            format!("deeper than {MAX_TREE_DEPTH} levels"),
                        ));
                    }
                }
                if left == right {
                    return Err(fail(Some(i), "both children are the same node".into()));
                }
            }
            TreeNode::Leaf(l) => {
                check_linear(l, |p| p < width).map_err(|r| fail(Some(i), r))?;
            }
        }
    }
    if let Some(orphan) = (1..n).find(|&i| parents[i] != 1) {
        return Err(fail(
            Some(orphan),
            format!(
                "has {} parents where a tree node has exactly one",
                parents[orphan]
            ),
        ));
    }
    Ok(())
}
