//! A model's CPDs packed for scoring and prediction: every weight, parent, leaf and tree node
//! of a [`DbnModel`] in a few contiguous arrays, in the order scoring reads them.
//!
//! The trained model keeps each linear-Gaussian's parents and weights in vectors of their own
//! (two heap blocks per CPD, more per tree). Scoring one transition then touches a few hundred
//! scattered cache lines, and the monitor scores once every tick after sleeping while the
//! plant and controller ran on the same cores: the lines are cold, and their misses, not the
//! arithmetic, set the tail of the per-tick cost. Packed, the same numbers are one sequential
//! stream the hardware prefetcher follows, a fraction of the lines.
//!
//! The arithmetic is the model's own, term for term and in the same order, so a packed
//! model's NLL and excess are bit-identical to [`DbnModel::score_with_excess`], and its
//! one-step predictions and rollouts to [`DbnModel::predict`] and [`DbnModel::rollout`]
//! (tested). A rollout is where packing pays most: k steps of every CPD's mean, where the
//! model's own prediction also scans each linear CPD's parents twice per step to find the
//! ones of the later slice; the packed model knows its prediction order from the start.

use crate::linear::{LinearGaussian, nll_and_excess};
use crate::model::{Cpd, DbnModel};
use crate::tree::TreeNode;

/// A linear-Gaussian: its weights are `weights[first .. first + len]`, their parents
/// `parents[first .. first + len]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leaf {
    intercept: f64,
    inv_sigma: f64,
    log_sigma: f64,
    first: u32,
    len: u32,
}

/// A tree node: a split on `prev[var] ≤ threshold` (children `left`, `right`, indices into
/// the node array), or, when `leaf` is not [`NO_LEAF`], a leaf.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    threshold: f64,
    var: u32,
    left: u32,
    right: u32,
    leaf: u32,
}

/// `Node::leaf` of a split.
const NO_LEAF: u32 = u32::MAX;

/// What predicts one variable.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    /// Not modeled: contributes 0.
    Unmodeled,
    /// A linear-Gaussian, by index into the leaves.
    Linear(u32),
    /// A model tree, by the index of its root node.
    Tree(u32),
}

/// The scoring part of a [`DbnModel`], packed ([module docs](self)). Built once at start-up;
/// scoring allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct CompiledModel {
    width: usize,
    slots: Vec<Slot>,
    leaves: Vec<Leaf>,
    nodes: Vec<Node>,
    /// Every leaf's standard deviation, by leaf index: only prediction reads it, so it stays
    /// out of [`Leaf`], which scoring streams through (32 bytes, two to a cache line).
    sigmas: Vec<f64>,
    /// The variables in the order a prediction computes them: those without a later-slice
    /// parent (unmodeled ones included) first, then those conditioned on them, each part in
    /// index order, as [`DbnModel::predict`] does.
    predict_order: Vec<u32>,
    /// Every leaf's weights, leaf after leaf.
    weights: Vec<f64>,
    /// The parent of each weight: `j < n` is variable j of the earlier slice, `n + j` of the
    /// later slice (two bytes, as the model stores them: a third of a separate index's lines).
    parents: Vec<u16>,
}

impl CompiledModel {
    /// Packs `model`'s CPDs, variable by variable (a tree's nodes in their own order, each
    /// leaf's terms after the ones before it).
    pub fn new(model: &DbnModel) -> Self {
        let mut packed = Self {
            width: model.width(),
            slots: Vec::with_capacity(model.cpds.len()),
            leaves: Vec::new(),
            nodes: Vec::new(),
            sigmas: Vec::new(),
            predict_order: Vec::with_capacity(model.cpds.len()),
            weights: Vec::new(),
            parents: Vec::new(),
        };
        let n = model.width();
        let later = |c: &Option<Cpd>| c.as_ref().is_some_and(|c| c.has_later_parent(n));
        for conditioned in [false, true] {
            packed.predict_order.extend(
                (0..model.cpds.len() as u32)
                    .filter(|&i| later(&model.cpds[i as usize]) == conditioned),
            );
        }
        for cpd in &model.cpds {
            let slot = match cpd {
                None => Slot::Unmodeled,
                Some(Cpd::Linear(l)) => Slot::Linear(packed.push_leaf(l)),
                Some(Cpd::Tree(t)) => {
                    let root = packed.nodes.len() as u32;
                    for node in &t.nodes {
                        let packed_node = match node {
                            TreeNode::Split {
                                var,
                                threshold,
                                left,
                                right,
                            } => Node {
                                threshold: *threshold,
                                var: u32::from(*var),
                                left: root + left,
                                right: root + right,
                                leaf: NO_LEAF,
                            },
                            TreeNode::Leaf(l) => Node {
                                threshold: 0.0,
                                var: 0,
                                left: 0,
                                right: 0,
                                leaf: packed.push_leaf(l),
                            },
                        };
                        packed.nodes.push(packed_node);
                    }
                    Slot::Tree(root)
                }
            };
            packed.slots.push(slot);
        }
        packed
    }

