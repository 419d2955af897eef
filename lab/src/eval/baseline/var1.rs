//! A ridge vector autoregression of order 1: every hardware and software variable regressed on
//! the whole previous state vector (task parameters included), inputs standardized, one ridge
//! penalty; scored as the Gaussian NLL of the residuals with each variable's in-sample residual
//! variance, each squared-residual term capped as the DBN's are (`models::linear::NLL_CAP`).

use models::linear::NLL_CAP;
use models::moments::Moments;
use nalgebra::{DMatrix, DVector};

use super::BaselineError;

/// `½ ln 2π`.
const HALF_LN_TAU: f64 = 0.918_938_533_204_672_8;

/// A fitted ridge VAR(1).
#[derive(Debug, Clone, PartialEq)]
pub struct RidgeVar1 {
    /// Mean of each input (the previous state).
    mean_x: DVector<f64>,
    /// `1/σ` of each input; 0 for an input constant in training (it predicts nothing).
    scale_x: DVector<f64>,
    /// The predicted variables, indices into the state vector.
    outputs: Vec<usize>,
    /// Coefficients, outputs × inputs, on the standardized inputs.
    coef: DMatrix<f64>,
    /// Mean of each output.
    mean_y: DVector<f64>,
    /// `1/σ` of each output's residual.
    inv_sigma: DVector<f64>,
    /// `Σ (ln σ + ½ ln 2π)` over the outputs.
    log_norm: f64,
}

impl RidgeVar1 {
    /// Fits the regression of `outputs` on every variable from the moments of the training
    /// transitions, with penalty `lambda` on the standardized inputs' coefficients.
    pub fn fit(moments: &Moments, outputs: &[usize], lambda: f64) -> Result<Self, BaselineError> {
        let width = moments.mean.len() / 2;
        if moments.count < 2 || outputs.is_empty() {
            return Err(BaselineError::TooFewTransitions(moments.count));
        }
        let cov = moments.covariance();
        let (mean_x, scale_x) = super::standardization(moments);
        // Correlation-scale Gram of the inputs, and its cross-covariance with the outputs.
        let czz = DMatrix::from_fn(width, width, |i, j| cov[(i, j)] * scale_x[i] * scale_x[j]);
        let czy = DMatrix::from_fn(width, outputs.len(), |i, k| {
            cov[(i, width + outputs[k])] * scale_x[i]
        });
        let mut penalized = czz.clone();
        for i in 0..width {
            penalized[(i, i)] += lambda;
        }
        let chol = penalized.cholesky().ok_or(BaselineError::Singular(
            "the ridge VAR(1)'s normal equations",
        ))?;
        let b = chol.solve(&czy);
        let mut inv_sigma = DVector::zeros(outputs.len());
        let mut log_norm = 0.0;
        for (k, &o) in outputs.iter().enumerate() {
            let var_y = cov[(width + o, width + o)].max(0.0);
            let bk = b.column(k);
            // In-sample residual variance: Var(y) − 2 bᵀ Cov(z, y) + bᵀ Cov(z) b.
            let residual = var_y - 2.0 * bk.dot(&czy.column(k)) + (bk.transpose() * &czz * bk)[0];
            let var = residual.max(1e-10 * var_y).max(1e-18);
            inv_sigma[k] = 1.0 / var.sqrt();
            log_norm += 0.5 * var.ln() + HALF_LN_TAU;
        }
        Ok(Self {
            mean_y: DVector::from_fn(outputs.len(), |k, _| moments.mean[width + outputs[k]]),
            mean_x,
            scale_x,
            outputs: outputs.to_vec(),
            coef: b.transpose(),
            inv_sigma,
            log_norm,
        })
    }

    /// Scratch for [`RidgeVar1::score`]: the standardized inputs and the prediction.
    pub fn scratch(&self) -> (DVector<f64>, DVector<f64>) {
        (
            DVector::zeros(self.mean_x.len()),
            DVector::zeros(self.outputs.len()),
        )
    }

    /// The NLL of the transition `prev → cur`.
    pub fn score(
        &self,
        prev: &[f64],
        cur: &[f64],
        scratch: &mut (DVector<f64>, DVector<f64>),
    ) -> f64 {
        let (z, pred) = scratch;
        for (j, zj) in z.iter_mut().enumerate() {
            *zj = (prev[j] - self.mean_x[j]) * self.scale_x[j];
        }
        pred.gemv(1.0, &self.coef, z, 0.0);
        let mut nll = self.log_norm;
        for (k, &o) in self.outputs.iter().enumerate() {
            let r = (cur[o] - self.mean_y[k] - pred[k]) * self.inv_sigma[k];
            // A non-finite residual counts as the cap (min ignores NaN).
            nll += (0.5 * r * r).min(NLL_CAP);
        }
        nll
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::Trajectory;

    /// `y_t = 0.9 y_{t−1} + 0.5 u_{t−1} + noise`, with `u` an input that varies.
    fn ar_run(seed: u64, n: usize) -> Trajectory {
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut values = Vec::new();
        let (mut y, mut u) = (0.0, 0.0);
        for _ in 0..n {
            values.extend_from_slice(&[u, y]);
            let u_next = next();
            y = 0.9 * y + 0.5 * u + 0.01 * next();
            u = u_next;
        }
        Trajectory::from_raw(2, values).unwrap()
    }

    #[test]
    fn it_learns_an_autoregression_and_scores_a_break_of_it_higher() {
        let mut m = Moments::empty(2);
        for s in 0..4 {
            m.merge(&Moments::of_trajectory(&ar_run(s, 2000), 1));
        }
        let var = RidgeVar1::fit(&m, &[1], 1e-6).unwrap();
        let mut scratch = var.scratch();
        // The predicted next y of (u, y) = (0.2, 1.0) is 0.9 + 0.1 = 1.0.
        let at = |y_next: f64, scratch: &mut _| var.score(&[0.2, 1.0], &[0.0, y_next], scratch);
        let fits = at(1.0, &mut scratch);
        let breaks = at(1.1, &mut scratch);
        assert!(
            breaks > fits + 10.0,
            "10 residual σ off: {breaks} vs {fits}"
        );
        // The residual σ is about the noise's (0.01 · uniform: σ ≈ 0.0029).
        let sigma = 1.0 / var.inv_sigma[0];
        assert!((sigma - 0.01 / 12f64.sqrt()).abs() < 5e-4, "σ = {sigma}");
    }
}
