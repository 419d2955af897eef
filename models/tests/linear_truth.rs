//! On data from a known linear-Gaussian DBN, the learned weights and variances match the truth
//! within sampling error and Sparse Candidate recovers the true parent sets; HS10 is fitted on
//! (t, t+10) pairs.

use models::{
    Dataset, DbnModel, Group, ModelKind, Schema, SearchSettings, Trajectory, VariableSpec,
};
use sim_plant::rng::Rng;

/// (parents with weights, noise std) per dynamic variable; index 0 is the parameter `p`.
fn truth() -> Vec<(Vec<(usize, f64)>, f64)> {
    vec![
        (vec![(1, 0.9), (0, 0.5)], 0.1),
        (vec![(2, 0.8), (1, 0.3)], 0.2),
        (vec![(3, 0.7), (2, -0.4)], 0.1),
        (vec![(4, 0.95)], 0.05),
        (vec![(5, 0.5), (1, 0.2), (4, 0.2)], 0.1),
    ]
}

fn schema() -> Schema {
    let mut v = vec![VariableSpec {
        name: "p".into(),
        group: Group::Parameter,
        unit: "1".into(),
    }];
    for i in 0..5 {
        v.push(VariableSpec {
            name: format!("x{i}"),
            group: if i < 3 {
                Group::Hardware
            } else {
                Group::Software
            },
            unit: "1".into(),
        });
    }
    Schema::new(v)
}

fn simulate(trajectories: usize, steps: usize, seed: u64) -> Dataset {
    let t = truth();
    let mut rng = Rng::new(seed, 0);
    let mut data = Dataset::new(schema());
    for _ in 0..trajectories {
        let mut s = vec![0.0; 6];
        s[0] = rng.normal();
        for i in 1..6 {
            s[i] = rng.normal();
        }
        let mut traj = Trajectory::new(6);
        traj.push(&s).unwrap();
        for _ in 1..steps {
            let mut next = s.clone();
            for (k, (parents, noise)) in t.iter().enumerate() {
                next[k + 1] =
                    parents.iter().map(|(j, w)| w * s[*j]).sum::<f64>() + noise * rng.normal();
            }
            s = next;
            traj.push(&s).unwrap();
        }
        data.trajectories.push(traj);
    }
    data
}

#[test]
fn learns_the_true_weights_variances_and_parent_sets() {
    let data = simulate(60, 2000, 1);
    let settings = SearchSettings {
        candidates: 4,
        max_parents: 3,
        autocorrelation_ticks: 5.0,
        max_rounds: 10,
        threads: 1,
        ..SearchSettings::default()
    };
    let model = DbnModel::train(&data, ModelKind::Hs, &settings).unwrap();
    // Two threads give the same structure and, up to rounding, the same weights.
    let parallel = DbnModel::train(
        &data,
        ModelKind::Hs,
        &SearchSettings {
            threads: 2,
            ..settings.clone()
        },
    )
    .unwrap();
    for (a, b) in model.cpds.iter().zip(&parallel.cpds) {
        let (Some(a), Some(b)) = (a, b) else {
            assert_eq!(a.is_none(), b.is_none());
            continue;
        };
        let (a, b) = (a.linear().unwrap(), b.linear().unwrap());
        assert_eq!(a.parents, b.parents);
        for (wa, wb) in a.weights.iter().zip(&b.weights) {
            assert!((wa - wb).abs() < 1e-9, "{wa} vs {wb}");
        }
    }
    assert!(model.cpds[0].is_none(), "parameters are never predicted");
    for (k, (parents, noise)) in truth().iter().enumerate() {
        let cpd = model.cpds[k + 1].as_ref().unwrap().linear().unwrap();
        let mut want: Vec<usize> = parents.iter().map(|(j, _)| *j).collect();
        want.sort_unstable();
        let got: Vec<usize> = cpd.parents.iter().map(|&j| j as usize).collect();
        assert_eq!(got, want, "parents of x{k}");
        for (j, w) in parents {
            let i = got.iter().position(|g| g == j).unwrap();
            assert!(
                (cpd.weights[i] - w).abs() < 0.02,
                "x{k} weight on {j}: {} vs {w}",
                cpd.weights[i]
            );
        }
        assert!(
            cpd.intercept.abs() < 0.01,
            "x{k} intercept {}",
            cpd.intercept
        );
        assert!(
            (cpd.sigma / noise - 1.0).abs() < 0.02,
            "x{k} sigma {} vs {noise}",
            cpd.sigma
        );
    }
    assert!(!model.rounds.is_empty());
    assert_eq!(
        model.rounds.last().unwrap().changed,
        0,
        "the search converged"
    );
}

