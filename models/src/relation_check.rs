//! Analytic redundancy by a fitted linear relation: one measured variable predicted from a few
//! others (this state's and the last), `y(t) ≈ a·x(t) + c`, fitted by least squares on normal
//! data. Its standardized residual `z = (y − a·x − c)/σ`, averaged over a sliding window of `W`
//! states, stays near zero in normal running; a fault that breaks the relation moves the mean
//! however small the per-state change, as long as it persists. For a DC motor, the current
//! reading against the commanded voltage and the speed is such a relation: an amplifier that
//! cuts its commands, a higher winding resistance or a weaker magnet break it, long before the
//! one-step model's NLL or the controller's reaction shows them.
//!
//! Fitting ([`RelationMoments`], from training trajectories one at a time) and calibration
//! ([`RelationCheck::calibrate`], on held-out normal runs: each relation's threshold is a guard
//! factor times the largest `|mean z|` any of them reached) are separate passes over separate
//! runs, so the threshold is not measured on the data the coefficients were fitted to. By the
//! order statistics a new normal run exceeds a relation's largest maximum with probability at
//! most `1/(n+1)` for `n` runs; the guard keeps it far rarer.
//!
//! The relations are the caller's (this crate knows no robot): a name, a tag the caller gives
//! meaning to (the SABiR monitor stores the motor a crossing names), the target and its inputs.

use serde::{Deserialize, Serialize};

use crate::data::Trajectory;

/// The default window, states: 50 (25 ms at 2 kHz) measured against 10, 20 and 100 on the
/// simulated amplifier saturations and drive degradations (docs/results.md).
pub const DEFAULT_WINDOW: usize = 50;

/// The default guard factor over the largest normal `|mean z|`.
pub const DEFAULT_GUARD: f64 = 1.5;

/// Fewest held-out runs a threshold is calibrated on: fewer, and no relation check.
pub const MIN_CALIBRATION_RUNS: usize = 20;

/// The largest lag an input may have: this state (0) or the one before (1).
pub const MAX_LAG: u8 = 1;

/// One input of a relation: a state-vector variable, now or one state back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RelationInput {
    /// Its state-vector index.
    pub variable: u16,
    /// States back: 0 (this state) or 1 (the one before).
    pub lag: u8,
}

/// A relation, as the caller defines it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Relation {
    /// Its name, for people.
    pub name: String,
    /// A value the caller gives meaning to (what a crossing names).
    pub tag: u32,
    /// The state-vector index of the predicted variable.
    pub target: u16,
    /// What predicts it (an intercept is always fitted beside them).
    pub inputs: Vec<RelationInput>,
}

/// A relation with its least-squares coefficients.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FittedRelation {
    /// The relation.
    pub relation: Relation,
    /// One coefficient per input, in order, then the intercept.
    pub coefficients: Vec<f64>,
    /// The residual's standard deviation over the fitting data.
    pub sigma: f64,
    /// Rows it was fitted on.
    pub rows: u64,
}

/// One calibrated relation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibratedRelation {
    /// The fitted relation.
    pub fitted: FittedRelation,
    /// The largest `|mean z|` over the calibration runs.
    pub largest_normal: f64,
    /// The threshold on `|mean z|`: the guard times `largest_normal`.
    pub threshold: f64,
}

/// Calibrated relation checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RelationCheck {
    /// The relations.
    pub relations: Vec<CalibratedRelation>,
    /// Window `W`, states.
    pub window: usize,
    /// Threshold over the largest normal `|mean z|`.
    pub guard: f64,
    /// Held-out runs the thresholds came from.
    pub calibration_runs: usize,
}

/// A relation beyond its threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelationCrossing {
    /// Its index in [`RelationCheck::relations`].
    pub relation: usize,
    /// Its tag.
    pub tag: u32,
    /// The window's mean standardized residual.
    pub mean_residual: f64,
    /// The threshold it crossed.
    pub threshold: f64,
}

/// The least-squares sums of some relations over the rows folded in: enough to fit them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RelationMoments {
    /// Per relation: `XᵀX` (row-major, inputs + intercept squared), `Xᵀy`, `yᵀy`.
    sums: Vec<(Vec<f64>, Vec<f64>, f64)>,
    /// Rows folded in.
    rows: u64,
}

