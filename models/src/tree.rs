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

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use tracing::info;

use crate::linear::{LinearGaussian, SIGMA_ABSOLUTE_FLOOR, SIGMA_RELATIVE_FLOOR};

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
                TreeNode::Split {
                    var,
                    threshold,
                    left,
                    right,
                } => {
                    i = if prev[*var as usize] <= *threshold {
                        *left as usize
                    } else {
                        *right as usize
                    };
                }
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

/// A least-squares fit: weights, intercept, residual and total sums of squares.
type LeastSquares = (Vec<f64>, f64, f64, f64);

/// Sufficient statistics of `[x_P; y]` for a set of rows: count, mean and centred co-moment,
/// in flat arrays so that adding a row allocates nothing.
#[derive(Debug, Clone)]
struct Stats {
    k: usize,
    /// Ridge relative to each coordinate's own co-moment.
    ridge: f64,
    n: f64,
    mean: Vec<f64>,
    c: Vec<f64>,
    scratch: Vec<f64>,
}

impl Stats {
    fn new(k: usize, ridge: f64) -> Self {
        Self {
            k,
            ridge,
            n: 0.0,
            mean: vec![0.0; k],
            c: vec![0.0; k * k],
            scratch: vec![0.0; k],
        }
    }

    /// Welford's rank-1 update.
    fn add(&mut self, z: &[f64]) {
        self.n += 1.0;
        let k = self.k;
        for i in 0..k {
            let d = z[i] - self.mean[i];
            self.scratch[i] = d;
            self.mean[i] += d / self.n;
        }
        for i in 0..k {
            let di = self.scratch[i];
            for j in 0..k {
                self.c[i * k + j] += di * (z[j] - self.mean[j]);
            }
        }
    }

    /// Chan's merge.
    fn merge(&mut self, o: &Stats) {
        if o.n == 0.0 {
            return;
        }
        if self.n == 0.0 {
            self.n = o.n;
            self.mean.copy_from_slice(&o.mean);
            self.c.copy_from_slice(&o.c);
            return;
        }
        let k = self.k;
        let n = self.n + o.n;
        let f = self.n * o.n / n;
        for i in 0..k {
            let di = o.mean[i] - self.mean[i];
            for j in 0..k {
                let dj = o.mean[j] - self.mean[j];
                self.c[i * k + j] += o.c[i * k + j] + di * dj * f;
            }
        }
        for i in 0..k {
            self.mean[i] += (o.mean[i] - self.mean[i]) * (o.n / n);
        }
        self.n = n;
    }

    /// Weights, intercept, RSS and TSS of y (the last coordinate) on the others.
    fn solve(&self) -> Option<LeastSquares> {
        let k = self.k;
        let p = k - 1;
        let tss = self.c[p * k + p].max(0.0);
        if p == 0 || self.n < (p + 2) as f64 {
            return None;
        }
        let mut cxx = DMatrix::<f64>::zeros(p, p);
        let mut cxy = DVector::<f64>::zeros(p);
        for i in 0..p {
            for j in 0..p {
                cxx[(i, j)] = self.c[i * k + j];
            }
            cxx[(i, i)] += self.ridge * self.c[i * k + i].abs().max(1e-300);
            cxy[i] = self.c[i * k + p];
        }
        let w = cxx.cholesky()?.solve(&cxy);
        let rss = (tss - w.dot(&cxy)).max(0.0);
        let intercept = self.mean[p] - (0..p).map(|i| w[i] * self.mean[i]).sum::<f64>();
        Some((w.iter().copied().collect(), intercept, rss, tss))
    }

    /// Weights, intercept, RSS and TSS of y (the last coordinate) on the coordinates `subset`.
    fn solve_subset(&self, subset: &[usize]) -> Option<LeastSquares> {
        let k = self.k;
        let y = k - 1;
        let p = subset.len();
        let tss = self.c[y * k + y].max(0.0);
        if self.n < (p + 2) as f64 {
            return None;
        }
        if p == 0 {
            return Some((Vec::new(), self.mean[y], tss, tss));
        }
        let mut cxx = DMatrix::<f64>::zeros(p, p);
        let mut cxy = DVector::<f64>::zeros(p);
        for (a, &i) in subset.iter().enumerate() {
            for (b, &j) in subset.iter().enumerate() {
                cxx[(a, b)] = self.c[i * k + j];
            }
            cxx[(a, a)] += self.ridge * self.c[i * k + i].abs().max(1e-300);
            cxy[a] = self.c[i * k + y];
        }
        let w = cxx.cholesky()?.solve(&cxy);
        let rss = (tss - w.dot(&cxy)).max(0.0);
        let intercept = self.mean[y]
            - subset
                .iter()
                .enumerate()
                .map(|(a, &i)| w[a] * self.mean[i])
                .sum::<f64>();
        Some((w.iter().copied().collect(), intercept, rss, tss))
    }

