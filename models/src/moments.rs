//! First and second moments of the transition vectors `z = [x_t; x_{t+lag}]` over a dataset,
//! accumulated chunk by chunk: each chunk is centred on its own mean and its Gram matrix taken by
//! one matrix product, then chunks are merged with Chan's formula. The raw `Σx² − n·m²` form is
//! never used.

use nalgebra::{DMatrix, DVector};

use crate::data::{Dataset, Trajectory};

/// Rows per chunk.
const CHUNK: usize = 4096;

/// Count, mean and centred co-moment matrix of `z = [x_t; x_{t+lag}]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    /// Number of transitions.
    pub count: usize,
    /// Mean of z (length 2n).
    pub mean: DVector<f64>,
    /// Centred co-moment `Σ (z − m)(z − m)ᵀ` (2n × 2n).
    pub comoment: DMatrix<f64>,
}

impl Moments {
    /// Empty moments for state vectors of `width` variables.
    pub fn empty(width: usize) -> Self {
        Self {
            count: 0,
            mean: DVector::zeros(2 * width),
            comoment: DMatrix::zeros(2 * width, 2 * width),
        }
    }

    /// Merges another set of moments into this one (Chan et al.).
    pub fn merge(&mut self, other: &Moments) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = other.clone();
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let delta = &other.mean - &self.mean;
        self.comoment += &other.comoment + &delta * delta.transpose() * (na * nb / n);
        self.mean += &delta * (nb / n);
        self.count += other.count;
    }

    /// Moments of `rows` row-major vectors of `m` coordinates in `buf`, centred in place. The
    /// row-major buffer read as a column-major `m × rows` matrix `B` is `Aᵀ`, so the Gram
    /// `AᵀA = B Bᵀ` is one matrix product with no copy or transpose.
    fn from_chunk(buf: &mut [f64], rows: usize, m: usize) -> Self {
        let mut mean = DVector::zeros(m);
        for r in buf.chunks_exact(m) {
            for (acc, v) in mean.iter_mut().zip(r) {
                *acc += v;
            }
        }
        mean /= rows as f64;
        for r in buf.chunks_exact_mut(m) {
            for (v, mu) in r.iter_mut().zip(mean.iter()) {
                *v -= mu;
            }
        }
        let b = nalgebra::DMatrixView::from_slice(buf, m, rows);
        let comoment = b * b.transpose();
        Self {
            count: rows,
            mean,
            comoment,
        }
    }

    /// Moments of every `lag`-step transition of `data`.
    pub fn of_dataset(data: &Dataset, lag: usize) -> Self {
        Self::of_dataset_parallel(data, lag, 1)
    }

    /// Moments of every `lag`-step transition of `data`, the trajectories dealt to `threads`
    /// threads and the partial moments merged (equal to the serial result up to rounding).
    pub fn of_dataset_parallel(data: &Dataset, lag: usize, threads: usize) -> Self {
        let width = data.schema.len();
        let threads = threads.clamp(1, data.trajectories.len().max(1));
        let parts = crate::parallel::parallel_map(threads, threads, &|t| {
            Self::of_trajectories(
                data.trajectories.iter().skip(t).step_by(threads),
                width,
                lag,
            )
        });
        let mut total = Self::empty(width);
        for p in &parts {
            total.merge(p);
        }
        total
    }

    /// Moments of every `lag`-step transition of one trajectory (merge those of several with
    /// [`Moments::merge`]).
    pub fn of_trajectory(trajectory: &Trajectory, lag: usize) -> Self {
        Self::of_trajectories(std::iter::once(trajectory), trajectory.width(), lag)
    }

    fn of_trajectories<'a>(
        trajectories: impl Iterator<Item = &'a Trajectory>,
        width: usize,
        lag: usize,
    ) -> Self {
        let mut total = Self::empty(width);
        let mut chunk: Vec<f64> = Vec::with_capacity(CHUNK * 2 * width);
        let mut rows = 0;
        let flush = |chunk: &mut Vec<f64>, rows: &mut usize, total: &mut Moments| {
            if *rows == 0 {
                return;
            }
            total.merge(&Self::from_chunk(chunk, *rows, 2 * width));
            chunk.clear();
            *rows = 0;
        };
        for traj in trajectories {
            for (x, y) in traj.transitions(lag) {
                chunk.extend_from_slice(x);
                chunk.extend_from_slice(y);
                rows += 1;
                if rows == CHUNK {
                    flush(&mut chunk, &mut rows, &mut total);
                }
            }
        }
        flush(&mut chunk, &mut rows, &mut total);
        total
    }

    /// The covariance (co-moment / count, the MLE).
    pub fn covariance(&self) -> DMatrix<f64> {
        &self.comoment / (self.count.max(1) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::{Group, Schema, VariableSpec};

    #[test]
    fn chunked_moments_equal_the_direct_ones_and_skip_trajectory_boundaries() {
        let schema = Schema::new(
            (0..2)
                .map(|i| VariableSpec {
                    name: format!("v{i}"),
                    group: Group::Hardware,
                    unit: "1".into(),
                })
                .collect(),
        );
        let mut data = Dataset::new(schema);
        let mut all = Vec::new();
        for k in 0..3 {
            let mut t = Trajectory::new(2);
            for i in 0..5000 {
                let x = [1e6 + (i as f64 * 0.01).sin() + k as f64, (i as f64).cos()];
                t.push(&x).unwrap();
            }
            for (a, b) in t.transitions(1) {
                all.push([a[0], a[1], b[0], b[1]]);
            }
            data.trajectories.push(t);
        }
        let m = Moments::of_dataset(&data, 1);
        let parallel = Moments::of_dataset_parallel(&data, 1, 2);
        assert_eq!(parallel.count, m.count);
        assert!((parallel.comoment.clone() - &m.comoment).amax() < 1e-6 * m.comoment.amax());
        assert_eq!(m.count, 3 * 4999);
        assert_eq!(m.count, data.transition_count(1));
        let n = all.len() as f64;
        for a in 0..4 {
            let mean = all.iter().map(|r| r[a]).sum::<f64>() / n;
            assert!((m.mean[a] - mean).abs() < 1e-9 * mean.abs().max(1.0));
            for b in 0..4 {
                let mb = all.iter().map(|r| r[b]).sum::<f64>() / n;
                let c: f64 = all.iter().map(|r| (r[a] - mean) * (r[b] - mb)).sum();
                assert!(
                    (m.comoment[(a, b)] - c).abs() < 1e-6 * c.abs().max(1.0),
                    "{a},{b}"
                );
            }
        }
    }
}
