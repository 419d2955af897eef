//! PCA reconstruction error: the state vector standardized, projected on the principal
//! components that keep a share of the training variance, and scored by the squared prediction
//! error (SPE, Q statistic) of what the components do not explain.

use models::moments::Moments;
use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::BaselineError;

/// A fitted PCA detector.
#[derive(Debug, Clone, PartialEq)]
pub struct PcaSpe {
    /// Mean of each variable.
    mean: DVector<f64>,
    /// `1/σ` of each variable; 0 for one constant in training.
    scale: DVector<f64>,
    /// The kept components, components × variables (orthonormal rows).
    basis: DMatrix<f64>,
}

impl PcaSpe {
    /// Fits the components of the standardized states (the first of each training transition)
    /// that keep `variance_kept` (0 to 1) of their total variance.
    pub fn fit(moments: &Moments, variance_kept: f64) -> Result<Self, BaselineError> {
        let width = moments.mean.len() / 2;
        if moments.count < 2 {
            return Err(BaselineError::TooFewTransitions(moments.count));
        }
        let cov = moments.covariance();
        let (mean, scale) = super::standardization(moments);
        let corr = DMatrix::from_fn(width, width, |i, j| cov[(i, j)] * scale[i] * scale[j]);
        let eigen = SymmetricEigen::new(corr);
        let mut order: Vec<usize> = (0..width).collect();
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        let total: f64 = eigen.eigenvalues.iter().map(|v| v.max(0.0)).sum();
        if total <= 0.0 {
            return Err(BaselineError::Singular("PCA: no variance in training"));
        }
        let mut kept = 0;
        let mut explained = 0.0;
        while kept < width && explained < variance_kept * total {
            explained += eigen.eigenvalues[order[kept]].max(0.0);
            kept += 1;
        }
        let basis = DMatrix::from_fn(kept, width, |c, j| eigen.eigenvectors[(j, order[c])]);
        Ok(Self { mean, scale, basis })
    }

    /// Number of kept components.
    pub fn components(&self) -> usize {
        self.basis.nrows()
    }

    /// Scratch for [`PcaSpe::score`]: the standardized state and its projection.
    pub fn scratch(&self) -> (DVector<f64>, DVector<f64>) {
        (
            DVector::zeros(self.mean.len()),
            DVector::zeros(self.basis.nrows()),
        )
    }

    /// The SPE of state `row`: `‖z‖² − ‖Vᵀz‖²` for the standardized `z`.
    pub fn score(&self, row: &[f64], scratch: &mut (DVector<f64>, DVector<f64>)) -> f64 {
        let (z, proj) = scratch;
        for (j, zj) in z.iter_mut().enumerate() {
            *zj = (row[j] - self.mean[j]) * self.scale[j];
        }
        proj.gemv(1.0, &self.basis, z, 0.0);
        (z.norm_squared() - proj.norm_squared()).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::Trajectory;

    #[test]
    fn a_state_off_the_training_plane_has_a_larger_error() {
        // Training states on the line b = 2a (c noise-free constant): one component.
        let values: Vec<f64> = (0..500)
            .flat_map(|i| {
                let a = (i as f64 * 0.37).sin();
                [a, 2.0 * a + 1e-3 * (i as f64 * 1.7).cos(), 5.0]
            })
            .collect();
        let m = Moments::of_trajectory(&Trajectory::from_raw(3, values).unwrap(), 1);
        let pca = PcaSpe::fit(&m, 0.99).unwrap();
        assert_eq!(pca.components(), 1);
        let mut s = pca.scratch();
        let on = pca.score(&[0.5, 1.0, 5.0], &mut s);
        let off = pca.score(&[2.0, -4.0, 5.0], &mut s);
        assert!(on < 0.1 && off > 10.0, "on the line {on}, off it {off}");
    }
}