    fn push_leaf(&mut self, l: &LinearGaussian) -> u32 {
        let first = self.weights.len() as u32;
        self.weights.extend(&l.weights);
        self.parents.extend(&l.parents);
        self.sigmas.push(l.sigma);
        self.leaves.push(Leaf {
            intercept: l.intercept,
            inv_sigma: l.inv_sigma,
            log_sigma: l.log_sigma,
            first,
            len: l.parents.len() as u32,
        });
        (self.leaves.len() - 1) as u32
    }

    /// Number of variables of the state vector.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Bytes the packed arrays hold: what one scoring pass reads at most.
    pub fn packed_bytes(&self) -> usize {
        use std::mem::size_of;
        self.slots.len() * size_of::<Slot>()
            + self.leaves.len() * size_of::<Leaf>()
            + self.nodes.len() * size_of::<Node>()
            + self.weights.len() * size_of::<f64>()
            + self.parents.len() * size_of::<u16>()
    }

    /// The index of the leaf that predicts variable `var` from `prev` (`None`: not modeled).
    #[inline]
    fn leaf_of(&self, var: usize, prev: &[f64]) -> Option<usize> {
        match self.slots[var] {
            Slot::Unmodeled => None,
            Slot::Linear(l) => Some(l as usize),
            Slot::Tree(root) => Some(self.tree_leaf_index(root, prev)),
        }
    }

    /// [`DbnModel::predict`], bit for bit: the most likely next state (means) into `out`;
    /// unmodeled variables keep their value. No allocation.
    pub fn predict(&self, prev: &[f64], out: &mut [f64]) {
        self.predict_in(&self.predict_order, prev, out);
    }

    /// The prediction order ([`Self::predict`]'s) of `targets` and every variable they depend
    /// on, directly or through others, in either slice: parents of every leaf, split variables
    /// of every tree. A prediction restricted to it ([`Self::predict_in`]) computes those
    /// variables bit for bit as a full one, whatever the others hold.
    pub fn order_for(&self, targets: &[usize]) -> Vec<u32> {
        let n = self.width;
        let mut needed = vec![false; n];
        let mut stack: Vec<usize> = targets.to_vec();
        while let Some(v) = stack.pop() {
            if std::mem::replace(&mut needed[v], true) {
                continue;
            }
            let leaf_parents = |leaf: &Leaf, stack: &mut Vec<usize>| {
                let range = leaf.first as usize..(leaf.first + leaf.len) as usize;
                stack.extend(self.parents[range].iter().map(|&p| p as usize % n));
            };
            match self.slots[v] {
                Slot::Unmodeled => {}
                Slot::Linear(l) => leaf_parents(&self.leaves[l as usize], &mut stack),
                Slot::Tree(root) => {
                    let mut pending = vec![root as usize];
                    while let Some(i) = pending.pop() {
                        let node = &self.nodes[i];
                        if node.leaf != NO_LEAF {
                            leaf_parents(&self.leaves[node.leaf as usize], &mut stack);
                        } else {
                            stack.push(node.var as usize);
                            pending.extend([node.left as usize, node.right as usize]);
                        }
                    }
                }
            }
        }
        self.predict_order
            .iter()
            .copied()
            .filter(|&i| needed[i as usize])
            .collect()
    }

    /// [`Self::predict`] of the variables of `order` only (from [`Self::order_for`]); the
    /// others of `out` are left as they are. No allocation.
    pub fn predict_in(&self, order: &[u32], prev: &[f64], out: &mut [f64]) {
        for &i in order {
            let i = i as usize;
            out[i] = match self.leaf_of(i, prev) {
                Some(leaf) => self.mean(&self.leaves[leaf], prev, out),
                None => prev[i],
            };
        }
    }

    /// [`DbnModel::rollout`], bit for bit: the means rolled forward `steps` times from `start`
    /// into `out` (`steps × width`); `scratch` must hold one state. No allocation.
    pub fn rollout(&self, start: &[f64], steps: usize, scratch: &mut [f64], out: &mut [f64]) {
        crate::model::roll_forward(start, steps, scratch, out, |prev, next| {
            self.predict(prev, next)
        });
    }

