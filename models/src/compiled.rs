//! A model's CPDs packed for scoring: every weight, parent, leaf and tree node of a
//! [`DbnModel`] in a few contiguous arrays, in the order scoring reads them.
//!
//! The trained model keeps each linear-Gaussian's parents and weights in vectors of their own
//! (two heap blocks per CPD, more per tree). Scoring one transition then touches a few hundred
//! scattered cache lines, and the monitor scores once every tick after sleeping while the
//! plant and controller ran on the same cores: the lines are cold, and their misses, not the
//! arithmetic, set the tail of the per-tick cost. Packed, the same numbers are one sequential
//! stream the hardware prefetcher follows, a fraction of the lines.
//!
//! The arithmetic is the model's own, term for term and in the same order, so a packed
//! model's NLL and excess are bit-identical to [`DbnModel::score_with_excess`] (tested).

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
            weights: Vec::new(),
            parents: Vec::new(),
        };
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

    /// The leaf of the tree rooted at `root` that applies to `prev`.
    #[inline]
    fn tree_leaf(&self, root: u32, prev: &[f64]) -> &Leaf {
        let mut i = root as usize;
        loop {
            let node = &self.nodes[i];
            if node.leaf != NO_LEAF {
                return &self.leaves[node.leaf as usize];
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
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut draw = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
        };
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
        assert!(packed.packed_bytes() > 0);
    }
}
