//! Direct multi-step prediction: `Pr(y_{t+k} | x_t)` for a few targets `y` and horizons `k`,
//! each a linear-Gaussian of a feature vector `x_t` fitted by least squares, one per horizon,
//! context and target (a context is a discrete regime, such as a motion phase, with its own
//! dynamics and spread; a pooled fit stands in for a context short of data).
//!
//! Nothing is iterated, so nothing compounds or diverges: a k-step prediction is one dot product.
//! The caller defines the features and targets (the library only names them, and checks on load
//! that the extractor it is given is the one the model was fitted for); for prediction as the
//! paper scores it the targets are deviations from a reference, and the score of a point is the
//! NLL of "no deviation" (the reference) under the predicted distribution, summed over targets:
//! high when the model expects the system to be far from its reference `k` ticks from now.
//!
//! Fitting is two passes over normal data: [`LookaheadFitter`] folds (features, context, future
//! targets) samples into normal equations and solves them; σ is the fit's residual spread on its
//! own data (a few dozen coefficients against tens of thousands of samples). Thresholds come from
//! held-out runs like the detection threshold ([`crate::calibration::calibrate_maxima`]).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::calibrated::Calibration;

/// ½·ln(2π).
const HALF_LN_TAU: f64 = 0.918_938_533_204_672_8;

/// The NLL of 0 (no deviation) under `N(mean, σ²)` (σ also given as `ln σ`): one target's
/// term of a prediction score, the one formula the trained and the packed predictor use.
#[inline]
pub(crate) fn nll_of_zero(mean: f64, sigma: f64, ln_sigma: f64) -> f64 {
    let z = mean / sigma;
    0.5 * z * z + ln_sigma + HALF_LN_TAU
}

/// Least samples a context needs for a fit of its own, per coefficient.
pub const SAMPLES_PER_COEFFICIENT: usize = 20;

/// Smallest σ a fit may have (the targets' unit: mm for SABiR's tip deviations).
pub const SIGMA_FLOOR: f64 = 1e-6;

/// Relative ridge on the normal equations' diagonal (numerical safety for collinear features).
const RIDGE: f64 = 1e-9;

/// One linear-Gaussian: `y ~ N(intercept + weights·x, sigma²)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LookaheadFit {
    /// Intercept.
    pub intercept: f64,
    /// One weight per feature.
    pub weights: Vec<f64>,
    /// Residual standard deviation.
    pub sigma: f64,
    /// Samples it was fitted on (0: the pooled fit stands in for this context).
    pub samples: u64,
}

impl LookaheadFit {
    /// The predicted mean for features `x`.
    pub fn mean(&self, x: &[f64]) -> f64 {
        self.intercept + self.weights.iter().zip(x).map(|(w, v)| w * v).sum::<f64>()
    }
}

/// A direct multi-step predictor and its calibrated thresholds (stored in the model file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lookahead {
    /// Which feature extractor produced the features (the caller checks it is the one it has).
    pub feature_set: String,
    /// Feature names, in order.
    pub features: Vec<String>,
    /// Target names, in order.
    pub targets: Vec<String>,
    /// Horizons, ticks.
    pub horizons: Vec<u32>,
    /// Number of contexts; context `contexts` is the pooled fit.
    pub contexts: u32,
    /// Fits, indexed by [`Lookahead::fit_index`].
    pub fits: Vec<LookaheadFit>,
    /// Per horizon: the prediction threshold, once calibrated.
    pub calibration: Vec<Option<Calibration>>,
}

impl Lookahead {
    /// Index into [`Lookahead::fits`] of horizon `h`, context `c` (≤ `contexts`), target `j`.
    pub fn fit_index(&self, h: usize, c: usize, j: usize) -> usize {
        (h * (self.contexts as usize + 1) + c) * self.targets.len() + j
    }

    /// The fit used for horizon `h`, context `c` and target `j` (a context out of range, or
    /// one with no fit of its own, uses the pooled fit).
    pub fn fit(&self, h: usize, c: usize, j: usize) -> &LookaheadFit {
        let pooled = self.contexts as usize;
        let c = if c < pooled && self.fits[self.fit_index(h, c, j)].samples > 0 {
            c
        } else {
            pooled
        };
        &self.fits[self.fit_index(h, c, j)]
    }