    /// [`Cpd::mean_sigma`] of variable `var`, bit for bit: its predicted mean and standard
    /// deviation given both slices (`None`: not modeled).
    #[inline]
    pub fn mean_sigma(&self, var: usize, prev: &[f64], next: &[f64]) -> Option<(f64, f64)> {
        let leaf = self.leaf_of(var, prev)?;
        Some((self.mean(&self.leaves[leaf], prev, next), self.sigmas[leaf]))
    }

    /// The leaf of the tree rooted at `root` that applies to `prev`.
    #[inline]
    fn tree_leaf(&self, root: u32, prev: &[f64]) -> &Leaf {
        &self.leaves[self.tree_leaf_index(root, prev)]
    }

    /// The index of the leaf of the tree rooted at `root` that applies to `prev`.
    #[inline]
    fn tree_leaf_index(&self, root: u32, prev: &[f64]) -> usize {
        let mut i = root as usize;
        loop {
            let node = &self.nodes[i];
            if node.leaf != NO_LEAF {
                return node.leaf as usize;
            }
            i = if prev[node.var as usize] <= node.threshold {
                node.left
            } else {
                node.right
            } as usize;
        }
    }

    /// The leaf's mean: the intercept plus each weighted parent, in the trained order.
    #[inline]
    fn mean(&self, leaf: &Leaf, prev: &[f64], next: &[f64]) -> f64 {
        let n = prev.len();
        let mut m = leaf.intercept;
        let range = leaf.first as usize..(leaf.first + leaf.len) as usize;
        for (&p, w) in self.parents[range.clone()].iter().zip(&self.weights[range]) {
            let p = p as usize;
            m += w * if p < n { prev[p] } else { next[p - n] };
        }
        m
    }

    /// [`DbnModel::score_with_excess`], bit for bit: the total NLL of `prev → next`, each
    /// variable's term into `per_var` and its excess into `excess` (0 for unmodeled
    /// variables). No allocation.
    pub fn score_with_excess(
        &self,
        prev: &[f64],
        next: &[f64],
        per_var: &mut [f64],
        excess: &mut [f64],
    ) -> f64 {
        let mut total = 0.0;
        for (i, slot) in self.slots.iter().enumerate() {
            let leaf = match *slot {
                Slot::Unmodeled => {
                    per_var[i] = 0.0;
                    excess[i] = 0.0;
                    continue;
                }
                Slot::Linear(l) => &self.leaves[l as usize],
                Slot::Tree(root) => self.tree_leaf(root, prev),
            };
            let mean = self.mean(leaf, prev, next);
            let (term, over) = nll_and_excess(mean, next[i], leaf.inv_sigma, leaf.log_sigma);
            per_var[i] = term;
            excess[i] = over;
            total += term;
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ModelKind, TrainingManifest};
    use crate::schema::{Group, Schema, VariableSpec};
    use crate::tree::ModelTree;

    fn lg(parents: Vec<u16>, weights: Vec<f64>, intercept: f64, sigma: f64) -> LinearGaussian {
        LinearGaussian::from_fit(parents, weights, intercept, sigma, 0.9)
    }

    /// Draws uniform on [-3, 3) from `seed` (xorshift): the test states.
    fn uniform_draws(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
        }
    }

    /// A 4-variable model: a linear CPD with a later-slice parent, a two-level tree, an
    /// unmodeled variable and a constant.
    fn model() -> DbnModel {
        let tree = ModelTree {
            nodes: vec![
                TreeNode::Split {
                    var: 0,
                    threshold: 0.25,
                    left: 1,
                    right: 2,
                },
                TreeNode::Leaf(lg(vec![1, 2], vec![0.5, -1.5], 0.1, 0.2)),
                TreeNode::Split {
                    var: 3,
                    threshold: -1.0,
                    left: 3,
                    right: 4,
                },
                TreeNode::Leaf(lg(vec![0], vec![2.0], -0.3, 0.05)),
                TreeNode::Leaf(lg(vec![], vec![], 1.0, 3.0)),
            ],
        };
        let variables = (0..4)
            .map(|i| VariableSpec {
                name: format!("x{i}"),
                group: Group::Hardware,
                unit: String::new(),
            })
            .collect();
        DbnModel {
            kind: ModelKind::Hs,
            schema: Schema::new(variables),
            cpds: vec![
                Some(Cpd::Linear(lg(
                    vec![0, 5, 3],
                    vec![0.9, 0.3, -0.2],
                    0.01,
                    0.1,
                ))),
                Some(Cpd::Tree(tree)),
                None,
                Some(Cpd::Linear(LinearGaussian::constant(2.0, 1e-3))),
            ],
            candidates: vec![vec![]; 4],
            rounds: vec![],
            training_transitions: 0,
            manifest: TrainingManifest {
                source: "test".into(),
                trajectories: 0,
                seed: 0,
                note: String::new(),
            },
            calibration: None,
            tick_period_ns: 500_000,
            lookahead: None,
            envelope: None,
            group_cusum: None,
            rate_check: None,
            relation_check: None,
        }
    }

