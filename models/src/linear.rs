//! Linear-Gaussian CPDs `y ~ N(b + w·x_P, σ²)`, fitted by maximum likelihood (least squares) from
//! the transition moments, in standardized coordinates (each variable centred and scaled by its
//! standard deviation) so that collinear parents and mixed units stay well conditioned.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::moments::Moments;

/// Relative floor on a CPD's standard deviation (of the child's own standard deviation), and the
/// absolute floor below which a variable counts as constant.
pub const SIGMA_RELATIVE_FLOOR: f64 = 1e-6;
/// Absolute floor on every standard deviation.
pub const SIGMA_ABSOLUTE_FLOOR: f64 = 1e-12;
/// Default ridge added to standardized Gram diagonals: numerical only, so fits are the maximum
/// likelihood ones. Larger values (`models train --ridge`) trade bias for rollout stability; see
/// docs/models.md for what they do on SABiR.
pub const DEFAULT_RIDGE: f64 = 1e-9;
/// Largest NLL one variable adds to a transition beyond its log-normalizer (nats): a deviation of
/// 10 σ or more counts the same. Without the cap a variable that was deterministic in training
/// (σ at the floor) would add ~1e23 nats for a rounding-sized change and swamp every other term;
/// with it, it adds a fixed, large penalty (the "hard consistency check" of method.md §3).
pub const NLL_CAP: f64 = 50.0;
/// `ln √(2π)`: the Gaussian log-normalizer's constant.
const LOG_SQRT_TAU: f64 = 0.918_938_533_204_672_8;
/// The expectation of the squared-residual term `r²/2` under the CPD's own Gaussian.
pub const EXPECTED_RESIDUAL_TERM: f64 = 0.5;

/// A fitted linear-Gaussian CPD, in raw units, with what scoring needs precomputed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearGaussian {
    /// Parent coordinates: `j < n` is variable j at the earlier slice, `n + j` variable j at
    /// the later slice (an intra-slice edge), n being the state's width.
    pub parents: Vec<u16>,
    /// One weight per parent.
    pub weights: Vec<f64>,
    /// Intercept.
    pub intercept: f64,
    /// Standard deviation (after the floor).
    pub sigma: f64,
    /// `ln σ`.
    pub log_sigma: f64,
    /// `1/σ`.
    pub inv_sigma: f64,
    /// Fraction of the child's variance explained on the training data.
    pub train_r2: f64,
}

/// `min(r²/2, NLL_CAP)` with the residual `r = (y − mean)/σ` (given as `1/σ`): the
/// squared-residual part of a Gaussian NLL, the one formula every layout of a CPD scores with.
#[inline]
pub(crate) fn residual_term(mean: f64, y: f64, inv_sigma: f64) -> f64 {
    let r = (y - mean) * inv_sigma;
    (0.5 * r * r).min(NLL_CAP)
}

/// The capped Gaussian NLL of `y` about `mean` (σ given as `1/σ` and `ln σ`) and its excess
/// over the expectation ([`LinearGaussian::nll_and_excess_about`]).
#[inline]
pub(crate) fn nll_and_excess(mean: f64, y: f64, inv_sigma: f64, log_sigma: f64) -> (f64, f64) {
    let q = residual_term(mean, y, inv_sigma);
    (q + log_sigma + LOG_SQRT_TAU, q - EXPECTED_RESIDUAL_TERM)
}

impl LinearGaussian {
    /// The predicted mean given the earlier state (for a CPD without later-slice parents).
    #[inline]
    pub fn mean(&self, prev: &[f64]) -> f64 {
        let mut m = self.intercept;
        for (p, w) in self.parents.iter().zip(&self.weights) {
            m += w * prev[*p as usize];
        }
        m
    }

    /// The predicted mean given the earlier state and the later slice's values computed so far
    /// (read only through later-slice parents).
    #[inline]
    pub fn mean_given(&self, prev: &[f64], next: &[f64]) -> f64 {
        let n = prev.len();
        let mut m = self.intercept;
        for (&p, w) in self.parents.iter().zip(&self.weights) {
            let p = p as usize;
            m += w * if p < n { prev[p] } else { next[p - n] };
        }
        m
    }

    /// Whether a parent is in the later slice (state width `n`).
    pub fn has_later_parent(&self, n: usize) -> bool {
        self.parents.iter().any(|&p| p as usize >= n)
    }

    /// Negative log-likelihood of `y` given both slices (see [`Self::mean_given`]).
    #[inline]
    pub fn nll_given(&self, prev: &[f64], next: &[f64], y: f64) -> f64 {
        self.nll_about(self.mean_given(prev, next), y)
    }

    /// Negative log-likelihood of `y` under this CPD's Gaussian centred on `mean`, the
    /// squared-residual part capped at [`NLL_CAP`].
    #[inline]
    fn nll_about(&self, mean: f64, y: f64) -> f64 {
        self.nll_and_excess_about(mean, y).0
    }

    /// The squared-residual part of the NLL of `y` about `mean`, `min(r²/2, NLL_CAP)` with the
    /// residual `r` in σ: what the observation adds beyond the CPD's log-normalizer. Its
    /// expectation under the CPD itself is 1/2 (uncapped), so `term - 1/2` is the variable's
    /// excess over what the model expects of normal operation.
    #[inline]
    pub fn residual_term(&self, mean: f64, y: f64) -> f64 {
        residual_term(mean, y, self.inv_sigma)
    }

