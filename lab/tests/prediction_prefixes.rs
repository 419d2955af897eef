//! The evaluation scores its three prediction horizons from one rollout of the longest
//! (`monitor::predictor::Predictor::prefix_scores`); the monitor runs a predictor per horizon.
//! This holds the two bit-identical on a model trained on the simulator, at points of a run it
//! was not trained on, under that run's own plans.

use models::{DbnModel, ModelKind, SearchSettings};
use monitor::predictor::Predictor;
use sabir_lab::eval::scoring::HORIZONS;
use sabir_lab::events::{self, RunKind};
use sabir_lab::sabir::simulate_normal;

#[test]
fn one_rollouts_prefixes_score_as_a_predictor_of_each_horizon() {
    let config = sabir_config::load_or_default(None).unwrap().config;
    let train = simulate_normal(&config, 3, 41, 2, "").unwrap();
    let settings = SearchSettings {
        threads: 2,
        ..SearchSettings::default()
    };
    let model = DbnModel::train(&train, ModelKind::Hs, &settings).unwrap();
    let spec = events::specs(1, &[], 42)[0];
    assert_eq!(spec.kind, RunKind::Normal);
    let run = events::simulate_run(&config, spec).unwrap();
    let mut longest = sabir_lab::eval::scoring::predictor(&model);
    let mut each: Vec<Predictor> = HORIZONS
        .iter()
        .map(|&k| Predictor::new(model.clone(), k * model.lag()))
        .collect();
    let mut compared = 0;
    for row in (0..run.trajectory.len()).step_by(1500) {
        let Some(plan) = run.plan_at(row) else {
            continue;
        };
        let state = run.trajectory.row(row);
        let tick = run.first_tick + row as u64;
        let mut prefixes = [f64::NAN; HORIZONS.len()];
        longest.prefix_scores(state, tick, plan, &HORIZONS, &mut prefixes);
        for (h, p) in each.iter_mut().enumerate() {
            let want = p.predict(state, tick, plan, f64::INFINITY).score;
            assert_eq!(
                want.to_bits(),
                prefixes[h].to_bits(),
                "row {row}, k = {}: {want} vs {}",
                HORIZONS[h],
                prefixes[h]
            );
        }
        compared += 1;
    }
    assert!(compared >= 5, "only {compared} points had a plan");
}
