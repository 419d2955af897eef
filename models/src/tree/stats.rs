//! Sufficient statistics of a node's rows for the least-squares fits a split is judged by.

use nalgebra::{DMatrix, DVector};

/// A least-squares fit: weights, intercept, residual and total sums of squares.
pub(super) type LeastSquares = (Vec<f64>, f64, f64, f64);

/// Sufficient statistics of `[x_P; y]` for a set of rows: count, mean and centred co-moment,
/// in flat arrays so that adding a row allocates nothing.
#[derive(Debug, Clone)]
pub(super) struct Stats {
    pub(super) k: usize,
    /// Ridge relative to each coordinate's own co-moment.
    pub(super) ridge: f64,
    pub(super) n: f64,
    pub(super) mean: Vec<f64>,
    pub(super) c: Vec<f64>,
    pub(super) scratch: Vec<f64>,
}

impl Stats {
    pub(super) fn new(k: usize, ridge: f64) -> Self {
        Self {
            k,
            ridge,
            n: 0.0,
            mean: vec![0.0; k],
            c: vec![0.0; k * k],
            scratch: vec![0.0; k],
        }
    }

    /// Welford's rank-1 update.
    pub(super) fn add(&mut self, z: &[f64]) {
        self.n += 1.0;
        let k = self.k;
        for i in 0..k {
            let d = z[i] - self.mean[i];
            self.scratch[i] = d;
            self.mean[i] += d / self.n;
        }
        for i in 0..k {
            let di = self.scratch[i];
            for j in 0..k {
                self.c[i * k + j] += di * (z[j] - self.mean[j]);
            }
        }
    }

    /// Chan's merge.
    pub(super) fn merge(&mut self, o: &Stats) {
        if o.n == 0.0 {
            return;
        }
        if self.n == 0.0 {
            self.n = o.n;
            self.mean.copy_from_slice(&o.mean);
            self.c.copy_from_slice(&o.c);
            return;
        }
        let k = self.k;
        let n = self.n + o.n;
        let f = self.n * o.n / n;
        for i in 0..k {
            let di = o.mean[i] - self.mean[i];
            for j in 0..k {
                let dj = o.mean[j] - self.mean[j];
                self.c[i * k + j] += o.c[i * k + j] + di * dj * f;
            }
        }
        for i in 0..k {
            self.mean[i] += (o.mean[i] - self.mean[i]) * (o.n / n);
        }
        self.n = n;
    }

    /// Weights, intercept, RSS and TSS of y (the last coordinate) on the others.
    pub(super) fn solve(&self) -> Option<LeastSquares> {
        let k = self.k;
        let p = k - 1;
        let tss = self.c[p * k + p].max(0.0);
        if p == 0 || self.n < (p + 2) as f64 {
            return None;
        }
        let mut cxx = DMatrix::<f64>::zeros(p, p);
        let mut cxy = DVector::<f64>::zeros(p);
        for i in 0..p {
            for j in 0..p {
                cxx[(i, j)] = self.c[i * k + j];
            }
            cxx[(i, i)] += self.ridge * self.c[i * k + i].abs().max(1e-300);
            cxy[i] = self.c[i * k + p];
        }
        let w = cxx.cholesky()?.solve(&cxy);
        let rss = (tss - w.dot(&cxy)).max(0.0);
        let intercept = self.mean[p] - (0..p).map(|i| w[i] * self.mean[i]).sum::<f64>();
        Some((w.iter().copied().collect(), intercept, rss, tss))
    }

    /// Weights, intercept, RSS and TSS of y (the last coordinate) on the coordinates `subset`.
    pub(super) fn solve_subset(&self, subset: &[usize]) -> Option<LeastSquares> {
        let k = self.k;
        let y = k - 1;
        let p = subset.len();
        let tss = self.c[y * k + y].max(0.0);
        if self.n < (p + 2) as f64 {
            return None;
        }
        if p == 0 {
            return Some((Vec::new(), self.mean[y], tss, tss));
        }
        let mut cxx = DMatrix::<f64>::zeros(p, p);
        let mut cxy = DVector::<f64>::zeros(p);
        for (a, &i) in subset.iter().enumerate() {
            for (b, &j) in subset.iter().enumerate() {
                cxx[(a, b)] = self.c[i * k + j];
            }
            cxx[(a, a)] += self.ridge * self.c[i * k + i].abs().max(1e-300);
            cxy[a] = self.c[i * k + y];
        }
        let w = cxx.cholesky()?.solve(&cxy);
        let rss = (tss - w.dot(&cxy)).max(0.0);
        let intercept = self.mean[y]
            - subset
                .iter()
                .enumerate()
                .map(|(a, &i)| w[a] * self.mean[i])
                .sum::<f64>();
        Some((w.iter().copied().collect(), intercept, rss, tss))
    }

    /// Residual sum of squares of y on x, and the TSS.
    pub(super) fn rss(&self) -> (f64, f64) {
        let tss = self.c[self.k * self.k - 1].max(0.0);
        self.solve()
            .map_or((tss, tss), |(_, _, rss, tss)| (rss, tss))
    }
}
