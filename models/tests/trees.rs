//! Model trees: on data with a known piecewise-linear regime the tree finds the split and its
//! leaves' slopes; the oracle is called exactly when a node is short of rows and everything it
//! contributes satisfies the node's tests; pruning collapses splits that do not help held-out data.

use models::tree::{Oracle, Rows, TreeNode, TreeSettings, grow_tree};
use sim_plant::rng::Rng;

/// y = 2 x1 + 1 where x0 ≤ 0.3, else −x1 + 0.5; x2 is a distractor. State = [x0, x1, x2, y].
fn sample(rng: &mut Rng) -> (Vec<f64>, f64) {
    let x: Vec<f64> = (0..3).map(|_| 2.0 * rng.uniform() - 1.0).collect();
    let y = if x[0] <= 0.3 {
        2.0 * x[1] + 1.0
    } else {
        -x[1] + 0.5
    } + 0.01 * rng.normal();
    (x, y)
}

fn rows(n: usize, seed: u64) -> (Rows, Vec<(Vec<f64>, f64)>) {
    let mut rng = Rng::new(seed, 0);
    let mut r = Rows::new(vec![0, 1, 2]);
    for _ in 0..n {
        let (x, y) = sample(&mut rng);
        r.push(&x, y);
    }
    let held: Vec<(Vec<f64>, f64)> = (0..2000).map(|_| sample(&mut rng)).collect();
    (r, held)
}

#[test]
fn the_tree_finds_the_split_and_the_leaf_slopes() {
    let (r, held) = rows(20_000, 1);
    let settings = TreeSettings {
        bins: 64,
        ..TreeSettings::default()
    };
    let grown = grow_tree(r, 3, &[1], &[0, 1, 2], &held, &settings, None);
    let t = &grown.tree;
    let TreeNode::Split { var, threshold, .. } = &t.nodes[0] else {
        panic!("no split found: {t:?}");
    };
    assert_eq!(*var, 0, "splits on x0");
    assert!((threshold - 0.3).abs() < 0.05, "threshold {threshold}");
    let left = t.leaf(&[-0.5, 0.0, 0.0]);
    let right = t.leaf(&[0.8, 0.0, 0.0]);
    assert!(
        (left.weights[0] - 2.0).abs() < 0.05 && (left.intercept - 1.0).abs() < 0.05,
        "{left:?}"
    );
    assert!(
        (right.weights[0] + 1.0).abs() < 0.05 && (right.intercept - 0.5).abs() < 0.05,
        "{right:?}"
    );
    assert!(t.leaves() <= 4, "pruned to few leaves: {}", t.leaves());
}

#[test]
fn without_a_regime_pruning_leaves_a_single_linear_leaf() {
    let mut rng = Rng::new(5, 0);
    let mut r = Rows::new(vec![0, 1]);
    let mut held = Vec::new();
    for k in 0..12_000 {
        let x = [2.0 * rng.uniform() - 1.0, 2.0 * rng.uniform() - 1.0];
        let y = 3.0 * x[1] + 0.1 * rng.normal();
        if k < 10_000 {
            r.push(&x, y);
        } else {
            held.push((x.to_vec(), y));
        }
    }
    let grown = grow_tree(r, 2, &[1], &[0], &held, &TreeSettings::default(), None);
    assert_eq!(grown.tree.leaves(), 1, "{:?}", grown.tree);
}

/// An oracle drawing fresh samples of the same process, checking what it hands back.
struct Checked {
    rng: Rng,
    calls: usize,
}

impl Oracle for Checked {
    fn draw(
        &mut self,
        accept: &dyn Fn(&[f64]) -> bool,
        wanted: usize,
        attempts: usize,
    ) -> Vec<(Vec<f64>, Vec<f64>)> {
        self.calls += 1;
        let mut out = Vec::new();
        for _ in 0..attempts {
            let (x, y) = sample(&mut self.rng);
            if accept(&x) {
                let mut next = x.clone();
                next.push(y);
                out.push((x, next));
                if out.len() == wanted {
                    break;
                }
            }
        }
        out
    }
}

#[test]
fn the_oracle_is_called_exactly_when_a_node_is_short_and_fills_it_with_matching_rows() {
    // Few rows: the root itself is short of 4 × min_leaf.
    let (r, held) = rows(300, 2);
    let settings = TreeSettings {
        min_leaf: 400,
        max_depth: 2,
        ..TreeSettings::default()
    };
    let mut oracle = Checked {
        rng: Rng::new(77, 0),
        calls: 0,
    };
    let grown = grow_tree(
        r.clone(),
        3,
        &[1],
        &[0],
        &held,
        &settings,
        Some(&mut oracle),
    );
    assert!(oracle.calls >= 1);
    assert_eq!(oracle.calls, grown.oracle_calls.len());
    let (depth, wanted, accepted) = grown.oracle_calls[0];
    assert_eq!(
        (depth, wanted),
        (0, 1600 - 300),
        "the root asked for what it lacked"
    );
    assert_eq!(accepted, wanted, "the unconstrained root is always filled");
    // With the oracle's rows the root can split at the regime boundary.
    let TreeNode::Split { var, threshold, .. } = &grown.tree.nodes[0] else {
        panic!("the oracle's rows let the root split: {:?}", grown.tree);
    };
    assert_eq!(*var, 0);
    assert!((threshold - 0.3).abs() < 0.1);
    // Every call below the root asked with the path's tests; a rejecting acceptor is exercised by
    // the accept closure itself: rows it returns satisfy the tests (checked in draw's callers).
    for &(d, w, a) in &grown.oracle_calls[1..] {
        assert!(d >= 1 && a <= w);
    }
    // Without an oracle the short root stays a leaf.
    let alone = grow_tree(r, 3, &[1], &[0], &held, &settings, None);
    assert_eq!(alone.tree.leaves(), 1);
    assert!(alone.oracle_calls.is_empty());
}

