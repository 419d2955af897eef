//! Structure-aware property test of model files: decode a valid model (linear CPDs, a model tree,
//! a calibration), change one field to a hostile value, re-encode it with a correct checksum.
//! Every variant is either refused by `file::decode` or scores every test transition (extreme
//! but valid states included) with a finite NLL in bounded time. What a checksum cannot catch,
//! semantic validation must.

use std::sync::mpsc;
use std::time::Duration;

use models::calibration::Calibration;
use models::linear::LinearGaussian;
use models::tree::{ModelTree, TreeNode};
use models::{
    Cpd, Dataset, DbnModel, Group, ModelKind, Schema, SearchSettings, Trajectory, VariableSpec,
    file,
};
use proptest::prelude::*;

const WIDTH: usize = 3;

fn schema() -> Schema {
    Schema::new(
        [
            ("p", Group::Parameter),
            ("a", Group::Hardware),
            ("b", Group::Software),
        ]
        .iter()
        .map(|(n, g)| VariableSpec {
            name: (*n).into(),
            group: *g,
            unit: "1".into(),
        })
        .collect(),
    )
}

fn leaf(parent: u16, weight: f64, intercept: f64, sigma: f64) -> LinearGaussian {
    LinearGaussian {
        parents: vec![parent],
        weights: vec![weight],
        intercept,
        sigma,
        log_sigma: sigma.ln(),
        inv_sigma: 1.0 / sigma,
        train_r2: 0.9,
    }
}

/// A valid model: linear CPDs from training, `b`'s replaced by a two-level tree, calibrated.
fn valid_model() -> DbnModel {
    let mut data = Dataset::new(schema());
    let mut t = Trajectory::new(WIDTH);
    let (mut a, mut b) = (0.3f64, -0.2f64);
    for i in 0..2000 {
        let na = 0.9 * a + 0.05 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
        let nb = 0.5 * b + 0.4 * a + 0.05 * ((i * 104_729 % 97) as f64 / 97.0 - 0.5);
        a = na;
        b = nb;
        t.push(&[1.0, a, b]).unwrap();
    }
    data.trajectories.push(t);
    let mut m = DbnModel::train(&data, ModelKind::Hs, &SearchSettings::default()).unwrap();
    m.cpds[2] = Some(Cpd::Tree(ModelTree {
        nodes: vec![
            TreeNode::Split {
                var: 1,
                threshold: 0.0,
                left: 1,
                right: 4,
            },
            TreeNode::Split {
                var: 2,
                threshold: -0.1,
                left: 2,
                right: 3,
            },
            TreeNode::Leaf(leaf(2, 0.5, 0.0, 0.03)),
            TreeNode::Leaf(leaf(1, 0.4, 0.01, 0.02)),
            TreeNode::Leaf(leaf(2, 0.45, -0.01, 0.05)),
        ],
    }));
    m.tick_period_ns = 500_000;
    m.calibration = Some(Calibration {
        threshold: -2.0,
        beta: 0.05,
        bound_holds: true,
        window: 50,
        runs: 20,
        maxima: vec![-3.0, -2.0],
        source: "test".into(),
        tail: None,
    });
    m
}

/// Hostile floating-point values.
fn hostile_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-1.0),
        Just(1e300),
        Just(-1e300),
        Just(6.7e281),
        Just(1e-300),
        Just(f64::MIN_POSITIVE),
        any::<f64>(),
        -10.0..10.0f64,
    ]
}

/// Hostile indices (node, parent, variable).
fn hostile_index() -> impl Strategy<Value = u32> {
    prop_oneof![
        Just(0u32),
        Just(1),
        Just(2),
        Just(3),
        Just(4),
        Just(5),
        Just(WIDTH as u32),
        Just(2 * WIDTH as u32),
        Just(u16::MAX as u32),
        Just(u32::MAX),
        any::<u32>(),
    ]
}

/// One field of one part of the model, and the value it is set to.
#[derive(Debug, Clone)]
enum Mutation {
    /// A linear-Gaussian field of variable `a` (index 1).
    Linear {
        field: usize,
        value: f64,
        index: u32,
    },
    /// A field of tree node `node` of variable `b` (index 2).
    Tree {
        node: usize,
        field: usize,
        value: f64,
        index: u32,
    },
    /// A calibration field.
    Calibration { field: usize, value: f64 },
    /// Remove a CPD, or give the parameter one.
    Presence { variable: usize },
    /// The tick period.
    Period { value: u64 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0usize..6, hostile_f64(), hostile_index()).prop_map(|(field, value, index)| {
            Mutation::Linear {
                field,
                value,
                index,
            }
        }),
        (0usize..5, 0usize..10, hostile_f64(), hostile_index()).prop_map(
            |(node, field, value, index)| Mutation::Tree {
                node,
                field,
                value,
                index
            }
        ),
        (0usize..4, hostile_f64())
            .prop_map(|(field, value)| Mutation::Calibration { field, value }),
        (0usize..WIDTH).prop_map(|variable| Mutation::Presence { variable }),
        prop_oneof![Just(0u64), any::<u64>()].prop_map(|value| Mutation::Period { value }),
    ]
}

fn mutate_linear(l: &mut LinearGaussian, field: usize, value: f64, index: u32) {
    match field {
        0 => l.weights[0] = value,
        1 => l.intercept = value,
        2 => l.sigma = value,
        3 => l.log_sigma = value,
        4 => l.inv_sigma = value,
        _ => {
            if l.parents.is_empty() {
                l.parents.push(index as u16);
                l.weights.push(1.0);
            } else {
                l.parents[0] = index as u16;
            }
        }
    }
}