impl RelationMoments {
    /// The sums of `relations` over `trajectory`'s rows (every row with a full lag behind it).
    pub fn of_trajectory(relations: &[Relation], trajectory: &Trajectory) -> Self {
        let mut out = Self::empty(relations);
        let mut x = Vec::new();
        for t in usize::from(MAX_LAG)..trajectory.len() {
            for (r, (xtx, xty, yy)) in relations.iter().zip(out.sums.iter_mut()) {
                inputs_at(r, trajectory, t, &mut x);
                let y = trajectory.row(t)[r.target as usize];
                let k = x.len();
                for i in 0..k {
                    xty[i] += x[i] * y;
                    for j in 0..k {
                        xtx[i * k + j] += x[i] * x[j];
                    }
                }
                *yy += y * y;
            }
            out.rows += 1;
        }
        out
    }

    /// No rows of `relations` yet.
    pub fn empty(relations: &[Relation]) -> Self {
        Self {
            sums: relations
                .iter()
                .map(|r| {
                    let k = r.inputs.len() + 1;
                    (vec![0.0; k * k], vec![0.0; k], 0.0)
                })
                .collect(),
            rows: 0,
        }
    }

    /// Adds another's sums (of the same relations).
    pub fn merge(&mut self, other: &Self) {
        for ((a, b, c), (x, y, z)) in self.sums.iter_mut().zip(&other.sums) {
            a.iter_mut().zip(x).for_each(|(a, x)| *a += x);
            b.iter_mut().zip(y).for_each(|(b, y)| *b += y);
            *c += z;
        }
        self.rows += other.rows;
    }

