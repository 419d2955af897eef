//! Analytic redundancy between a measured quantity and a measured rate of it: over a sliding
//! window of `W` transitions, the quantity's change must equal its rate's integral,
//! `g(t) = x(t) − x(t−W) − Σ dt·(ẋ(i−1) + ẋ(i))/2`. For a robot joint read by an encoder and a
//! tachometer, `g` stays within about one encoder count in normal running (quantization, plus
//! the tachometer's integrated noise); a frozen or dropped encoder, or a failed tachometer,
//! drives it past that within a few counts' travel, long before the controller's reaction
//! shows in the model's NLL.
//!
//! Calibration ([`RateCheck::calibrate`]) on held-out normal runs: each pair's threshold is a
//! guard factor times the largest `|g|` any of them reached. By the order statistics alone a
//! new normal run exceeds a pair's largest maximum with probability at most `1/(n+1)` for `n`
//! runs; the guard keeps the real rate far below. Its default, 1.2, rests on what bounds `g`:
//! with an encoder that floors to counts, the two readings' quantization errors differ by less
//! than one count, so `|g|` stays under one count plus the tachometer's integrated noise and
//! the trapezoid rule's error. The SABiR plant's largest normal `|g|` is 1.02–1.03 counts over
//! 20 runs as over 400 (docs/results.md): a fifth of a count beyond it is about 25 standard
//! deviations of its tachometer's noise integrated over the window (5·10⁻⁴ rad/s per tick,
//! 2.5·10⁻⁶ rad over 100 ticks against a count of 3.14·10⁻⁴ rad). A tachometer whose errors
//! are not white (a scale error grows `g` with the travel) needs the rig's own calibration
//! runs and perhaps a larger guard (`models train --rate-guard`).
//!
//! The pairs are the caller's (this crate knows no robot): a name, a tag the caller gives
//! meaning to (the SABiR monitor stores the motor a crossing names), and the two variables.

use serde::{Deserialize, Serialize};

use crate::data::Trajectory;

/// The default window, transitions: measured best of 10, 20, 50, 100 and 200 on the simulated
/// frozen encoders at 2 kHz (docs/results.md).
pub const DEFAULT_WINDOW: usize = 100;

/// The default guard factor over the largest normal residual (it was 1.5; at 1.2
/// the frozen encoders' p90 delay falls from 39.5 to 25.5 ms with no fresh normal run crossing,
/// docs/results.md).
pub const DEFAULT_GUARD: f64 = 1.2;

/// Fewest held-out runs a threshold is calibrated on: fewer, and no rate check.
pub const MIN_CALIBRATION_RUNS: usize = 20;

/// A quantity and its rate, as the caller defines them.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RatePair {
    /// Its name, for people.
    pub name: String,
    /// A value the caller gives meaning to (what a crossing names).
    pub tag: u32,
    /// The state-vector index of the quantity.
    pub value: u16,
    /// The state-vector index of its rate (units of the quantity per second).
    pub rate: u16,
}

/// One calibrated pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibratedPair {
    /// The pair.
    pub pair: RatePair,
    /// The largest `|g|` over the calibration runs.
    pub largest_normal: f64,
    /// The threshold on `|g|`: the guard times `largest_normal`.
    pub threshold: f64,
}

/// Calibrated rate checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateCheck {
    /// The pairs.
    pub pairs: Vec<CalibratedPair>,
    /// Window `W`, transitions.
    pub window: usize,
    /// Seconds per transition (the integration step).
    pub period_s: f64,
    /// Threshold over the largest normal residual.
    pub guard: f64,
    /// Held-out runs the thresholds came from.
    pub calibration_runs: usize,
}

/// A pair beyond its threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateCrossing {
    /// Its index in [`RateCheck::pairs`].
    pub pair: usize,
    /// Its tag.
    pub tag: u32,
    /// The residual `g`.
    pub residual: f64,
    /// The threshold it crossed.
    pub threshold: f64,
}

