//! Regression-tree CPDs with linear-Gaussian leaves (model trees): internal nodes test one
//! variable of the earlier slice (`x_j ≤ θ` goes left), leaves are linear-Gaussian.
//!
//! Growth is greedy and top-down. At a node, each split variable's range is cut into quantile bins
//! (fixed per node), per-bin sufficient statistics of `[x_parents; y]` are accumulated in one pass,
//! and prefix/suffix merges give the residual sum of squares of the two linear fits on either side
//! of every bin edge. The goodness of a split is the improvement in r² of the node,
//! `Δr² = (RSS(S) − RSS(L) − RSS(R)) / TSS(S)` (divided by the node's TSS, so `min_gain` is
//! relative to the node). Growth stops at `max_depth`, `max_leaves`, `min_gain`, or when a side
//! would have fewer than `min_leaf` rows.
//!
//! The simulator as oracle: when a node that may still split has fewer than `4·min_leaf` rows (so
//! that even a 1:3 split leaves `min_leaf` on each side), the trainer asks an [`Oracle`] for the
//! missing transitions and keeps those that satisfy the node's path
//! tests (rejection sampling), within an attempt budget; a node the oracle cannot fill becomes a
//! leaf, with a log line. Without an oracle (recordings of a real robot), a node short of rows
//! becomes a leaf.
//!
//! Pruning: every node keeps its own linear fit; bottom-up, a subtree is replaced by its node's fit
//! unless it has a lower NLL on held-out transitions.

use serde::{Deserialize, Serialize};

use crate::linear::LinearGaussian;

mod grower;
mod prune;
mod stats;

use grower::Grower;
use prune::{compact, prune};

/// Settings of tree growth.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeSettings {
    /// Deepest allowed node (the root is depth 0).
    pub max_depth: usize,
    /// Least rows on each side of a split.
    pub min_leaf: usize,
    /// Least Δr² (relative to the node) for a split.
    pub min_gain: f64,
    /// Most leaves.
    pub max_leaves: usize,
    /// Quantile bins per split variable.
    pub bins: usize,
    /// Transitions the oracle may draw for one node before giving up.
    pub oracle_budget: usize,
    /// Most parents of a leaf. Each node chooses its own leaf parents among the stored columns
    /// (the split variables and the CPD's parents) by greedy forward selection on its rows, so a
    /// regime can depend on other variables than the whole-range fit; 0 keeps the CPD's parents.
    pub leaf_parents: usize,
    /// A leaf parent is added only if it raises the node's log-likelihood by more than this
    /// many times `ln(rows)` (BIC is 0.5; rows of a trajectory are strongly autocorrelated).
    pub leaf_penalty: f64,
    /// Ridge of the leaf regressions, relative to each parent's variance.
    pub ridge: f64,
}

impl Default for TreeSettings {
    fn default() -> Self {
        Self {
            max_depth: 4,
            min_leaf: 200,
            min_gain: 1e-3,
            max_leaves: 16,
            bins: 32,
            oracle_budget: 200_000,
            leaf_parents: 8,
            leaf_penalty: 20.0,
            ridge: crate::linear::DEFAULT_RIDGE,
        }
    }
}

/// A node of a model tree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TreeNode {
    /// `prev[var] ≤ threshold` goes to `left`, else `right` (node indices).
    Split {
        /// State-vector index tested.
        var: u16,
        /// Threshold.
        threshold: f64,
        /// Node index if the test holds.
        left: u32,
        /// Node index otherwise.
        right: u32,
    },
    /// A linear-Gaussian leaf.
    Leaf(LinearGaussian),
}

impl TreeNode {
    /// The child a split sends `prev` to (`x_var ≤ θ` goes left); `None` for a leaf.
    #[inline]
    pub fn branch(&self, prev: &[f64]) -> Option<usize> {
        match self {
            TreeNode::Leaf(_) => None,
            TreeNode::Split {
                var,
                threshold,
                left,
                right,
            } => Some(if prev[*var as usize] <= *threshold {
                *left as usize
            } else {
                *right as usize
            }),
        }
    }
}

/// A model tree; the root is node 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelTree {
    /// The nodes.
    pub nodes: Vec<TreeNode>,
}