    /// Rows folded in.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The least-squares fit of each relation. `None` when there are too few rows, or a
    /// relation's inputs are degenerate (a constant input, or two that move together exactly)
    /// or its residual is zero or not finite.
    pub fn fit(&self, relations: &[Relation]) -> Option<Vec<FittedRelation>> {
        if relations.is_empty() || self.sums.len() != relations.len() {
            return None;
        }
        relations
            .iter()
            .zip(&self.sums)
            .map(|(r, (xtx, xty, yy))| {
                let k = r.inputs.len() + 1;
                if self.rows < 10 * k as u64 {
                    return None;
                }
                let a = solve(xtx, xty, k)?;
                // Residual sum of squares: yᵀy − 2aᵀXᵀy + aᵀXᵀXa.
                let xa: Vec<f64> = (0..k)
                    .map(|i| (0..k).map(|j| xtx[i * k + j] * a[j]).sum())
                    .collect();
                let ss = yy - 2.0 * dot(&a, xty) + dot(&a, &xa);
                let sigma = (ss.max(0.0) / (self.rows as f64 - k as f64)).sqrt();
                (sigma.is_finite() && sigma > 0.0).then(|| FittedRelation {
                    relation: r.clone(),
                    coefficients: a,
                    sigma,
                    rows: self.rows,
                })
            })
            .collect()
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// Relation `r`'s inputs at row `t` (which has `MAX_LAG` rows behind it), then 1.
fn inputs_at(r: &Relation, trajectory: &Trajectory, t: usize, x: &mut Vec<f64>) {
    x.clear();
    x.extend(
        r.inputs
            .iter()
            .map(|i| trajectory.row(t - usize::from(i.lag))[i.variable as usize]),
    );
    x.push(1.0);
}

/// Solves `A a = b` for a symmetric `k × k` `A` by Gaussian elimination with partial pivoting,
/// on each input scaled by its diagonal (voltages and speeds differ by orders of magnitude).
/// `None` when `A` is singular to working precision.
fn solve(xtx: &[f64], xty: &[f64], k: usize) -> Option<Vec<f64>> {
    let scale: Vec<f64> = (0..k).map(|i| xtx[i * k + i].sqrt()).collect();
    if scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return None;
    }
    let mut a: Vec<f64> = (0..k * k)
        .map(|n| xtx[n] / (scale[n / k] * scale[n % k]))
        .collect();
    let mut b: Vec<f64> = (0..k).map(|i| xty[i] / scale[i]).collect();
    for c in 0..k {
        let p = (c..k).max_by(|&i, &j| a[i * k + c].abs().total_cmp(&a[j * k + c].abs()))?;
        if a[p * k + c].abs() < 1e-12 {
            return None;
        }
        for j in 0..k {
            a.swap(c * k + j, p * k + j);
        }
        b.swap(c, p);
        for r in c + 1..k {
            let f = a[r * k + c] / a[c * k + c];
            for j in c..k {
                a[r * k + j] -= f * a[c * k + j];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; k];
    for c in (0..k).rev() {
        let s: f64 = (c + 1..k).map(|j| a[c * k + j] * x[j]).sum();
        x[c] = (b[c] - s) / a[c * k + c];
    }
    let x: Vec<f64> = x.iter().zip(&scale).map(|(x, s)| x / s).collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

impl RelationCheck {
    /// Calibrates `fitted` at window `window` from `maxima` (one entry per held-out normal run:
    /// each relation's largest `|mean z|`, [`run_maxima`]). `None` with fewer than
    /// [`MIN_CALIBRATION_RUNS`] runs, no relations, or a relation whose maxima are not finite.
    pub fn calibrate(
        fitted: &[FittedRelation],
        window: usize,
        guard: f64,
        maxima: &[Vec<f64>],
    ) -> Option<Self> {
        if fitted.is_empty() || maxima.len() < MIN_CALIBRATION_RUNS || window == 0 {
            return None;
        }
        let relations = fitted
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let largest = crate::maxima::largest_of(maxima, k);
                (largest.is_finite() && largest > 0.0).then(|| CalibratedRelation {
                    fitted: f.clone(),
                    largest_normal: largest,
                    threshold: guard * largest,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Self {
            relations,
            window,
            guard,
            calibration_runs: maxima.len(),
        })
    }
}

/// Each relation's largest `|mean z|` over one trajectory at window `window`: what a held-out
/// run contributes to the calibration (the same arithmetic as [`RelationCheckState`]).
pub fn run_maxima(fitted: &[FittedRelation], window: usize, trajectory: &Trajectory) -> Vec<f64> {
    let mut state = RelationCheckState::for_relations(fitted.iter(), window);
    let mut maxima = vec![0.0_f64; fitted.len()];
    for t in 0..trajectory.len() {
        state.push(fitted.iter(), trajectory.row(t));
        for (m, z) in maxima.iter_mut().zip(state.means()) {
            *m = m.max(z.abs());
        }
    }
    maxima
}

/// The running window means of some relations over consecutive states. Fixed size: pushing
/// allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct RelationCheckState {
    window: usize,
    /// Per relation, the last state's value of each input (for the lag-1 inputs).
    previous: Vec<Vec<f64>>,
    /// The last `window` standardized residuals per relation (ring, `relations × window`).
    residuals: Vec<f64>,
    /// The sum of each relation's residuals in the ring.
    sums: Vec<f64>,
    /// Each relation's window mean after the last push (0 until the window is full).
    mean: Vec<f64>,
    /// States pushed since the last reset.
    count: usize,
    /// Where the next residual goes in each relation's ring (`(count − 1) % window`).
    slot: usize,
}

impl RelationCheckState {
    /// An empty state for `check`'s relations.
    pub fn new(check: &RelationCheck) -> Self {
        Self::for_relations(check.relations.iter().map(|r| &r.fitted), check.window)
    }

    fn for_relations<'a>(
        fitted: impl ExactSizeIterator<Item = &'a FittedRelation>,
        window: usize,
    ) -> Self {
        let window = window.max(1);
        let previous: Vec<Vec<f64>> = fitted.map(|f| vec![0.0; f.relation.inputs.len()]).collect();
        let n = previous.len();
        Self {
            window,
            previous,
            residuals: vec![0.0; n * window],
            sums: vec![0.0; n],
            mean: vec![0.0; n],
            count: 0,
            slot: 0,
        }
    }

    /// Forgets every state (the next push starts a new window): after a gap in the states.
    pub fn reset(&mut self) {
        self.residuals.fill(0.0);
        self.sums.fill(0.0);
        self.mean.fill(0.0);
        self.count = 0;
        self.slot = 0;
    }

    /// Whether a full window lies behind the means.
    pub fn is_full(&self) -> bool {
        self.count > self.window
    }

    /// Each relation's window mean after the last push (0 before the window is full).
    pub fn means(&self) -> &[f64] {
        &self.mean
    }

    /// The largest `|window mean| / threshold` over the relations (0 before the window is
    /// full): how far the checks are from crossing, on the scale where 1 is the threshold. No
    /// allocation.
    pub fn largest_ratio(&self, check: &RelationCheck) -> f64 {
        if !self.is_full() {
            return 0.0;
        }
        check
            .relations
            .iter()
            .zip(&self.mean)
            .map(|(r, z)| z.abs() / r.threshold)
            .fold(0.0, f64::max)
    }

    /// Pushes the next state.
    fn push<'a>(&mut self, fitted: impl Iterator<Item = &'a FittedRelation>, state: &[f64]) {
        let (w, c, slot) = (self.window, self.count, self.slot);
        let resum = slot == 0;
        for (k, f) in fitted.enumerate() {
            let previous = &mut self.previous[k];
            if c >= 1 {
                let inputs = &f.relation.inputs;
                let mut predicted = f.coefficients[inputs.len()];
                for (i, input) in inputs.iter().enumerate() {
                    let x = if input.lag == 0 {
                        state[input.variable as usize]
                    } else {
                        previous[i]
                    };
                    predicted += f.coefficients[i] * x;
                }
                let z = (state[f.relation.target as usize] - predicted) / f.sigma;
                let ring = &mut self.residuals[k * w..(k + 1) * w];
                self.sums[k] += z - ring[slot];
                ring[slot] = z;
                if resum {
                    // Exactly, once per window: no drift from the running sum.
                    self.sums[k] = ring.iter().sum();
                }
                self.mean[k] = if c >= w { self.sums[k] / w as f64 } else { 0.0 };
            }
            for (p, input) in previous.iter_mut().zip(&f.relation.inputs) {
                *p = state[input.variable as usize];
            }
        }
        if c >= 1 {
            self.slot = if slot + 1 == w { 0 } else { slot + 1 };
        }
        self.count += 1;
    }

    /// Pushes the state vector `state` (the next after the previous push) and returns the
    /// relation furthest beyond its threshold, if any. No allocation.
    pub fn step(&mut self, check: &RelationCheck, state: &[f64]) -> Option<RelationCrossing> {
        debug_assert_eq!(check.relations.len(), self.previous.len());
        self.push(check.relations.iter().map(|r| &r.fitted), state);
        self.crossing(check)
    }

    /// Takes `state` as the next state's inputs but leaves its residual out of the windows
    /// (the relation does not hold for it by cause known: a motor command the plant did not
    /// apply on time), and returns the crossing of the unchanged means. No allocation.
    pub fn skip(&mut self, check: &RelationCheck, state: &[f64]) -> Option<RelationCrossing> {
        for (previous, r) in self.previous.iter_mut().zip(&check.relations) {
            for (p, input) in previous.iter_mut().zip(&r.fitted.relation.inputs) {
                *p = state[input.variable as usize];
            }
        }
        if self.count == 0 {
            self.count = 1;
        }
        self.crossing(check)
    }

    /// The relation furthest beyond its threshold at the present means, if any.
    fn crossing(&self, check: &RelationCheck) -> Option<RelationCrossing> {
        if !self.is_full() {
            return None;
        }
        let mut worst: Option<(f64, RelationCrossing)> = None;
        for (k, r) in check.relations.iter().enumerate() {
            let z = self.mean[k];
            let ratio = z.abs() / r.threshold;
            if ratio > 1.0 && worst.is_none_or(|(q, _)| ratio > q) {
                worst = Some((
                    ratio,
                    RelationCrossing {
                        relation: k,
                        tag: r.fitted.relation.tag,
                        mean_residual: z,
                        threshold: r.threshold,
                    },
                ));
            }
        }
        worst.map(|(_, c)| c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `y = 2·u(t−1) − 0.5·v + 0.1 + noise`, with `u` and `v` wandering; from row `fault` on,
    /// `y` falls short by `shift` (a broken relation).
    fn rows(n: usize, seed: u64, fault: Option<(usize, f64)>) -> Trajectory {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut noise = || {
            // Sum of four uniforms: roughly normal, deviation about 0.58.
            (0..4)
                .map(|_| {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .sum::<f64>()
        };
        let mut v = Vec::new();
        let mut last_u = 0.0;
        for t in 0..n {
            let u = (t as f64 * 0.01).sin() + 0.1 * noise();
            let w = (t as f64 * 0.003).cos();
            let mut y = 2.0 * last_u - 0.5 * w + 0.1 + 0.01 * noise();
            if let Some((f, shift)) = fault
                && t >= f
            {
                y -= shift;
            }
            v.extend_from_slice(&[u, w, y]);
            last_u = u;
        }
        Trajectory::from_raw(3, v).unwrap()
    }

    fn relation() -> Relation {
        Relation {
            name: "y".into(),
            tag: 4,
            target: 2,
            inputs: vec![
                RelationInput {
                    variable: 0,
                    lag: 1,
                },
                RelationInput {
                    variable: 1,
                    lag: 0,
                },
            ],
        }
    }

    #[test]
    fn the_fit_finds_the_relation_and_a_small_persistent_shift_crosses() {
        let rel = [relation()];
        let mut moments = RelationMoments::empty(&rel);
        for seed in 0..4 {
            moments.merge(&RelationMoments::of_trajectory(
                &rel,
                &rows(3000, seed, None),
            ));
        }
        let fitted = moments.fit(&rel).expect("fits");
        let a = &fitted[0].coefficients;
        assert!(
            (a[0] - 2.0).abs() < 1e-2 && (a[1] + 0.5).abs() < 1e-2,
            "{a:?}"
        );
        assert!((a[2] - 0.1).abs() < 1e-2, "{a:?}");
        assert!(
            (fitted[0].sigma - 0.0058).abs() < 0.001,
            "{}",
            fitted[0].sigma
        );
        let maxima: Vec<Vec<f64>> = (10..30)
            .map(|seed| run_maxima(&fitted, 50, &rows(3000, seed, None)))
            .collect();
        let check = RelationCheck::calibrate(&fitted, 50, 1.5, &maxima).expect("calibrates");
        // The window mean of a unit-variance residual over 50 states: about 0.14 deviation,
        // and its largest over 20 runs a few of those.
        assert!(check.relations[0].largest_normal < 1.0);
        // A shift of one residual deviation (0.58·0.01): each state alone is within the noise.
        let faulty = rows(3000, 99, Some((2000, 0.0058)));
        let mut state = RelationCheckState::new(&check);
        let first = (0..faulty.len())
            .find(|&t| state.step(&check, faulty.row(t)).is_some())
            .expect("crossed");
        assert!((2000..2100).contains(&first), "row {first}");
        let crossing = state.step(&check, faulty.row(2500)).expect("still beyond");
        assert_eq!(crossing.tag, 4);
        assert!(crossing.mean_residual < 0.0, "y falls short: {crossing:?}");
    }

    #[test]
    fn degenerate_inputs_fit_nothing_and_too_few_runs_calibrate_nothing() {
        let mut constant = relation();
        constant.inputs[1].variable = 0;
        constant.inputs[1].lag = 1;
        let rel = [constant];
        let m = RelationMoments::of_trajectory(&rel, &rows(2000, 1, None));
        assert!(m.fit(&rel).is_none(), "an input twice is singular");
        let rel = [relation()];
        let fitted = RelationMoments::of_trajectory(&rel, &rows(2000, 1, None))
            .fit(&rel)
            .unwrap();
        assert!(RelationCheck::calibrate(&fitted, 50, 1.5, &vec![vec![0.5]; 19]).is_none());
        let check = RelationCheck::calibrate(&fitted, 3, 1.5, &vec![vec![0.5]; 20]).unwrap();
        let mut s = RelationCheckState::new(&check);
        for t in 0..4 {
            s.step(&check, rows(10, 1, None).row(t));
        }
        assert!(s.is_full());
        s.reset();
        assert!(!s.is_full() && s.means() == [0.0]);
    }
}