    /// The predicted targets at horizon `h` from features `x` in context `c`, into `out` (one
    /// per target).
    pub fn predict(&self, h: usize, c: usize, x: &[f64], out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate().take(self.targets.len()) {
            *o = self.fit(h, c, j).mean(x);
        }
    }

    /// The prediction score at horizon `h`: the NLL of every target being 0 (no deviation from
    /// the reference) under the predicted distribution, summed over targets, nats.
    pub fn score(&self, h: usize, c: usize, x: &[f64]) -> f64 {
        (0..self.targets.len())
            .map(|j| {
                let f = self.fit(h, c, j);
                nll_of_zero(f.mean(x), f.sigma, f.sigma.ln())
            })
            .sum()
    }

    /// Per target, how much of horizon `h`'s score each feature drives: `|w·x| / σ` of the
    /// largest-contributing features are the variables to name in an alarm. Writes the
    /// per-feature contribution summed over targets into `out` (one per feature).
    pub fn contributions(&self, h: usize, c: usize, x: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for j in 0..self.targets.len() {
            let f = self.fit(h, c, j);
            for (o, (w, v)) in out.iter_mut().zip(f.weights.iter().zip(x)) {
                *o += (w * v / f.sigma).abs();
            }
        }
    }
}

/// Normal equations of one (horizon, context): Σ x̃x̃ᵀ and Σ x̃ yᵀ with x̃ = (1, x − shift).
#[derive(Debug, Clone)]
struct Normal {
    n: u64,
    shift: Vec<f64>,
    xx: DMatrix<f64>,
    xy: DMatrix<f64>,
    yy: DVector<f64>,
}

impl Normal {
    fn new(features: usize, targets: usize) -> Self {
        Self {
            n: 0,
            shift: Vec::new(),
            xx: DMatrix::zeros(features + 1, features + 1),
            xy: DMatrix::zeros(features + 1, targets),
            yy: DVector::zeros(targets),
        }
    }

    fn add(&mut self, x: &[f64], y: &[f64]) {
        if self.n == 0 {
            self.shift = x.to_vec();
        }
        self.n += 1;
        let p = x.len() + 1;
        let xt = |i: usize| {
            if i == 0 {
                1.0
            } else {
                x[i - 1] - self.shift[i - 1]
            }
        };
        for a in 0..p {
            let va = xt(a);
            for b in a..p {
                self.xx[(a, b)] += va * xt(b);
            }
            for (j, &yj) in y.iter().enumerate() {
                self.xy[(a, j)] += va * yj;
            }
        }
        for (j, &yj) in y.iter().enumerate() {
            self.yy[j] += yj * yj;
        }
    }

    fn merge(&mut self, other: &Normal) {
        if other.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = other.clone();
            return;
        }
        // Re-express the other's sums at this shift: x̃' = x̃ + (0, other.shift − shift).
        let p = self.xx.nrows();
        let mut d = DVector::zeros(p);
        for i in 1..p {
            d[i] = other.shift[i - 1] - self.shift[i - 1];
        }
        let full = |m: &DMatrix<f64>| {
            let mut f = m.clone();
            for a in 0..p {
                for b in 0..a {
                    f[(a, b)] = f[(b, a)];
                }
            }
            f
        };
        let oxx = full(&other.xx);
        // Σ (x̃+d)(x̃+d)ᵀ = Σx̃x̃ᵀ + (Σx̃)dᵀ + d(Σx̃)ᵀ + n ddᵀ, Σx̃ being the first column.
        let sx = oxx.column(0).clone_owned();
        let moved = &oxx
            + &sx * d.transpose()
            + &d * sx.transpose()
            + &d * d.transpose() * (other.n as f64);
        let sy = other.xy.row(0).clone_owned();
        let moved_xy = &other.xy + &d * sy;
        for a in 0..p {
            for b in a..p {
                self.xx[(a, b)] += moved[(a, b)];
            }
        }
        self.xy += moved_xy;
        self.yy += &other.yy;
        self.n += other.n;
    }

    /// Solves for every target: (intercept, weights, σ).
    fn solve(&self) -> Option<Vec<LookaheadFit>> {
        let p = self.xx.nrows();
        let mut a = self.xx.clone();
        for i in 0..p {
            for j in 0..i {
                a[(i, j)] = a[(j, i)];
            }
        }
        for i in 1..p {
            a[(i, i)] += RIDGE * a[(i, i)].max(f64::MIN_POSITIVE) + 1e-12;
        }
        let chol = a.clone().cholesky()?;
        let dof = (self.n as f64 - p as f64).max(1.0);
        let mut out = Vec::with_capacity(self.xy.ncols());
        for j in 0..self.xy.ncols() {
            let b = self.xy.column(j).clone_owned();
            let w = chol.solve(&b);
            // RSS = Σy² − 2 wᵀ Σx̃y + wᵀ Σx̃x̃ᵀ w.
            let rss = self.yy[j] - 2.0 * w.dot(&b) + w.dot(&(&a * &w));
            let sigma = (rss.max(0.0) / dof).sqrt().max(SIGMA_FLOOR);
            // Back from shifted coordinates: intercept − Σ wᵢ·shiftᵢ.
            let weights: Vec<f64> = (1..p).map(|i| w[i]).collect();
            let intercept = w[0]
                - weights
                    .iter()
                    .zip(&self.shift)
                    .map(|(w, s)| w * s)
                    .sum::<f64>();
            if !(intercept.is_finite() && weights.iter().all(|w| w.is_finite())) {
                return None;
            }
            out.push(LookaheadFit {
                intercept,
                weights,
                sigma,
                samples: self.n,
            });
        }
        Some(out)
    }
}