    /// Residual sum of squares of y on x, and the TSS.
    fn rss(&self) -> (f64, f64) {
        let tss = self.c[self.k * self.k - 1].max(0.0);
        self.solve()
            .map_or((tss, tss), |(_, _, rss, tss)| (rss, tss))
    }
}

struct Grower<'s, 'o> {
    rows: Rows,
    parents: Vec<usize>,
    parent_cols: Vec<usize>,
    split_cols: Vec<usize>,
    child: usize,
    settings: &'s TreeSettings,
    oracle: Option<&'o mut dyn Oracle>,
    nodes: Vec<(TreeNode, Option<LinearGaussian>)>,
    leaves: usize,
    /// Oracle calls, for tests and logs: (node path length, rows wanted, rows accepted).
    oracle_calls: Vec<(usize, usize, usize)>,
}

fn z_of(rows: &Rows, r: usize, parent_cols: &[usize], z: &mut [f64]) {
    for (i, &c) in parent_cols.iter().enumerate() {
        z[i] = rows.value(r, c);
    }
    z[parent_cols.len()] = rows.y[r];
}

impl Grower<'_, '_> {
    fn fit_leaf(&self, idx: &[usize]) -> LinearGaussian {
        if self.settings.leaf_parents > 0 {
            return self.fit_leaf_selecting(idx);
        }
        let p = self.parent_cols.len();
        let mut s = Stats::new(p + 1, self.settings.ridge);
        let mut z = vec![0.0; p + 1];
        for &r in idx {
            z_of(&self.rows, r, &self.parent_cols, &mut z);
            s.add(&z);
        }
        let y_std = (s.c[(p + 1) * (p + 1) - 1] / s.n.max(1.0)).max(0.0).sqrt();
        let Some((w, intercept, rss, tss)) = s.solve() else {
            return LinearGaussian::constant(s.mean[p], y_std.max(SIGMA_ABSOLUTE_FLOOR));
        };
        let sigma = (rss / s.n)
            .sqrt()
            .max(SIGMA_RELATIVE_FLOOR * y_std)
            .max(SIGMA_ABSOLUTE_FLOOR);
        LinearGaussian {
            parents: self.parents.iter().map(|&j| j as u16).collect(),
            weights: w,
            intercept,
            sigma,
            log_sigma: sigma.ln(),
            inv_sigma: 1.0 / sigma,
            train_r2: if tss > 0.0 { 1.0 - rss / tss } else { 1.0 },
        }
    }

    /// A leaf on parents chosen for this node: greedy forward selection over every stored
    /// column, starting from none, while the log-likelihood gain beats the penalty.
    fn fit_leaf_selecting(&self, idx: &[usize]) -> LinearGaussian {
        let m = self.rows.columns.len();
        let mut s = Stats::new(m + 1, self.settings.ridge);
        let mut z = vec![0.0; m + 1];
        for &r in idx {
            z[..m].copy_from_slice(&self.rows.x[r * m..(r + 1) * m]);
            z[m] = self.rows.y[r];
            s.add(&z);
        }
        let y_std = (s.c[(m + 1) * (m + 1) - 1] / s.n.max(1.0)).max(0.0).sqrt();
        let penalty = self.settings.leaf_penalty * s.n.max(2.0).ln();
        let mut chosen: Vec<usize> = Vec::new();
        let Some(mut fit) = s.solve_subset(&chosen) else {
            return LinearGaussian::constant(s.mean[m], y_std.max(SIGMA_ABSOLUTE_FLOOR));
        };
        let floor = (SIGMA_RELATIVE_FLOOR * y_std)
            .max(SIGMA_ABSOLUTE_FLOOR)
            .powi(2)
            * s.n;
        while chosen.len() < self.settings.leaf_parents {
            let mut best: Option<(usize, LeastSquares)> = None;
            for c in 0..m {
                if chosen.contains(&c) {
                    continue;
                }
                let mut trial = chosen.clone();
                trial.push(c);
                if let Some(f) = s.solve_subset(&trial)
                    && best.as_ref().is_none_or(|(_, b)| f.2 < b.2)
                {
                    best = Some((c, f));
                }
            }
            let Some((c, f)) = best else { break };
            let gain = 0.5 * s.n * (fit.2.max(floor) / f.2.max(floor)).ln();
            if gain <= penalty {
                break;
            }
            chosen.push(c);
            fit = f;
        }
        let (w, intercept, rss, tss) = fit;
        let sigma = (rss / s.n)
            .sqrt()
            .max(SIGMA_RELATIVE_FLOOR * y_std)
            .max(SIGMA_ABSOLUTE_FLOOR);
        LinearGaussian {
            parents: chosen
                .iter()
                .map(|&c| self.rows.columns[c] as u16)
                .collect(),
            weights: w,
            intercept,
            sigma,
            log_sigma: sigma.ln(),
            inv_sigma: 1.0 / sigma,
            train_r2: if tss > 0.0 { 1.0 - rss / tss } else { 1.0 },
        }
    }