    #[test]
    fn packed_scores_are_bit_identical_to_the_models() {
        let m = model();
        let packed = CompiledModel::new(&m);
        let mut draw = uniform_draws(0x2545_f491_4f6c_dd1du64);
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        let (mut ea, mut eb) = ([0.0; 4], [0.0; 4]);
        let mut reached = [0usize; 3];
        for _ in 0..2000 {
            let prev: Vec<f64> = (0..4).map(|_| draw()).collect();
            let next: Vec<f64> = (0..4).map(|_| draw()).collect();
            let want = m.score_with_excess(&prev, &next, &mut a, &mut ea);
            let got = packed.score_with_excess(&prev, &next, &mut b, &mut eb);
            assert_eq!(want.to_bits(), got.to_bits());
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
            assert_eq!(ea.map(f64::to_bits), eb.map(f64::to_bits));
            reached[match (prev[0] <= 0.25, prev[3] <= -1.0) {
                (true, _) => 0,
                (false, true) => 1,
                (false, false) => 2,
            }] += 1;
        }
        // Every leaf of the tree was exercised, not one branch only.
        assert!(reached.iter().all(|&r| r > 100), "{reached:?}");
        assert_eq!(b[2], 0.0);
        assert_eq!(eb[2], 0.0);
    }

    #[test]
    fn packed_predictions_and_rollouts_are_bit_identical_to_the_models() {
        let m = model();
        let packed = CompiledModel::new(&m);
        assert_eq!(
            packed.predict_order,
            vec![1, 2, 3, 0],
            "x0 reads the later slice's x1: it comes last"
        );
        let mut draw = uniform_draws(0x9e37_79b9_7f4a_7c15u64);
        for _ in 0..500 {
            let prev: Vec<f64> = (0..4).map(|_| draw()).collect();
            let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
            m.predict(&prev, &mut a);
            packed.predict(&prev, &mut b);
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
            assert_eq!(b[2], prev[2], "an unmodeled variable keeps its value");
            for var in 0..4 {
                let want = m.cpds[var].as_ref().map(|c| c.mean_sigma(&prev, &a));
                let got = packed.mean_sigma(var, &prev, &b);
                assert_eq!(
                    want.map(|(x, s)| (x.to_bits(), s.to_bits())),
                    got.map(|(x, s)| (x.to_bits(), s.to_bits())),
                    "variable {var}"
                );
            }
            let steps = 7;
            let (mut sa, mut sb) = ([0.0; 4], [0.0; 4]);
            let (mut ra, mut rb) = (vec![0.0; 4 * steps], vec![0.0; 4 * steps]);
            m.rollout(&prev, steps, &mut sa, &mut ra);
            packed.rollout(&prev, steps, &mut sb, &mut rb);
            assert!(ra.iter().zip(&rb).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
    }

    #[test]
    fn a_restricted_prediction_order_holds_what_its_targets_depend_on() {
        let packed = CompiledModel::new(&model());
        assert_eq!(
            packed.order_for(&[3]),
            vec![3],
            "a constant depends on nothing"
        );
        assert_eq!(
            packed.order_for(&[2]),
            vec![2],
            "an unmodeled variable keeps its value"
        );
        // x1's tree splits on x0 and x3 and its leaves read x0, x1 and x2; x0 reads x3 and the
        // later slice's x1: everything, in the full order.
        assert_eq!(packed.order_for(&[1]), packed.predict_order);
        let prev = [0.7, -0.2, 1.3, 0.4];
        let (mut full, mut part) = ([0.0; 4], [f64::NAN; 4]);
        packed.predict(&prev, &mut full);
        packed.predict_in(&packed.order_for(&[3]), &prev, &mut part);
        assert_eq!(part[3].to_bits(), full[3].to_bits());
        assert!(part[..3].iter().all(|v| v.is_nan()), "the others untouched");
    }

    #[test]
    fn packing_keeps_every_term_and_node() {
        let packed = CompiledModel::new(&model());
        assert_eq!(packed.width(), 4);
        assert_eq!(packed.nodes.len(), 5);
        assert_eq!(
            packed.leaves.len(),
            5,
            "two linear CPDs and three tree leaves"
        );
        assert_eq!(packed.weights.len(), 3 + 2 + 1);
        assert_eq!(packed.parents.len(), packed.weights.len());
        assert_eq!(packed.sigmas.len(), packed.leaves.len());
        assert!(packed.packed_bytes() > 0);
    }
}
