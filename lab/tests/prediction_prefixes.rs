//! The evaluation scores its three prediction horizons from one rollout of the longest
//! (`monitor::predictor::Predictor::prefix_scores`); the monitor runs a predictor per horizon.
//! This holds the two bit-identical on a model trained on the simulator, at points of a run it
//! was not trained on, under that run's own plans; and the predictor (which rolls the packed
//! model two states at a time) bit-identical to its definition over the model's own rollout.

use models::{DbnModel, ModelKind, SearchSettings};
use monitor::predictor::Predictor;
use sabir_lab::eval::scoring::HORIZONS;
use sabir_lab::events::{self, RunKind};
use sabir_lab::sabir::simulate_normal;
use sabir_protocol::schema::{HARDWARE_LEN, SW_TIP_POSE};
use sabir_protocol::trajectory::LineMotion;

/// The default configuration and an HS model trained on 3 normal runs of `seed`.
fn trained_hs(seed: u64) -> (sabir_config::SabirConfig, DbnModel) {
    let config = sabir_config::load_or_default(None).unwrap().config;
    let train = simulate_normal(&config, 3, seed, 2, "").unwrap();
    let settings = SearchSettings {
        threads: 2,
        ..SearchSettings::default()
    };
    let model = DbnModel::train(&train, ModelKind::Hs, &settings).unwrap();
    (config, model)
}

#[test]
fn one_rollouts_prefixes_score_as_a_predictor_of_each_horizon() {
    let (config, model) = trained_hs(41);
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

/// The predictor's score by its definition (`monitor::predictor`'s module docs), over the
/// trained model's own full rollout: the mean over the steps of the reference tip's NLL about
/// the rolled-out tip, variance `j·σ²`, each axis's squared part capped (a step's three axes
/// summed first, then the steps).
fn score_by_definition(
    model: &DbnModel,
    state: &[f64],
    tick: u64,
    plan: &sabir_protocol::PlannedMotion,
    steps: usize,
) -> f64 {
    let w = model.width();
    let mut scratch = vec![0.0; w];
    let mut out = vec![0.0; w * steps];
    model.rollout(state, steps, &mut scratch, &mut out);
    let line = LineMotion::from_plan(plan);
    let period_s = model.tick_period_ns as f64 * 1e-9;
    let mut total = 0.0;
    for j in 0..steps {
        let prev = if j == 0 {
            state
        } else {
            &out[(j - 1) * w..j * w]
        };
        let next = &out[j * w..(j + 1) * w];
        let t = (tick + ((j + 1) * model.lag()) as u64).saturating_sub(plan.start_tick) as f64
            * period_s;
        let reference = line.pose_at(t);
        let spread = ((j + 1) as f64).sqrt();
        let mut term = 0.0;
        for axis in 0..3 {
            let var = HARDWARE_LEN + SW_TIP_POSE + axis;
            let Some(cpd) = &model.cpds[var] else {
                continue;
            };
            let (_, sigma) = cpd.mean_sigma(prev, next);
            let s = sigma * spread;
            let r = (reference[axis] - next[var]) / s;
            term += (0.5 * r * r).min(models::linear::NLL_CAP) + s.ln() + 0.918_938_533_204_672_8;
        }
        total += term;
    }
    total / steps as f64
}

#[test]
fn the_predictor_scores_the_models_own_rollout_bit_for_bit() {
    let (config, model) = trained_hs(43);
    let spec = events::specs(1, &[], 44)[0];
    let run = events::simulate_run(&config, spec).unwrap();
    let steps = 400;
    let mut predictor = Predictor::new(model.clone(), steps * model.lag());
    let mut compared = 0;
    for row in (0..run.trajectory.len()).step_by(1500) {
        let Some(plan) = run.plan_at(row) else {
            continue;
        };
        let state = run.trajectory.row(row);
        let tick = run.first_tick + row as u64;
        let got = predictor.predict(state, tick, plan, f64::INFINITY).score;
        let want = score_by_definition(&model, state, tick, plan, steps);
        assert!(want.is_finite(), "row {row}: {want}");
        assert_eq!(want.to_bits(), got.to_bits(), "row {row}: {want} vs {got}");
        compared += 1;
    }
    assert!(compared >= 5, "only {compared} points had a plan");
}