    fn best_split(&self, idx: &[usize]) -> Option<(usize, f64, f64)> {
        let p = self.parent_cols.len();
        let mut total = Stats::new(p + 1, self.settings.ridge);
        let mut zs = vec![0.0; idx.len() * (p + 1)];
        for (k, &r) in idx.iter().enumerate() {
            z_of(
                &self.rows,
                r,
                &self.parent_cols,
                &mut zs[k * (p + 1)..(k + 1) * (p + 1)],
            );
            total.add(&zs[k * (p + 1)..(k + 1) * (p + 1)]);
        }
        let (rss_node, tss) = total.rss();
        if tss <= 0.0 {
            return None;
        }
        let mut best: Option<(usize, f64, f64)> = None;
        for &col in &self.split_cols {
            let mut values: Vec<f64> = idx.iter().map(|&r| self.rows.value(r, col)).collect();
            values.sort_by(f64::total_cmp);
            let mut edges: Vec<f64> = (1..self.settings.bins)
                .map(|b| values[b * values.len() / self.settings.bins])
                .collect();
            edges.dedup();
            edges.retain(|e| *e < *values.last().expect("rows"));
            if edges.is_empty() {
                continue;
            }
            let mut bins: Vec<Stats> = (0..=edges.len())
                .map(|_| Stats::new(p + 1, self.settings.ridge))
                .collect();
            for (k, &r) in idx.iter().enumerate() {
                let v = self.rows.value(r, col);
                let b = edges.partition_point(|e| *e < v);
                bins[b].add(&zs[k * (p + 1)..(k + 1) * (p + 1)]);
            }
            // Suffix sums for the right sides (not parent − left, to avoid cancellation).
            let mut suffix: Vec<Stats> =
                vec![Stats::new(p + 1, self.settings.ridge); bins.len() + 1];
            for b in (0..bins.len()).rev() {
                let mut s = suffix[b + 1].clone();
                s.merge(&bins[b]);
                suffix[b] = s;
            }
            let mut left = Stats::new(p + 1, self.settings.ridge);
            for (e, &edge) in edges.iter().enumerate() {
                left.merge(&bins[e]);
                let right = &suffix[e + 1];
                if left.n < self.settings.min_leaf as f64 || right.n < self.settings.min_leaf as f64
                {
                    continue;
                }
                let gain = (rss_node - left.rss().0 - right.rss().0) / tss;
                if best.is_none_or(|(_, _, g)| gain > g) {
                    best = Some((col, edge, gain));
                }
            }
        }
        best.filter(|(_, _, g)| *g >= self.settings.min_gain)
    }