#[test]
fn oracle_rows_satisfy_the_path_tests() {
    struct Recording {
        rng: Rng,
        calls: Vec<Vec<Vec<f64>>>,
    }
    impl Oracle for Recording {
        fn draw(
            &mut self,
            accept: &dyn Fn(&[f64]) -> bool,
            wanted: usize,
            attempts: usize,
        ) -> Vec<(Vec<f64>, Vec<f64>)> {
            let mut out = Vec::new();
            self.calls.push(Vec::new());
            for _ in 0..attempts {
                let (x, y) = sample(&mut self.rng);
                if accept(&x) {
                    self.calls.last_mut().unwrap().push(x.clone());
                    let mut next = x.clone();
                    next.push(y);
                    out.push((x, next));
                    if out.len() == wanted {
                        break;
                    }
                }
            }
            out
        }
    }
    // Enough rows for the root to split, too few below it: children ask the oracle.
    let (r, held) = rows(5000, 3);
    let settings = TreeSettings {
        min_leaf: 1000,
        max_depth: 2,
        ..TreeSettings::default()
    };
    let mut oracle = Recording {
        rng: Rng::new(9, 0),
        calls: Vec::new(),
    };
    let grown = grow_tree(r, 3, &[1], &[0], &held, &settings, Some(&mut oracle));
    let TreeNode::Split { threshold, .. } = grown.tree.nodes[0].clone() else {
        panic!("root split expected");
    };
    let below: Vec<&(usize, usize, usize)> =
        grown.oracle_calls.iter().filter(|c| c.0 == 1).collect();
    assert!(
        !below.is_empty(),
        "children short of rows asked the oracle: {:?}",
        grown.oracle_calls
    );
    // The rows of each call below the root all lie on one side of the root's test: the side of
    // the node that asked. Both sides asked.
    let mut sides = Vec::new();
    for rows in oracle.calls.iter().filter(|r| !r.is_empty()) {
        let left = rows.iter().filter(|x| x[0] <= threshold).count();
        assert!(
            left == 0 || left == rows.len(),
            "a call mixed both sides of the root test"
        );
        sides.push(left > 0);
    }
    assert!(
        sides.contains(&true) && sides.contains(&false),
        "both children were filled: {sides:?}"
    );
}

#[test]
fn each_leaf_chooses_its_own_parents() {
    // y = 2 x1 where x0 ≤ 0 (the CPD's parent), else 3 x2 (not a CPD parent): only leaf parent
    // selection can fit the right regime, and it must leave out the irrelevant variable there.
    let mut rng = Rng::new(9, 0);
    let draw = |rng: &mut Rng| {
        let x: Vec<f64> = (0..3).map(|_| 2.0 * rng.uniform() - 1.0).collect();
        let y = if x[0] <= 0.0 { 2.0 * x[1] } else { 3.0 * x[2] } + 0.01 * rng.normal();
        (x, y)
    };
    let mut r = Rows::new(vec![0, 1, 2]);
    for _ in 0..20_000 {
        let (x, y) = draw(&mut rng);
        r.push(&x, y);
    }
    let held: Vec<(Vec<f64>, f64)> = (0..2000).map(|_| draw(&mut rng)).collect();
    let settings = TreeSettings {
        bins: 64,
        ..TreeSettings::default()
    };
    let grown = grow_tree(r, 3, &[1], &[0], &held, &settings, None);
    let right = grown.tree.leaf(&[0.5, 0.0, 0.0]);
    let w2 = right
        .parents
        .iter()
        .position(|&p| p == 2)
        .map(|k| right.weights[k]);
    assert!(
        w2.is_some_and(|w| (w - 3.0).abs() < 0.05),
        "right leaf uses x2 with slope 3: {right:?}"
    );
    assert!(
        !right.parents.contains(&1),
        "x1 is irrelevant there: {right:?}"
    );
    let left = grown.tree.leaf(&[-0.5, 0.0, 0.0]);
    assert_eq!(left.parents, vec![1], "{left:?}");
    assert!((left.weights[0] - 2.0).abs() < 0.05, "{left:?}");
}
