//! Bottom-up pruning on held-out rows, and compaction to the nodes reachable from the root.

use super::{HeldOut, TreeNode};
use crate::linear::LinearGaussian;

/// Validation NLL of a subtree on held-out rows that reach it.
fn subtree_nll(
    nodes: &[(TreeNode, Option<LinearGaussian>)],
    i: usize,
    prev: &[f64],
    y: f64,
) -> f64 {
    match &nodes[i].0 {
        TreeNode::Leaf(l) => l.nll(prev, y),
        split => subtree_nll(nodes, split.branch(prev).expect("a split"), prev, y),
    }
}

pub(super) fn prune(
    nodes: &mut Vec<(TreeNode, Option<LinearGaussian>)>,
    i: usize,
    held: &[HeldOut],
) {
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

/// The nodes reachable from the root, renumbered depth-first.
pub(super) fn compact(nodes: &[(TreeNode, Option<LinearGaussian>)]) -> Vec<TreeNode> {
    let mut out = Vec::new();
    copy(nodes, 0, &mut out);
    out
}

fn copy(nodes: &[(TreeNode, Option<LinearGaussian>)], i: usize, out: &mut Vec<TreeNode>) -> u32 {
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