#[test]
fn hs10_is_fitted_on_ten_step_pairs_and_hwonly_ignores_software() {
    let data = simulate(40, 1500, 2);
    let settings = SearchSettings {
        candidates: 6,
        max_parents: 6,
        autocorrelation_ticks: 5.0,
        max_rounds: 10,
        threads: 2,
        ..SearchSettings::default()
    };
    let hs10 = DbnModel::train(&data, ModelKind::Hs10, &settings).unwrap();
    assert_eq!(hs10.training_transitions, data.transition_count(10) as u64);
    // x3 (pure AR with 0.95): its 10-step coefficient is 0.95^10.
    let c = hs10.cpds[4].as_ref().unwrap().linear().unwrap();
    let i = c.parents.iter().position(|&p| p == 4).unwrap();
    assert!(
        (c.weights[i] - 0.95f64.powi(10)).abs() < 0.03,
        "{}",
        c.weights[i]
    );
    let hw = DbnModel::train(&data, ModelKind::HwOnly, &settings).unwrap();
    assert!(
        hw.cpds[4].is_none() && hw.cpds[5].is_none(),
        "software variables are not modeled"
    );
    for cpd in hw.cpds.iter().flatten().filter_map(|c| c.linear()) {
        assert!(
            cpd.parents.iter().all(|&p| p <= 3),
            "no software parents: {:?}",
            cpd.parents
        );
    }
}

#[test]
fn scoring_prediction_and_rollout_agree() {
    let data = simulate(20, 1000, 3);
    let model = DbnModel::train(&data, ModelKind::Hs, &SearchSettings::default()).unwrap();
    let traj = &data.trajectories[0];
    let (prev, next) = (traj.row(10), traj.row(11));
    let mut per = vec![0.0; 6];
    let total = model.score(prev, next, &mut per);
    assert!((total - per.iter().sum::<f64>()).abs() < 1e-12);
    assert_eq!(per[0], 0.0);
    // The predicted mean scores better than the observed next state.
    let mut mean = vec![0.0; 6];
    model.predict(prev, &mut mean);
    let at_mean = model.score(prev, &mean, &mut per);
    assert!(at_mean < total);
    // A rollout's first step is the prediction; its k-th step is k predictions chained.
    let mut scratch = vec![0.0; 6];
    let mut out = vec![0.0; 6 * 5];
    model.rollout(prev, 5, &mut scratch, &mut out);
    assert_eq!(&out[..6], &mean[..]);
    let mut s = mean.clone();
    for k in 1..5 {
        let mut n = vec![0.0; 6];
        model.predict(&s, &mut n);
        assert_eq!(&out[6 * k..6 * (k + 1)], &n[..]);
        s = n;
    }
}

#[test]
fn the_calibrated_threshold_bounds_false_alarms_per_run() {
    let settings = SearchSettings {
        candidates: 4,
        max_parents: 3,
        autocorrelation_ticks: 5.0,
        max_rounds: 10,
        threads: 2,
        ..SearchSettings::default()
    };
    let model = DbnModel::train(&simulate(40, 1000, 10), ModelKind::Hs, &settings).unwrap();
    let beta = 0.1;
    let cal =
        models::calibration::calibrate(&model, &simulate(199, 300, 11), 50, beta, "synthetic");
    assert!(cal.bound_holds);
    assert_eq!(cal.runs, 199);
    let fresh = models::calibration::run_maxima(&model, &simulate(600, 300, 12), 50);
    let alarms = fresh.iter().filter(|m| **m >= cal.threshold).count();
    let rate = alarms as f64 / fresh.len() as f64;
    // Conformal: at most beta in expectation; allow sampling error of a few standard deviations.
    let slack = 3.0 * (beta * (1.0 - beta) / fresh.len() as f64).sqrt();
    assert!(rate <= beta + slack, "false-alarm rate per run {rate}");
    assert!(rate > 0.02, "not vacuous: {rate}");
}

