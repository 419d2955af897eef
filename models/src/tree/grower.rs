//! Greedy top-down growth of one model tree, asking the oracle for rows where a node is short.

use tracing::info;

use super::stats::{LeastSquares, Stats};
use super::{Oracle, Rows, TreeNode, TreeSettings};
use crate::linear::{LinearGaussian, SIGMA_ABSOLUTE_FLOOR, SIGMA_RELATIVE_FLOOR};

pub(super) struct Grower<'s, 'o> {
    pub(super) rows: Rows,
    pub(super) parents: Vec<usize>,
    pub(super) parent_cols: Vec<usize>,
    pub(super) split_cols: Vec<usize>,
    pub(super) child: usize,
    pub(super) settings: &'s TreeSettings,
    pub(super) oracle: Option<&'o mut dyn Oracle>,
    pub(super) nodes: Vec<(TreeNode, Option<LinearGaussian>)>,
    pub(super) leaves: usize,
    /// Oracle calls, for tests and logs: (node path length, rows wanted, rows accepted).
    pub(super) oracle_calls: Vec<(usize, usize, usize)>,
}

fn z_of(rows: &Rows, r: usize, parent_cols: &[usize], z: &mut [f64]) {
    for (i, &c) in parent_cols.iter().enumerate() {
        z[i] = rows.value(r, c);
    }
    z[parent_cols.len()] = rows.y[r];
}

/// A leaf from a least-squares fit on `n` rows of `parents`: σ from the residuals, floored
/// relative to the child's spread `y_std` and absolutely.
fn leaf_from_fit(
    parents: Vec<u16>,
    (weights, intercept, rss, tss): LeastSquares,
    n: f64,
    y_std: f64,
) -> LinearGaussian {
    let sigma = (rss / n)
        .sqrt()
        .max(SIGMA_RELATIVE_FLOOR * y_std)
        .max(SIGMA_ABSOLUTE_FLOOR);
    let train_r2 = if tss > 0.0 { 1.0 - rss / tss } else { 1.0 };
    LinearGaussian::from_fit(parents, weights, intercept, sigma, train_r2)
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
        let Some(fit) = s.solve() else {
            return LinearGaussian::constant(s.mean[p], y_std.max(SIGMA_ABSOLUTE_FLOOR));
        };
        leaf_from_fit(
            self.parents.iter().map(|&j| j as u16).collect(),
            fit,
            s.n,
            y_std,
        )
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
        leaf_from_fit(
            chosen
                .iter()
                .map(|&c| self.rows.columns[c] as u16)
                .collect(),
            fit,
            s.n,
            y_std,
        )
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

    pub(super) fn grow(
        &mut self,
        idx: Vec<usize>,
        depth: usize,
        path: &mut Vec<(usize, f64, bool)>,
    ) -> u32 {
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