    /// The NLL of `y` under this CPD's Gaussian centred on `mean`, and its excess over the
    /// CPD's expectation (`residual_term - 1/2`; see [`Self::residual_term`]).
    #[inline]
    pub fn nll_and_excess_about(&self, mean: f64, y: f64) -> (f64, f64) {
        nll_and_excess(mean, y, self.inv_sigma, self.log_sigma)
    }

    /// Negative log-likelihood of `y` given the earlier state, the squared-residual part capped
    /// at [`NLL_CAP`].
    #[inline]
    pub fn nll(&self, prev: &[f64], y: f64) -> f64 {
        self.nll_about(self.mean(prev), y)
    }

    /// A constant model (for a child that does not vary in the training data).
    pub fn constant(value: f64, sigma: f64) -> Self {
        Self::from_fit(vec![], vec![], value, sigma.max(SIGMA_ABSOLUTE_FLOOR), 1.0)
    }

    /// A CPD from a fit, with `log_sigma` and `inv_sigma` derived from `sigma` (the model file
    /// stores all three, and validation holds them consistent).
    pub fn from_fit(
        parents: Vec<u16>,
        weights: Vec<f64>,
        intercept: f64,
        sigma: f64,
        train_r2: f64,
    ) -> Self {
        Self {
            parents,
            weights,
            intercept,
            sigma,
            log_sigma: sigma.ln(),
            inv_sigma: 1.0 / sigma,
            train_r2,
        }
    }
}

/// Standardized view of [`Moments`]: means, standard deviations, and the correlation-like
/// matrix `R = D⁻¹ Σ D⁻¹` (with `Σ` the MLE covariance), for the 2n transition coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Standardized {
    /// Number of transitions.
    pub count: usize,
    /// Means (2n).
    pub mean: DVector<f64>,
    /// Standard deviations (2n); constant coordinates have [`SIGMA_ABSOLUTE_FLOOR`].
    pub std: DVector<f64>,
    /// Whether each coordinate varies.
    pub varies: Vec<bool>,
    /// Standardized covariance.
    pub r: DMatrix<f64>,
    /// Ridge added to the parents' standardized Gram diagonal in every regression: besides
    /// numerical safety, a larger ridge shrinks the large opposing weights that near-collinear
    /// parents allow, which fit one step as well but make multi-step rollouts unstable.
    pub ridge: f64,
}

impl Standardized {
    /// Standardizes moments (with [`DEFAULT_RIDGE`]).
    pub fn new(m: &Moments) -> Self {
        Self::with_ridge(m, DEFAULT_RIDGE)
    }

    /// Standardizes moments; regressions use `ridge`.
    pub fn with_ridge(m: &Moments, ridge: f64) -> Self {
        let cov = m.covariance();
        let k = cov.nrows();
        let mut std = DVector::zeros(k);
        let mut varies = vec![false; k];
        for i in 0..k {
            let s = cov[(i, i)].max(0.0).sqrt();
            let scale = m.mean[i].abs().max(1.0);
            varies[i] = s > 1e-12 * scale;
            std[i] = if varies[i] { s } else { SIGMA_ABSOLUTE_FLOOR };
        }
        let mut r = cov;
        for i in 0..k {
            for j in 0..k {
                r[(i, j)] /= std[i] * std[j];
            }
        }
        Self {
            count: m.count,
            mean: m.mean.clone(),
            std,
            varies,
            r,
            ridge,
        }
    }

    /// Residual variance (standardized) of coordinate `y` regressed on coordinates `parents`,
    /// and the standardized coefficients. `None` if the parents' Gram is singular.
    pub fn regress(&self, y: usize, parents: &[usize]) -> Option<(f64, DVector<f64>)> {
        if parents.is_empty() {
            return Some((self.r[(y, y)], DVector::zeros(0)));
        }
        let p = parents.len();
        let mut g = DMatrix::zeros(p, p);
        let mut b = DVector::zeros(p);
        for (a, &i) in parents.iter().enumerate() {
            b[a] = self.r[(i, y)];
            for (c, &j) in parents.iter().enumerate() {
                g[(a, c)] = self.r[(i, j)];
            }
            g[(a, a)] += self.ridge;
        }
        let beta = g.cholesky()?.solve(&b);
        let resid = (self.r[(y, y)] - beta.dot(&b)).max(0.0);
        Some((resid, beta))
    }

    /// The linear-Gaussian CPD of coordinate `y` on `parents` (coordinates: `j` is variable j
    /// at the earlier slice, `n + j` at the later one), in raw units.
    pub fn fit(&self, y: usize, parents: &[usize]) -> Option<LinearGaussian> {
        if !self.varies[y] {
            return Some(LinearGaussian::constant(self.mean[y], SIGMA_ABSOLUTE_FLOOR));
        }
        let (resid, beta) = self.regress(y, parents)?;
        let sy = self.std[y];
        let weights: Vec<f64> = parents
            .iter()
            .zip(beta.iter())
            .map(|(&j, b)| b * sy / self.std[j])
            .collect();
        let intercept = self.mean[y]
            - parents
                .iter()
                .zip(&weights)
                .map(|(&j, w)| w * self.mean[j])
                .sum::<f64>();
        let sigma = (resid.sqrt() * sy)
            .max(SIGMA_RELATIVE_FLOOR * sy)
            .max(SIGMA_ABSOLUTE_FLOOR);
        Some(LinearGaussian::from_fit(
            parents.iter().map(|&j| j as u16).collect(),
            weights,
            intercept,
            sigma,
            1.0 - resid / self.r[(y, y)].max(1e-300),
        ))
    }
}
