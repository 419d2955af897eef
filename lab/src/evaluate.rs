//! How well a model predicts normal behaviour: r² of one-step predictions on sampled transitions,
//! per variable and averaged per group (the paper's Table 2).
//!
//! Definitions: `r²_i = 1 − Σ(y − ŷ)² / Σ(y − ȳ)²` with ȳ the test mean; a target constant in the
//! test set scores 1 if predicted exactly (residual below 1e-12 of its scale) and 0 otherwise;
//! group averages are unweighted means over the predicted variables of the group. Transitions are
//! sampled at random, about `max_transitions` of them, from all test trajectories (never across
//! their boundaries; a fixed stride would alias with the 20-tick outer-loop phase).

use models::stream::TransitionSample;
use models::{Dataset, DbnModel, Group};

/// r² figures of one model on one dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// Per variable (NaN for variables the model does not predict).
    pub per_variable: Vec<f64>,
    /// Mean over predicted hardware variables.
    pub hardware: f64,
    /// Mean over predicted software variables (NaN if none).
    pub software: f64,
    /// Mean over all predicted variables.
    pub all: f64,
    /// The same means for the persistence baseline `ŷ = y_t`.
    pub persistence_all: f64,
    /// Transitions used.
    pub transitions: usize,
}

/// Evaluates `model` on up to `max_transitions` transitions of `data`.
pub fn r2(model: &DbnModel, data: &Dataset, max_transitions: usize) -> Fit {
    let sample = TransitionSample::of_dataset(data, model.lag(), max_transitions);
    r2_of_pairs(model, sample.iter())
}

/// Evaluates `model` on the transitions `pairs` (earlier state, state `lag` ticks later).
pub fn r2_of_pairs<'a>(
    model: &DbnModel,
    pairs: impl Iterator<Item = (&'a [f64], &'a [f64])>,
) -> Fit {
    let w = model.width();
    let mut pred = vec![0.0; w];
    let (mut ys, mut yhat, mut ypers) = (Vec::new(), Vec::new(), Vec::new());
    for (x, y) in pairs {
        model.predict(x, &mut pred);
        ys.extend_from_slice(y);
        yhat.extend_from_slice(&pred);
        ypers.extend_from_slice(x);
    }
    let n = ys.len() / w;
    let score = |est: &[f64], i: usize| {
        let mean = (0..n).map(|t| ys[t * w + i]).sum::<f64>() / n as f64;
        let (mut ss_res, mut ss_tot) = (0.0, 0.0);
        for t in 0..n {
            ss_res += (ys[t * w + i] - est[t * w + i]).powi(2);
            ss_tot += (ys[t * w + i] - mean).powi(2);
        }
        if ss_tot <= 1e-24 * (1.0 + mean * mean) * n as f64 {
            if ss_res <= 1e-24 * (1.0 + mean * mean) * n as f64 {
                1.0
            } else {
                0.0
            }
        } else {
            1.0 - ss_res / ss_tot
        }
    };
    let mut per_variable = vec![f64::NAN; w];
    let mut persistence = vec![f64::NAN; w];
    for i in 0..w {
        if model.cpds[i].is_some() {
            per_variable[i] = score(&yhat, i);
            persistence[i] = score(&ypers, i);
        }
    }
    let mean_of = |values: &[f64], group: Option<Group>| {
        let picked: Vec<f64> = (0..w)
            .filter(|&i| {
                values[i].is_finite() && group.is_none_or(|g| model.schema.variables[i].group == g)
            })
            .map(|i| values[i])
            .collect();
        if picked.is_empty() {
            f64::NAN
        } else {
            picked.iter().sum::<f64>() / picked.len() as f64
        }
    };
    Fit {
        hardware: mean_of(&per_variable, Some(Group::Hardware)),
        software: mean_of(&per_variable, Some(Group::Software)),
        all: mean_of(&per_variable, None),
        persistence_all: mean_of(&persistence, None),
        per_variable,
        transitions: n,
    }
}