fn apply(m: &mut DbnModel, mutation: &Mutation) {
    match *mutation {
        Mutation::Linear {
            field,
            value,
            index,
        } => {
            if let Some(Cpd::Linear(l)) = &mut m.cpds[1] {
                if l.parents.is_empty() {
                    l.parents.push(1);
                    l.weights.push(0.9);
                }
                mutate_linear(l, field, value, index);
            }
        }
        Mutation::Tree {
            node,
            field,
            value,
            index,
        } => {
            let Some(Cpd::Tree(t)) = &mut m.cpds[2] else {
                return;
            };
            match &mut t.nodes[node] {
                TreeNode::Split {
                    var,
                    threshold,
                    left,
                    right,
                } => match field % 4 {
                    0 => *var = index as u16,
                    1 => *threshold = value,
                    2 => *left = index,
                    _ => *right = index,
                },
                TreeNode::Leaf(l) => mutate_linear(l, field % 6, value, index),
            }
        }
        Mutation::Calibration { field, value } => {
            let c = m.calibration.as_mut().expect("calibrated");
            match field {
                0 => c.threshold = value,
                1 => c.beta = value,
                2 => {
                    c.window = if value.is_finite() {
                        value.abs() as usize
                    } else {
                        0
                    }
                }
                _ => c.maxima[0] = value,
            }
        }
        Mutation::Presence { variable } => {
            m.cpds[variable] = match m.cpds[variable] {
                Some(_) => None,
                None => Some(Cpd::Linear(leaf(1, 1.0, 0.0, 0.1))),
            };
        }
        Mutation::Period { value } => m.tick_period_ns = value,
    }
}

/// States a monitor accepts: finite, magnitude at most 1e9.
fn test_states() -> Vec<[f64; WIDTH]> {
    let mut v = vec![[1.0, 0.0, 0.0], [1.0, 0.3, -0.2], [1.0, -0.4, 0.5]];
    for &x in &[1e9, -1e9, 1e-300, 123.456] {
        v.push([x, x, -x]);
        v.push([1.0, x, 0.0]);
    }
    v
}

/// Scores every pair of test states on another thread; `None` if it does not finish in time.
fn score_all(m: DbnModel) -> Option<Vec<f64>> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let states = test_states();
        let mut per = vec![0.0; WIDTH];
        let mut out = Vec::new();
        for x in &states {
            for y in &states {
                out.push(m.score(x, y, &mut per));
            }
        }
        let _ = tx.send(out);
    });
    rx.recv_timeout(Duration::from_secs(10)).ok()
}

#[test]
fn the_valid_model_decodes_and_scores() {
    let m = valid_model();
    let back = file::decode(&file::encode(&m), None).expect("the valid model decodes");
    let scores = score_all(back).expect("scoring ends");
    assert!(scores.iter().all(|s| s.is_finite()));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn a_changed_and_rechecksummed_model_is_refused_or_scores_finitely(m in mutation()) {
        let mut model = valid_model();
        apply(&mut model, &m);
        // `encode` writes a correct checksum for the changed body.
        match file::decode(&file::encode(&model), None) {
            Err(_) => {}
            Ok(decoded) => {
                let scores = score_all(decoded);
                prop_assert!(scores.is_some(), "{m:?}: scoring did not end within 10 s");
                let scores = scores.unwrap();
                prop_assert!(
                    scores.iter().all(|s| s.is_finite()),
                    "{m:?} was accepted but scores non-finite values: {scores:?}"
                );
            }
        }
    }
}

#[test]
fn the_variants_the_review_found_are_refused() {
    let refused = |change: &dyn Fn(&mut DbnModel)| {
        let mut m = valid_model();
        change(&mut m);
        file::decode(&file::encode(&m), None)
            .unwrap_err()
            .to_string()
    };
    fn tree(m: &mut DbnModel) -> &mut ModelTree {
        match &mut m.cpds[2] {
            Some(Cpd::Tree(t)) => t,
            _ => unreachable!(),
        }
    }
    // A tree node that is its own child (scoring looped forever before).
    let e = refused(&|m| {
        if let TreeNode::Split { left, .. } = &mut tree(m).nodes[1] {
            *left = 1;
        }
    });
    assert!(e.contains("tree node 1") && e.contains("cycle"), "{e}");
    // σ absurdly large, σ negative, σ and ln σ disagreeing.
    fn linear(m: &mut DbnModel) -> &mut LinearGaussian {
        match &mut m.cpds[1] {
            Some(Cpd::Linear(l)) => l,
            _ => unreachable!(),
        }
    }
    assert!(refused(&|m| linear(m).sigma = 6.7e281).contains("σ"));
    assert!(refused(&|m| linear(m).inv_sigma = -1.0 / linear(m).sigma).contains("1/σ"));
    assert!(refused(&|m| linear(m).log_sigma += 1.0).contains("ln σ"));
    // An infinite calibrated threshold; an unknown tick period.
    assert!(
        refused(&|m| m.calibration.as_mut().unwrap().threshold = f64::INFINITY)
            .contains("threshold")
    );
    assert!(refused(&|m| m.tick_period_ns = 0).contains("tick period"));
}