/// A software variable computed from the same tick's hardware reading (as a controller computes
/// its state from the reading it just got): with intra-slice edges the model finds that parent
/// in the later slice, with its true weight and noise; scoring and prediction use it.
#[test]
fn intra_slice_edges_find_a_software_variable_computed_from_the_same_ticks_hardware() {
    // x1 (hardware): x1' = 0.9 x1 + 0.3 ε; x2 (software): x2' = 2 x1' + 0.01 ε.
    let schema = Schema::new(
        [
            ("p", Group::Parameter),
            ("x1", Group::Hardware),
            ("x2", Group::Software),
        ]
        .iter()
        .map(|(name, group)| VariableSpec {
            name: (*name).into(),
            group: *group,
            unit: "1".into(),
        })
        .collect(),
    );
    let mut rng = Rng::new(3, 0);
    let mut data = Dataset::new(schema);
    for _ in 0..40 {
        let mut s = [rng.normal(), rng.normal(), 0.0];
        s[2] = 2.0 * s[1];
        let mut traj = Trajectory::new(3);
        traj.push(&s).unwrap();
        for _ in 1..1000 {
            s[1] = 0.9 * s[1] + 0.3 * rng.normal();
            s[2] = 2.0 * s[1] + 0.01 * rng.normal();
            traj.push(&s).unwrap();
        }
        data.trajectories.push(traj);
    }
    let settings = SearchSettings {
        candidates: 3,
        max_parents: 2,
        autocorrelation_ticks: 5.0,
        ..SearchSettings::default()
    };
    let plain = DbnModel::train(&data, ModelKind::Hs, &settings).unwrap();
    let mut intra = DbnModel::train(
        &data,
        ModelKind::Hs,
        &SearchSettings {
            intra_slice: true,
            ..settings
        },
    )
    .unwrap();
    intra.tick_period_ns = 500_000;
    let x2 = intra.cpds[2].as_ref().unwrap().linear().unwrap();
    assert_eq!(x2.parents, vec![3 + 1], "x2 on x1 of the later slice");
    assert!(
        (x2.weights[0] - 2.0).abs() < 0.01,
        "weight {}",
        x2.weights[0]
    );
    assert!((x2.sigma / 0.01 - 1.0).abs() < 0.05, "sigma {}", x2.sigma);
    let x1 = intra.cpds[1].as_ref().unwrap().linear().unwrap();
    assert!(
        x1.parents.iter().all(|&p| p < 3),
        "hardware: earlier slice only"
    );
    // Without intra-slice edges x2 can only be predicted through x1's noise: sigma ≈ 2 · 0.3.
    let x2_plain = plain.cpds[2].as_ref().unwrap().linear().unwrap();
    assert!(
        x2_plain.sigma > 0.5,
        "sigma without the edge {}",
        x2_plain.sigma
    );
    // Scoring uses the later slice: a consistent transition scores far better than one whose
    // software value does not match its hardware reading.
    let prev = [0.0, 1.0, 2.0];
    let consistent = [0.0, 0.9, 1.8];
    let inconsistent = [0.0, 0.9, 2.3];
    let mut per = [0.0; 3];
    let good = intra.score(&prev, &consistent, &mut per);
    let bad = intra.score(&prev, &inconsistent, &mut per);
    // 50 σ off: the squared-residual term reaches its cap.
    assert!(bad - good > 45.0, "{good} vs {bad}");
    // Prediction computes x1 first, then x2 from it.
    let mut out = [0.0; 3];
    intra.predict(&prev, &mut out);
    assert!((out[2] - 2.0 * out[1]).abs() < 0.01, "{out:?}");
    // The file keeps the edge and is accepted back.
    let bytes = models::file::encode(&intra);
    let back = models::file::decode(&bytes, None).unwrap();
    assert_eq!(back.cpds, intra.cpds);
    // A cycle through the later slice (x1 on x2(t+1), x2 on x1(t+1)) is refused.
    let mut cyclic = intra.clone();
    if let Some(models::Cpd::Linear(l)) = cyclic.cpds[1].as_mut() {
        l.parents.push(3 + 2);
        l.weights.push(0.1);
    }
    let err = models::file::decode(&models::file::encode(&cyclic), None).unwrap_err();
    assert!(err.to_string().contains("cycle"), "{err}");
}

#[test]
fn the_excess_is_the_nll_beyond_its_expectation_and_averages_zero_where_the_model_fits() {
    let data = simulate(20, 500, 3);
    let model = DbnModel::train(&data, ModelKind::Hs, &SearchSettings::default()).unwrap();
    let fresh = simulate(10, 500, 99);
    let w = model.width();
    let (mut per_var, mut per_var2, mut excess) = (vec![0.0; w], vec![0.0; w], vec![0.0; w]);
    let (mut sum, mut n) = (vec![0.0; w], 0.0);
    for t in &fresh.trajectories {
        for (prev, next) in t.transitions(1) {
            let total = model.score(prev, next, &mut per_var);
            let same = model.score_with_excess(prev, next, &mut per_var2, &mut excess);
            assert_eq!(total.to_bits(), same.to_bits(), "the same NLL, bit for bit");
            assert_eq!(per_var, per_var2);
            for i in 0..w {
                match &model.cpds[i] {
                    Some(models::Cpd::Linear(l)) => {
                        let normalizer = l.log_sigma + 0.5 * std::f64::consts::TAU.ln();
                        assert!((per_var[i] - normalizer - 0.5 - excess[i]).abs() < 1e-9);
                    }
                    Some(models::Cpd::Tree(_)) => {}
                    None => assert_eq!(excess[i], 0.0),
                }
                sum[i] += excess[i];
            }
            n += 1.0;
        }
    }
    // r²/2 has mean 1/2 under the CPD: the excess averages zero on data of the same process.
    for (i, s) in sum.iter().enumerate() {
        assert!((s / n).abs() < 0.05, "variable {i}: mean excess {}", s / n);
    }
}
