//! The monitor scores and rolls out with a packed copy of the model (`models::compiled`) and of
//! its lookahead (`models::compiled_lookahead`); calibration and training score with the model
//! itself. This holds the two bit-identical on a model trained on the simulator, trees and
//! intra-slice parents included, over transitions it was not trained on and over rollouts
//! from its states.

use models::compiled::CompiledModel;
use models::model::Cpd;
use models::stream::TransitionSample;
use models::training::TreeGrowth;
use models::tree::TreeSettings;
use models::{DbnModel, ModelKind, SearchSettings};
use sabir_lab::sabir::simulate_normal;

#[test]
fn a_trained_models_packed_scores_are_bit_identical_to_its_own() {
    let config = sabir_config::load_or_default(None).unwrap().config;
    let train = simulate_normal(&config, 4, 31, 2, "").unwrap();
    let validation = simulate_normal(&config, 2, 32, 2, "").unwrap();
    let test = simulate_normal(&config, 1, 33, 2, "").unwrap();
    let settings = SearchSettings {
        threads: 2,
        intra_slice: true,
        ..SearchSettings::default()
    };
    let mut m = DbnModel::train(&train, ModelKind::Hs, &settings).unwrap();
    let growth = TreeGrowth {
        tree: TreeSettings::default(),
        r2_below: 0.9999,
        max_rows: 20_000,
        threads: 2,
    };
    let trees = m.grow_trees(
        &TransitionSample::of_dataset(&train, 1, 20_000),
        &TransitionSample::of_dataset(&validation, 1, 20_000),
        &growth,
        None,
    );
    assert!(trees > 0, "the check must cover tree CPDs");
    assert!(
        m.cpds
            .iter()
            .flatten()
            .any(|c| c.has_later_parent(m.width())),
        "the check must cover intra-slice parents"
    );
    assert!(
        m.cpds
            .iter()
            .flatten()
            .any(|c| matches!(c, Cpd::Tree(t) if t.leaves() > 1)),
        "a tree with splits"
    );
    let packed = CompiledModel::new(&m);
    let w = m.width();
    let (mut a, mut b, mut ea, mut eb) = (vec![0.0; w], vec![0.0; w], vec![0.0; w], vec![0.0; w]);
    let mut compared = 0;
    for (prev, next) in test.trajectories[0].transitions(1) {
        let want = m.score_with_excess(prev, next, &mut a, &mut ea);
        let got = packed.score_with_excess(prev, next, &mut b, &mut eb);
        assert_eq!(want.to_bits(), got.to_bits(), "transition {compared}");
        assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(ea.iter().zip(&eb).all(|(x, y)| x.to_bits() == y.to_bits()));
        compared += 1;
    }
    assert!(compared > 1000, "{compared} transitions");
    let steps = 300;
    let (mut sa, mut sb) = (vec![0.0; w], vec![0.0; w]);
    let (mut ra, mut rb) = (vec![0.0; w * steps], vec![0.0; w * steps]);
    let run = &test.trajectories[0];
    let mut rolled = 0;
    for row in (0..run.len()).step_by(1000) {
        m.rollout(run.row(row), steps, &mut sa, &mut ra);
        packed.rollout(run.row(row), steps, &mut sb, &mut rb);
        assert!(
            ra.iter().zip(&rb).all(|(x, y)| x.to_bits() == y.to_bits()),
            "rollout from row {row}"
        );
        rolled += 1;
    }
    assert!(rolled > 5, "{rolled} rollouts");
}
