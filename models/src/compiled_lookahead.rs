//! A [`Lookahead`] packed for the monitor's per-point work: each (horizon, context, target)
//! fit resolved (a context without a fit of its own already points at the pooled one) and
//! laid out in one array of rows and one of weights, in the order a point reads them, with
//! `ln σ` computed once.
//!
//! The trained predictor keeps each fit's weights in a vector of their own, and a point reads
//! fifteen fits, every tenth tick, after the plant and controller had the cores: its cost was
//! cache misses. The arithmetic is the predictor's own, in the same order, so the scores,
//! predictions and contributions are bit-identical to [`Lookahead`]'s (tested).

use crate::lookahead::{Lookahead, nll_of_zero};

/// One fit: its weights are `weights[first .. first + len]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Row {
    intercept: f64,
    sigma: f64,
    ln_sigma: f64,
    first: u32,
    len: u32,
}

/// The scoring part of a [`Lookahead`], packed ([module docs](self)). Scoring allocates
/// nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct CompiledLookahead {
    horizons: usize,
    /// Contexts plus the pooled one.
    contexts: usize,
    targets: usize,
    rows: Vec<Row>,
    weights: Vec<f64>,
}

impl CompiledLookahead {
    /// Packs `look`'s fits, horizon by horizon, context by context (the pooled one last),
    /// target by target.
    pub fn new(look: &Lookahead) -> Self {
        let contexts = look.contexts as usize + 1;
        let targets = look.targets.len();
        let mut packed = Self {
            horizons: look.horizons.len(),
            contexts,
            targets,
            rows: Vec::with_capacity(look.horizons.len() * contexts * targets),
            weights: Vec::new(),
        };
        for h in 0..packed.horizons {
            for c in 0..contexts {
                for j in 0..targets {
                    let f = look.fit(h, c, j);
                    packed.rows.push(Row {
                        intercept: f.intercept,
                        sigma: f.sigma,
                        ln_sigma: f.sigma.ln(),
                        first: packed.weights.len() as u32,
                        len: f.weights.len() as u32,
                    });
                    packed.weights.extend(&f.weights);
                }
            }
        }
        packed
    }

    /// Bytes the packed arrays hold.
    pub fn packed_bytes(&self) -> usize {
        self.rows.len() * std::mem::size_of::<Row>() + self.weights.len() * 8
    }

    /// The rows of horizon `h`, context `c` (out of range: the pooled fit), one per target.
    #[inline]
    fn rows(&self, h: usize, c: usize) -> &[Row] {
        let c = c.min(self.contexts - 1);
        let start = (h * self.contexts + c) * self.targets;
        &self.rows[start..start + self.targets]
    }

    /// The fit's mean, as [`crate::lookahead::LookaheadFit::mean`] computes it.
    #[inline]
    fn mean(&self, row: &Row, x: &[f64]) -> f64 {
        let w = &self.weights[row.first as usize..(row.first + row.len) as usize];
        row.intercept + w.iter().zip(x).map(|(w, v)| w * v).sum::<f64>()
    }

    /// [`Lookahead::predict`]: the predicted targets at horizon `h`, into `out`.
    pub fn predict(&self, h: usize, c: usize, x: &[f64], out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(self.rows(h, c)) {
            *o = self.mean(row, x);
        }
    }

    /// [`Lookahead::score`]: the NLL of no deviation at horizon `h`, summed over targets.
    pub fn score(&self, h: usize, c: usize, x: &[f64]) -> f64 {
        self.rows(h, c)
            .iter()
            .map(|row| nll_of_zero(self.mean(row, x), row.sigma, row.ln_sigma))
            .sum()
    }

    /// [`Lookahead::contributions`]: per feature, `|w·x| / σ` summed over targets.
    pub fn contributions(&self, h: usize, c: usize, x: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for row in self.rows(h, c) {
            let w = &self.weights[row.first as usize..(row.first + row.len) as usize];
            for (o, (w, v)) in out.iter_mut().zip(w.iter().zip(x)) {
                *o += (w * v / row.sigma).abs();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lookahead::LookaheadFit;

    /// Two horizons, two contexts (the second without a fit of its own) and the pooled one,
    /// two targets, three features.
    fn lookahead() -> Lookahead {
        let mut fits = Vec::new();
        for h in 0..2 {
            for c in 0..3 {
                for j in 0..2 {
                    let k = (h * 3 + c) * 2 + j;
                    fits.push(LookaheadFit {
                        intercept: 0.1 * k as f64 - 0.7,
                        weights: vec![0.3 + 0.01 * k as f64, -1.2, 0.05 * k as f64],
                        sigma: 0.2 + 0.03 * k as f64,
                        samples: if c == 1 { 0 } else { 100 },
                    });
                }
            }
        }
        Lookahead {
            feature_set: "test".into(),
            features: vec!["a".into(), "b".into(), "c".into()],
            targets: vec!["x".into(), "y".into()],
            horizons: vec![10, 100],
            contexts: 2,
            fits,
            calibration: vec![None, None],
        }
    }

    #[test]
    fn packed_predictions_are_bit_identical_to_the_predictors() {
        let look = lookahead();
        let packed = CompiledLookahead::new(&look);
        assert!(packed.packed_bytes() > 0);
        for k in 0..200 {
            let x = [
                k as f64 * 0.37 - 30.0,
                (k % 7) as f64,
                1.0 / (1.0 + k as f64),
            ];
            // Context 1 has no fit (the pooled one stands in), 2 is the pooled, 5 out of range.
            for c in [0, 1, 2, 5] {
                for h in 0..2 {
                    assert_eq!(
                        look.score(h, c, &x).to_bits(),
                        packed.score(h, c, &x).to_bits()
                    );
                    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
                    look.predict(h, c, &x, &mut a);
                    packed.predict(h, c, &x, &mut b);
                    assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
                    let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
                    look.contributions(h, c, &x, &mut a);
                    packed.contributions(h, c, &x, &mut b);
                    assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
                }
            }
        }
        // The pooled fallback is the pooled fit, not context 1's unfitted row.
        let x = [1.0, 2.0, 3.0];
        assert_eq!(packed.score(0, 1, &x), packed.score(0, 2, &x));
        assert_ne!(packed.score(0, 0, &x), packed.score(0, 2, &x));
    }
}