impl ModelTree {
    /// The leaf that applies to `prev`.
    #[inline]
    pub fn leaf(&self, prev: &[f64]) -> &LinearGaussian {
        let mut i = 0usize;
        loop {
            match &self.nodes[i] {
                TreeNode::Leaf(l) => return l,
                split => i = split.branch(prev).expect("a split has a branch"),
            }
        }
    }

    /// Number of leaves.
    pub fn leaves(&self) -> usize {
        self.nodes
            .iter()
            .filter(|n| matches!(n, TreeNode::Leaf(_)))
            .count()
    }

    /// Whether the node references and parents are in range for `width` variables.
    pub fn is_consistent(&self, width: usize) -> bool {
        let n = self.nodes.len() as u32;
        !self.nodes.is_empty()
            && self.nodes.iter().all(|node| match node {
                TreeNode::Split {
                    var, left, right, ..
                } => (*var as usize) < width && *left < n && *right < n,
                TreeNode::Leaf(l) => {
                    l.parents.len() == l.weights.len()
                        && l.parents.iter().all(|&p| (p as usize) < width)
                }
            })
    }
}

/// A source of more transitions, such as the simulator.
pub trait Oracle {
    /// Draws up to `attempts` new transitions `(prev, next)` (full state vectors) and returns
    /// those whose `prev` passes `accept`, stopping once `wanted` are found.
    fn draw(
        &mut self,
        accept: &dyn Fn(&[f64]) -> bool,
        wanted: usize,
        attempts: usize,
    ) -> Vec<(Vec<f64>, Vec<f64>)>;
}

/// Rows for one child: the values of `columns` of the earlier state, and the child's later value.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// State-vector indices of the stored columns.
    pub columns: Vec<usize>,
    /// Row-major values of `columns`.
    pub x: Vec<f64>,
    /// The child's value at the later slice.
    pub y: Vec<f64>,
}

impl Rows {
    /// Empty rows over `columns`.
    pub fn new(columns: Vec<usize>) -> Self {
        Self {
            columns,
            x: Vec::new(),
            y: Vec::new(),
        }
    }

    /// Adds a transition (full earlier state, child's later value).
    pub fn push(&mut self, prev: &[f64], y: f64) {
        self.x.extend(self.columns.iter().map(|&c| prev[c]));
        self.y.push(y);
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    fn value(&self, row: usize, col: usize) -> f64 {
        self.x[row * self.columns.len() + col]
    }
}

/// A held-out pair: the full earlier state and the child's later value.
pub type HeldOut = (Vec<f64>, f64);

/// The result of growing one tree.
#[derive(Debug, Clone, PartialEq)]
pub struct GrownTree {
    /// The pruned tree.
    pub tree: ModelTree,
    /// Oracle calls: (node depth, rows wanted, rows accepted).
    pub oracle_calls: Vec<(usize, usize, usize)>,
}

/// Grows, prunes and compacts a model tree for `child` with linear leaves on `parents`, testing
/// the variables `split_vars`. `rows` must store (at least) the columns of both; `held_out` are
/// (full earlier state, child's later value) pairs of trajectories not in `rows`.
pub fn grow_tree(
    rows: Rows,
    child: usize,
    parents: &[usize],
    split_vars: &[usize],
    held_out: &[HeldOut],
    settings: &TreeSettings,
    oracle: Option<&mut dyn Oracle>,
) -> GrownTree {
    let col = |v: usize| {
        rows.columns
            .iter()
            .position(|&c| c == v)
            .expect("rows store every parent and split variable")
    };
    let parent_cols: Vec<usize> = parents.iter().map(|&p| col(p)).collect();
    let split_cols: Vec<usize> = split_vars.iter().map(|&s| col(s)).collect();
    let n = rows.len();
    let mut g = Grower {
        rows,
        parents: parents.to_vec(),
        parent_cols,
        split_cols,
        child,
        settings,
        oracle,
        nodes: Vec::new(),
        leaves: 0,
        oracle_calls: Vec::new(),
    };
    g.grow((0..n).collect(), 0, &mut Vec::new());
    let mut nodes = g.nodes;
    prune(&mut nodes, 0, held_out);
    // Compact: keep only nodes reachable from the root.
    let out = compact(&nodes);
    GrownTree {
        tree: ModelTree { nodes: out },
        oracle_calls: g.oracle_calls,
    }
}