/// Accumulates samples and fits a [`Lookahead`]. One fitter per thread, merged at the end.
#[derive(Debug, Clone)]
pub struct LookaheadFitter {
    features: usize,
    targets: usize,
    horizons: usize,
    contexts: usize,
    /// [h][c], c = contexts is pooled.
    normals: Vec<Normal>,
}

/// Why a lookahead could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LookaheadError {
    /// Too few samples for even the pooled fit of a horizon.
    #[error("horizon {horizon} ticks: {samples} samples, at least {needed} are needed")]
    TooFewSamples {
        /// The horizon.
        horizon: u32,
        /// Samples seen.
        samples: u64,
        /// Samples needed.
        needed: u64,
    },
    /// The normal equations are singular or the solution not finite.
    #[error("horizon {horizon} ticks, context {context}: the least-squares fit failed")]
    Singular {
        /// The horizon.
        horizon: u32,
        /// The context.
        context: usize,
    },
}

impl LookaheadFitter {
    /// A fitter for `features` features, `targets` targets, `horizons` horizons and `contexts`
    /// contexts.
    pub fn new(features: usize, targets: usize, horizons: usize, contexts: usize) -> Self {
        Self {
            features,
            targets,
            horizons,
            contexts,
            normals: (0..horizons * (contexts + 1))
                .map(|_| Normal::new(features, targets))
                .collect(),
        }
    }

    /// Adds one sample: features `x` at a point in context `c`, targets `y` observed `k =
    /// horizons[h]` ticks later. Non-finite samples are skipped. Samples of a context out of
    /// range go to the pooled fit only.
    pub fn add(&mut self, h: usize, c: usize, x: &[f64], y: &[f64]) {
        debug_assert_eq!(x.len(), self.features);
        debug_assert_eq!(y.len(), self.targets);
        if !(x.iter().chain(y).all(|v| v.is_finite())) {
            return;
        }
        let row = h * (self.contexts + 1);
        if c < self.contexts {
            self.normals[row + c].add(x, y);
        }
        self.normals[row + self.contexts].add(x, y);
    }

    /// Folds another fitter's samples into this one.
    pub fn merge(&mut self, other: &LookaheadFitter) {
        for (a, b) in self.normals.iter_mut().zip(&other.normals) {
            a.merge(b);
        }
    }