    fn grow(&mut self, idx: Vec<usize>, depth: usize, path: &mut Vec<(usize, f64, bool)>) -> u32 {
        let mut idx = idx;
        let can_split =
            depth < self.settings.max_depth && self.leaves + 1 < self.settings.max_leaves;
        if can_split && idx.len() < 4 * self.settings.min_leaf {
            self.ask_oracle(&mut idx, path);
        }
        let own = self.fit_leaf(&idx);
        let me = self.nodes.len() as u32;
        self.nodes.push((TreeNode::Leaf(own.clone()), Some(own)));
        if !can_split || idx.len() < 2 * self.settings.min_leaf {
            self.leaves += 1;
            return me;
        }
        let Some((col, threshold, _gain)) = self.best_split(&idx) else {
            self.leaves += 1;
            return me;
        };
        let (l, r): (Vec<usize>, Vec<usize>) = idx
            .iter()
            .partition(|&&i| self.rows.value(i, col) <= threshold);
        path.push((col, threshold, true));
        let left = self.grow(l, depth + 1, path);
        path.pop();
        path.push((col, threshold, false));
        let right = self.grow(r, depth + 1, path);
        path.pop();
        let node = self.nodes[me as usize].1.clone();
        self.nodes[me as usize] = (
            TreeNode::Split {
                var: self.rows.columns[col] as u16,
                threshold,
                left,
                right,
            },
            node,
        );
        me
    }

    fn ask_oracle(&mut self, idx: &mut Vec<usize>, path: &[(usize, f64, bool)]) {
        let Some(oracle) = self.oracle.as_deref_mut() else {
            return;
        };
        let wanted = 4 * self.settings.min_leaf - idx.len();
        let tests: Vec<(usize, f64, bool)> = path
            .iter()
            .map(|&(c, t, le)| (self.rows.columns[c], t, le))
            .collect();
        let accept = |prev: &[f64]| tests.iter().all(|&(var, t, le)| (prev[var] <= t) == le);
        let got = oracle.draw(&accept, wanted, self.settings.oracle_budget);
        let accepted = got.len();
        for (prev, next) in got {
            self.rows.push(&prev, next[self.child]);
            idx.push(self.rows.len() - 1);
        }
        self.oracle_calls.push((path.len(), wanted, accepted));
        if accepted < wanted {
            info!(
                child = self.child,
                depth = path.len(),
                wanted,
                accepted,
                "oracle gave up: the node becomes a leaf if still short of rows"
            );
        }
    }
}

/// A held-out pair: the full earlier state and the child's later value.
pub type HeldOut = (Vec<f64>, f64);

/// Validation NLL of a subtree on held-out rows that reach it.
fn subtree_nll(
    nodes: &[(TreeNode, Option<LinearGaussian>)],
    i: usize,
    prev: &[f64],
    y: f64,
) -> f64 {
    match &nodes[i].0 {
        TreeNode::Leaf(l) => l.nll(prev, y),
        TreeNode::Split {
            var,
            threshold,
            left,
            right,
        } => {
            let next = if prev[*var as usize] <= *threshold {
                *left
            } else {
                *right
            };
            subtree_nll(nodes, next as usize, prev, y)
        }
    }
}

fn prune(nodes: &mut Vec<(TreeNode, Option<LinearGaussian>)>, i: usize, held: &[HeldOut]) {
    let TreeNode::Split {
        var,
        threshold,
        left,
        right,
    } = nodes[i].0.clone()
    else {
        return;
    };
    let (l, r): (Vec<HeldOut>, Vec<HeldOut>) = held
        .iter()
        .cloned()
        .partition(|(p, _)| p[var as usize] <= threshold);
    prune(nodes, left as usize, &l);
    prune(nodes, right as usize, &r);
    let own = nodes[i].1.clone().expect("every node keeps its fit");
    let as_tree: f64 = held.iter().map(|(p, y)| subtree_nll(nodes, i, p, *y)).sum();
    let as_leaf: f64 = held.iter().map(|(p, y)| own.nll(p, *y)).sum();
    if held.is_empty() || as_leaf <= as_tree {
        nodes[i].0 = TreeNode::Leaf(own);
    }
}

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
    let mut out = Vec::new();
    fn copy(
        nodes: &[(TreeNode, Option<LinearGaussian>)],
        i: usize,
        out: &mut Vec<TreeNode>,
    ) -> u32 {
        let me = out.len() as u32;
        out.push(nodes[i].0.clone());
        if let TreeNode::Split {
            var,
            threshold,
            left,
            right,
        } = nodes[i].0.clone()
        {
            let l = copy(nodes, left as usize, out);
            let r = copy(nodes, right as usize, out);
            out[me as usize] = TreeNode::Split {
                var,
                threshold,
                left: l,
                right: r,
            };
        }
        me
    }
    copy(&nodes, 0, &mut out);
    GrownTree {
        tree: ModelTree { nodes: out },
        oracle_calls: g.oracle_calls,
    }
}