impl RateCheck {
    /// Calibrates `pairs` at window `window` and step `period_s` from `maxima` (one entry per
    /// held-out normal run: each pair's largest `|g|`, [`run_maxima`]). `None` with fewer than
    /// [`MIN_CALIBRATION_RUNS`] runs, no pairs, or a pair whose maxima are not finite.
    pub fn calibrate(
        pairs: &[RatePair],
        window: usize,
        period_s: f64,
        guard: f64,
        maxima: &[Vec<f64>],
    ) -> Option<Self> {
        if pairs.is_empty() || maxima.len() < MIN_CALIBRATION_RUNS || window == 0 {
            return None;
        }
        let pairs = pairs
            .iter()
            .enumerate()
            .map(|(p, pair)| {
                let largest = crate::maxima::largest_of(maxima, p);
                (largest.is_finite() && largest > 0.0).then(|| CalibratedPair {
                    pair: pair.clone(),
                    largest_normal: largest,
                    threshold: guard * largest,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(Self {
            pairs,
            window,
            period_s,
            guard,
            calibration_runs: maxima.len(),
        })
    }
}

/// Each pair's largest `|g|` over one trajectory, at window `window` and step `period_s`: what
/// a held-out run contributes to the calibration (the same arithmetic as [`RateCheckState`]).
pub fn run_maxima(
    pairs: &[RatePair],
    window: usize,
    period_s: f64,
    trajectory: &Trajectory,
) -> Vec<f64> {
    let mut maxima = vec![0.0_f64; pairs.len()];
    for_each_residual(pairs, window, period_s, trajectory, |residuals| {
        for (m, g) in maxima.iter_mut().zip(residuals) {
            *m = m.max(g.abs());
        }
    });
    maxima
}

/// Each pair's residual `g` at every row of `trajectory` (0 before the window is full), at
/// window `window` and step `period_s`: the series [`run_maxima`] takes the largest of, for
/// experiments with other windows and thresholds.
pub fn run_residuals(
    pairs: &[RatePair],
    window: usize,
    period_s: f64,
    trajectory: &Trajectory,
) -> Vec<Vec<f64>> {
    let mut series = vec![Vec::with_capacity(trajectory.len()); pairs.len()];
    for_each_residual(pairs, window, period_s, trajectory, |residuals| {
        for (s, g) in series.iter_mut().zip(residuals) {
            s.push(*g);
        }
    });
    series
}

/// Hands the pairs' residuals after each row of `trajectory` to `each` (the arithmetic of
/// [`RateCheckState`]).
fn for_each_residual(
    pairs: &[RatePair],
    window: usize,
    period_s: f64,
    trajectory: &Trajectory,
    mut each: impl FnMut(&[f64]),
) {
    let mut state = RateCheckState::for_pairs(pairs.len(), window);
    for t in 0..trajectory.len() {
        let row = trajectory.row(t);
        state.push(
            pairs
                .iter()
                .map(|p| (row[p.value as usize], row[p.rate as usize])),
            period_s,
        );
        each(state.residuals());
    }
}

/// The running residuals of some pairs over consecutive states. Fixed size: pushing allocates
/// nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct RateCheckState {
    window: usize,
    pairs: usize,
    /// The last `window + 1` values per pair (ring).
    values: Vec<f64>,
    /// The last `window` increments per pair (ring).
    increments: Vec<f64>,
    /// The sum of each pair's increments in the ring.
    sums: Vec<f64>,
    /// Each pair's last rate.
    last_rate: Vec<f64>,
    /// Each pair's residual after the last push (0 until the window is full).
    residual: Vec<f64>,
    /// States pushed since the last reset.
    count: usize,
    /// Where the next value goes in each pair's value ring (`count % (window + 1)`).
    value_slot: usize,
    /// Where the next increment goes in each pair's increment ring (`count % window`).
    increment_slot: usize,
}

impl RateCheckState {
    /// An empty state for `check`'s pairs.
    pub fn new(check: &RateCheck) -> Self {
        Self::for_pairs(check.pairs.len(), check.window)
    }

    fn for_pairs(pairs: usize, window: usize) -> Self {
        let window = window.max(1);
        Self {
            window,
            pairs,
            values: vec![0.0; pairs * (window + 1)],
            increments: vec![0.0; pairs * window],
            sums: vec![0.0; pairs],
            last_rate: vec![0.0; pairs],
            residual: vec![0.0; pairs],
            count: 0,
            value_slot: 0,
            increment_slot: 0,
        }
    }

    /// Forgets every state (the next push starts a new window): after a gap in the states.
    pub fn reset(&mut self) {
        self.increments.fill(0.0);
        self.sums.fill(0.0);
        self.residual.fill(0.0);
        self.count = 0;
        self.value_slot = 0;
        self.increment_slot = 0;
    }

    /// Whether a full window lies behind the residuals.
    pub fn is_full(&self) -> bool {
        self.count > self.window
    }

    /// Each pair's residual after the last push (0 before the window is full).
    pub fn residuals(&self) -> &[f64] {
        &self.residual
    }

    /// The largest `|residual| / threshold` over the pairs (0 before the window is full): how
    /// far the checks are from crossing, on the scale where 1 is the threshold. No allocation.
    pub fn largest_ratio(&self, check: &RateCheck) -> f64 {
        if !self.is_full() {
            return 0.0;
        }
        check
            .pairs
            .iter()
            .zip(&self.residual)
            .map(|(p, g)| g.abs() / p.threshold)
            .fold(0.0, f64::max)
    }

    /// Pushes the next state's (value, rate) per pair, `period_s` after the previous one.
    fn push(&mut self, pairs: impl Iterator<Item = (f64, f64)>, period_s: f64) {
        let (w, c) = (self.window, self.count);
        let value_slot = self.value_slot;
        let increment_slot = self.increment_slot;
        // The value `w` states back sits in the slot after this one (the ring holds w + 1).
        let oldest_slot = if value_slot == w { 0 } else { value_slot + 1 };
        let resum = increment_slot == 0;
        for (p, (value, rate)) in pairs.enumerate() {
            let values = &mut self.values[p * (w + 1)..(p + 1) * (w + 1)];
            values[value_slot] = value;
            if c >= 1 {
                let inc = 0.5 * (self.last_rate[p] + rate) * period_s;
                let increments = &mut self.increments[p * w..(p + 1) * w];
                self.sums[p] += inc - increments[increment_slot];
                increments[increment_slot] = inc;
                if resum {
                    // Exactly, once per window: no drift from the running sum.
                    self.sums[p] = increments.iter().sum();
                }
            }
            self.last_rate[p] = rate;
            self.residual[p] = if c >= w {
                value - values[oldest_slot] - self.sums[p]
            } else {
                0.0
            };
        }
        self.count += 1;
        self.value_slot = oldest_slot;
        if c >= 1 {
            self.increment_slot = if increment_slot + 1 == w {
                0
            } else {
                increment_slot + 1
            };
        }
    }

    /// Pushes the state vector `state` (the next after the previous push) and returns the pair
    /// furthest beyond its threshold, if any. No allocation.
    pub fn step(&mut self, check: &RateCheck, state: &[f64]) -> Option<RateCrossing> {
        debug_assert_eq!(check.pairs.len(), self.pairs);
        self.push(
            check
                .pairs
                .iter()
                .map(|p| (state[p.pair.value as usize], state[p.pair.rate as usize])),
            check.period_s,
        );
        if !self.is_full() {
            return None;
        }
        let mut worst: Option<(f64, RateCrossing)> = None;
        for (i, p) in check.pairs.iter().enumerate() {
            let g = self.residual[i];
            let ratio = g.abs() / p.threshold;
            if ratio > 1.0 && worst.is_none_or(|(r, _)| ratio > r) {
                worst = Some((
                    ratio,
                    RateCrossing {
                        pair: i,
                        tag: p.pair.tag,
                        residual: g,
                        threshold: p.threshold,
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

    fn pair() -> RatePair {
        RatePair {
            name: "joint".into(),
            tag: 7,
            value: 0,
            rate: 1,
        }
    }

    /// A joint moving at `speed` rad/s, its encoder quantized to `count`, frozen from `freeze`.
    fn joint(rows: usize, speed: f64, count: f64, freeze: Option<usize>) -> Trajectory {
        let dt = 5e-4;
        let mut v = Vec::new();
        let mut held = None;
        for t in 0..rows {
            let truth = speed * t as f64 * dt;
            let mut reading = (truth / count).floor() * count;
            if freeze.is_some_and(|f| t >= f) {
                reading = *held.get_or_insert(reading);
            }
            v.extend_from_slice(&[reading, speed]);
        }
        Trajectory::from_raw(2, v).unwrap()
    }

    #[test]
    fn normal_residuals_stay_within_a_count_and_a_frozen_reading_crosses() {
        let count = 3.14e-4;
        let normal: Vec<Vec<f64>> = (0..MIN_CALIBRATION_RUNS)
            .map(|i| {
                run_maxima(
                    &[pair()],
                    100,
                    5e-4,
                    &joint(4000, 0.05 + 0.01 * i as f64, count, None),
                )
            })
            .collect();
        assert!(normal.iter().all(|m| m[0] <= count * 1.0001), "{normal:?}");
        let check = RateCheck::calibrate(&[pair()], 100, 5e-4, 1.5, &normal).unwrap();
        assert!(check.pairs[0].threshold <= 1.5 * count * 1.0001);
        // Frozen at row 2000, moving at 0.1 rad/s: 1.5 counts of travel take 4.7 ms.
        let frozen = joint(4000, 0.1, count, Some(2000));
        let mut state = RateCheckState::new(&check);
        let first = (0..frozen.len())
            .find(|&t| state.step(&check, frozen.row(t)).is_some())
            .expect("crossed");
        assert!(first >= 2000, "not before the freeze: {first}");
        assert!(first < 2000 + 40, "within 20 ms: row {first}");
        assert_eq!(state.step(&check, frozen.row(3000)).map(|c| c.tag), Some(7));
    }

    #[test]
    fn a_reset_starts_a_new_window_and_too_few_runs_calibrate_nothing() {
        let check = RateCheck::calibrate(&[pair()], 3, 1.0, 2.0, &vec![vec![1.0]; 20]).unwrap();
        let mut s = RateCheckState::new(&check);
        // Value 0 while the rate says 1 per step: the residual is −3 once the window is full.
        for _ in 0..4 {
            s.step(&check, &[0.0, 1.0]);
        }
        assert_eq!(s.residuals(), &[-3.0]);
        s.reset();
        assert!(s.step(&check, &[0.0, 1.0]).is_none() && !s.is_full());
        assert!(RateCheck::calibrate(&[pair()], 3, 1.0, 2.0, &vec![vec![1.0]; 19]).is_none());
    }
}