    /// Solves every fit. `names` are (feature set, feature names, target names), `horizons` the
    /// ticks of each horizon.
    pub fn fit(
        &self,
        feature_set: &str,
        features: Vec<String>,
        targets: Vec<String>,
        horizons: &[u32],
    ) -> Result<Lookahead, LookaheadError> {
        let needed = (SAMPLES_PER_COEFFICIENT * (self.features + 1)) as u64;
        let mut fits = Vec::with_capacity(self.normals.len() * self.targets);
        for h in 0..self.horizons {
            for c in 0..=self.contexts {
                let normal = &self.normals[h * (self.contexts + 1) + c];
                let pooled = c == self.contexts;
                if normal.n < needed {
                    if pooled {
                        return Err(LookaheadError::TooFewSamples {
                            horizon: horizons[h],
                            samples: normal.n,
                            needed,
                        });
                    }
                    // A stand-in: the pooled fit is used for this context.
                    fits.extend((0..self.targets).map(|_| LookaheadFit {
                        intercept: 0.0,
                        weights: vec![0.0; self.features],
                        sigma: 1.0,
                        samples: 0,
                    }));
                    continue;
                }
                let solved = normal.solve().ok_or(LookaheadError::Singular {
                    horizon: horizons[h],
                    context: c,
                })?;
                fits.extend(solved);
            }
        }
        Ok(Lookahead {
            feature_set: feature_set.to_owned(),
            features,
            targets,
            horizons: horizons.to_vec(),
            contexts: self.contexts as u32,
            fits,
            calibration: vec![None; self.horizons],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic truth: y = 2 + 3·x0 − x1 + noise(σ = 0.5) in context 0, y = −x0 in
    /// context 1; the fit recovers both, and σ.
    #[test]
    fn the_fit_recovers_a_linear_gaussian_truth_per_context() {
        let mut rng = sim_plant::rng::Rng::new(7, 1);
        let mut a = LookaheadFitter::new(2, 1, 1, 2);
        let mut b = LookaheadFitter::new(2, 1, 1, 2);
        for i in 0..40_000 {
            let x = [100.0 + rng.normal(), rng.normal() * 3.0];
            let (c, y) = if i % 2 == 0 {
                (0, 2.0 + 3.0 * x[0] - x[1] + 0.5 * rng.normal())
            } else {
                (1, -x[0] + 0.1 * rng.normal())
            };
            // Two fitters merged: the same as one.
            if i % 3 == 0 { &mut a } else { &mut b }.add(0, c, &x, &[y]);
        }
        a.merge(&b);
        let l = a
            .fit(
                "test",
                vec!["x0".into(), "x1".into()],
                vec!["y".into()],
                &[10],
            )
            .unwrap();
        let f = l.fit(0, 0, 0);
        assert!((f.weights[0] - 3.0).abs() < 0.02, "{f:?}");
        assert!((f.weights[1] + 1.0).abs() < 0.01, "{f:?}");
        assert!((f.intercept - 2.0).abs() < 2.0, "{f:?}");
        assert!((f.sigma - 0.5).abs() < 0.01, "{f:?}");
        let g = l.fit(0, 1, 0);
        assert!(
            (g.weights[0] + 1.0).abs() < 0.01 && (g.sigma - 0.1).abs() < 0.005,
            "{g:?}"
        );
        // The pooled fit mixes both; an unknown context uses it.
        assert_eq!(l.fit(0, 9, 0), l.fit(0, 2, 0));
        // The score is the NLL of y = 0: the predicted mean over σ.
        let x = [100.0, 0.0];
        let z = f.mean(&x) / f.sigma;
        let expected = 0.5 * z * z + f.sigma.ln() + HALF_LN_TAU;
        assert!((l.score(0, 0, &x) - expected).abs() < 1e-9);
    }

    #[test]
    fn a_context_short_of_samples_uses_the_pooled_fit_and_too_few_overall_is_refused() {
        let mut f = LookaheadFitter::new(1, 1, 1, 2);
        for i in 0..100 {
            f.add(0, 0, &[i as f64], &[2.0 * i as f64]);
        }
        f.add(0, 1, &[1.0], &[f64::NAN]);
        let l = f
            .fit("t", vec!["x".into()], vec!["y".into()], &[5])
            .unwrap();
        assert_eq!(
            l.fit(0, 1, 0).samples,
            100,
            "context 1 falls back to the pooled fit"
        );
        let few = LookaheadFitter::new(1, 1, 1, 1);
        assert!(matches!(
            few.fit("t", vec!["x".into()], vec!["y".into()], &[5]),
            Err(LookaheadError::TooFewSamples { .. })
        ));
    }
}
