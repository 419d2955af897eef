//! Detection by groups of variables: one CUSUM per group (Page's cumulative sum) of the
//! group's standardized excess NLL, beside the paper's smoothed NLL.
//!
//! Each transition's excess NLL per variable (`r²/2 − 1/2`, `DbnModel::score_with_excess`)
//! is summed over a group (for a robot: one motor's drive, sensor and loop variables, or a
//! subsystem's), standardized by the group's mean and σ over normal runs, and accumulated:
//! `C ← max(0, C + z − k)` with an allowance `k` (in σ). A group whose variables move together
//! away from what the model expects (a failing motor) crosses its threshold `h` long before the
//! average over every variable and 50 ticks does; an isolated excursion does not accumulate.
//!
//! Calibration ([`GroupCusum::calibrate`]) on held-out normal runs: the first quarter of them
//! gives each group's mean and σ, the rest each group's per-run maximum of `C`, and each group's
//! threshold is the split-conformal (or tail-extrapolated, [`crate::tail`]) bound at `β/G` for
//! `G` groups: with the smoothed NLL's threshold at its own share, a union bound keeps the
//! per-run false-alarm probability of all of them together at most the sum of the shares.
//!
//! The groups are the caller's (this crate knows no robot): a name, a tag the caller gives
//! meaning to (the SABiR monitor stores the motor or subsystem it names), and the variables.

use serde::{Deserialize, Serialize};

use crate::maxima::calibrate_maxima_with_tail;
use crate::tail::TailFit;

/// The default allowance `k`, in σ of a group's excess: measured best of 0.5, 2 and 4 on the
/// SABiR faults (docs/results.md).
pub const DEFAULT_ALLOWANCE: f64 = 2.0;

/// Fewest held-out runs the thresholds are calibrated on (beyond those that standardize). Each
/// group's share of the bound is small (β/2 over ten groups), so its threshold lies far in the
/// tail of the runs' maxima: from 15 runs (the quick evaluation's) the extrapolated thresholds
/// were too low (4 and 6 of 20 fresh normal runs alarmed at β = 0.05), from 300 they held
/// (1 of 400 at β = 0.0025). Fewer runs than this: no CUSUMs, the smoothed NLL alone.
pub const MIN_CALIBRATION_RUNS: usize = 100;

/// A group of variables as the caller defines it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct GroupDefinition {
    /// Its name, for people.
    pub name: String,
    /// A value the caller gives meaning to (what an alarm raised by this group names).
    pub tag: u32,
    /// The state-vector indices of its variables.
    pub variables: Vec<u16>,
}

/// One calibrated group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CusumGroup {
    /// The group.
    pub definition: GroupDefinition,
    /// Mean of the group's excess sum per transition over normal runs.
    pub mean: f64,
    /// Its standard deviation (0: the group never varies and is not monitored).
    pub sd: f64,
    /// The CUSUM's threshold (+∞: not monitored).
    pub threshold: f64,
    /// The tail fit the threshold was extrapolated with, if it was.
    pub tail: Option<TailFit>,
}

/// Calibrated per-group CUSUMs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupCusum {
    /// The groups.
    pub groups: Vec<CusumGroup>,
    /// Allowance `k`, in σ.
    pub allowance: f64,
    /// The per-run false-alarm probability all groups together are calibrated to (each gets
    /// `beta / groups`).
    pub beta: f64,
    /// Held-out runs the standardization came from.
    pub standardization_runs: usize,
    /// Held-out runs the thresholds came from.
    pub calibration_runs: usize,
}

/// A group crossing its threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupCrossing {
    /// Index into [`GroupCusum::groups`].
    pub group: usize,
    /// `C / h` of that group (≥ 1; the largest of the groups that crossed).
    pub ratio: f64,
}

impl GroupDefinition {
    /// The sum of `values` (one per state variable) over the group's variables.
    pub fn excess_of(&self, values: &[f64]) -> f64 {
        sum_of(values, &self.variables)
    }
}

fn sum_of(values: &[f64], indices: &[u16]) -> f64 {
    indices.iter().map(|&i| values[i as usize]).sum()
}

impl GroupCusum {
    /// Calibrates `groups` at allowance `allowance` for a per-run false-alarm probability of
    /// `beta` over all groups, from `series` ([`crate::calibration::group_excess_series`] of
    /// held-out normal runs):
    /// the first quarter (at least one run) standardizes, the rest calibrate. `None` when the
    /// rest are too few for a threshold beyond the largest maximum (fewer than
    /// [`MIN_CALIBRATION_RUNS`]): a threshold from a handful of runs would mean nothing.
    pub fn calibrate(
        groups: &[GroupDefinition],
        allowance: f64,
        beta: f64,
        series: &[Vec<f32>],
    ) -> Option<Self> {
        let g = groups.len();
        let split = (series.len() / 4).max(1);
        if series.len() < split + MIN_CALIBRATION_RUNS || g == 0 {
            return None;
        }
        let (standardize, calibrate) = series.split_at(split);
        let mut sum = vec![0.0f64; g];
        let mut sq = vec![0.0f64; g];
        let mut n = 0.0;
        for run in standardize {
            for row in run.chunks_exact(g) {
                for (j, &v) in row.iter().enumerate() {
                    sum[j] += f64::from(v);
                    sq[j] += f64::from(v) * f64::from(v);
                }
                n += 1.0;
            }
        }
        let mut out: Vec<CusumGroup> = groups
            .iter()
            .enumerate()
            .map(|(j, d)| {
                let mean = if n > 0.0 { sum[j] / n } else { 0.0 };
                let var = if n > 0.0 {
                    (sq[j] / n - mean * mean).max(0.0)
                } else {
                    0.0
                };
                CusumGroup {
                    definition: d.clone(),
                    mean,
                    sd: var.sqrt(),
                    threshold: f64::INFINITY,
                    tail: None,
                }
            })
            .collect();
        let mut maxima = vec![Vec::with_capacity(calibrate.len()); g];
        let mut state = vec![0.0; g];
        for run in calibrate {
            state.iter_mut().for_each(|c| *c = 0.0);
            let mut max = vec![0.0f64; g];
            for row in run.chunks_exact(g) {
                for j in 0..g {
                    let z = standardized(&out[j], f64::from(row[j]));
                    state[j] = (state[j] + z - allowance).max(0.0);
                    max[j] = max[j].max(state[j]);
                }
            }
            for j in 0..g {
                maxima[j].push(max[j]);
            }
        }
        let share = beta / g as f64;
        for (j, group) in out.iter_mut().enumerate() {
            if group.sd > 0.0 {
                let c = calibrate_maxima_with_tail(std::mem::take(&mut maxima[j]), 0, share, "");
                // A group whose CUSUM stayed at 0 on every normal run still needs some
                // evidence before it alarms: one allowance's worth.
                group.threshold = c.threshold.max(allowance);
                group.tail = c.tail;
            }
        }
        Some(Self {
            groups: out,
            allowance,
            beta,
            standardization_runs: standardize.len(),
            calibration_runs: calibrate.len(),
        })
    }

    /// Updates every group's CUSUM in `state` (one value per group, 0 at the start) with one
    /// transition's per-variable `excess`; the group furthest beyond its threshold, if any is.
    /// No allocation.
    pub fn step(&self, excess: &[f64], state: &mut [f64]) -> Option<GroupCrossing> {
        let mut crossing: Option<GroupCrossing> = None;
        for (j, g) in self.groups.iter().enumerate() {
            if g.sd <= 0.0 || !g.threshold.is_finite() {
                continue;
            }
            let z = standardized(g, sum_of(excess, &g.definition.variables));
            state[j] = (state[j] + z - self.allowance).max(0.0);
            let ratio = state[j] / g.threshold;
            if ratio >= 1.0 && crossing.is_none_or(|c| ratio > c.ratio) {
                crossing = Some(GroupCrossing { group: j, ratio });
            }
        }
        crossing
    }

    /// The largest `C / h` over the groups in `state` (0 when no group has a threshold): how
    /// far the CUSUMs are from crossing, on the scale where 1 is the threshold. No allocation.
    pub fn largest_ratio(&self, state: &[f64]) -> f64 {
        self.groups
            .iter()
            .zip(state)
            .filter(|(g, _)| g.sd > 0.0 && g.threshold.is_finite())
            .map(|(g, &c)| c / g.threshold)
            .fold(0.0, f64::max)
    }
}

fn standardized(g: &CusumGroup, value: f64) -> f64 {
    if g.sd > 0.0 {
        (value - g.mean) / g.sd
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn groups() -> Vec<GroupDefinition> {
        vec![
            GroupDefinition {
                name: "a".into(),
                tag: 1,
                variables: vec![0, 1],
            },
            GroupDefinition {
                name: "b".into(),
                tag: 2,
                variables: vec![2],
            },
        ]
    }

    /// Deterministic noise in [-1, 1).
    fn noise(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32 / (1u64 << 23) as f32) - 1.0
    }

    #[test]
    fn a_persistent_shift_of_one_group_crosses_its_threshold_and_noise_does_not() {
        let mut seed = 1;
        let series: Vec<Vec<f32>> = (0..200)
            .map(|_| (0..2 * 2000).map(|_| noise(&mut seed)).collect())
            .collect();
        let c = GroupCusum::calibrate(&groups(), 2.0, 0.01, &series).unwrap();
        assert_eq!(c.standardization_runs, 50);
        assert_eq!(c.calibration_runs, 150);
        for g in &c.groups {
            assert!(
                g.sd > 0.5 && g.sd < 0.7,
                "uniform noise: σ ≈ 0.58, {}",
                g.sd
            );
            assert!(g.threshold.is_finite() && g.threshold > 0.0);
        }
        // Normal noise: no crossing over a fresh run.
        let mut state = vec![0.0; 2];
        let mut excess = [0.0; 3];
        for _ in 0..2000 {
            excess[0] = f64::from(noise(&mut seed)) / 2.0;
            excess[1] = f64::from(noise(&mut seed)) / 2.0;
            excess[2] = f64::from(noise(&mut seed));
            assert_eq!(c.step(&excess, &mut state), None);
        }
        // Group b shifted by 3σ: it crosses, and it is the one named.
        let mut crossed = None;
        for t in 0..200 {
            excess[2] = f64::from(noise(&mut seed)) + 3.0 * c.groups[1].sd;
            if let Some(x) = c.step(&excess, &mut state) {
                crossed = Some((t, x));
                break;
            }
        }
        let (t, x) = crossed.expect("the shift is detected");
        assert_eq!(x.group, 1);
        assert!(x.ratio >= 1.0);
        assert!(t < 100, "within {t} transitions");
    }

    #[test]
    fn too_few_runs_give_no_calibration_and_a_constant_group_is_not_monitored() {
        assert!(GroupCusum::calibrate(&groups(), 2.0, 0.01, &[vec![0.0; 4]]).is_none());
        let few: Vec<Vec<f32>> = (0..132).map(|_| vec![0.0f32; 2 * 100]).collect();
        assert!(
            GroupCusum::calibrate(&groups(), 2.0, 0.01, &few).is_none(),
            "100 needed beyond the 33 that standardize"
        );
        let series: Vec<Vec<f32>> = (0..134).map(|_| vec![0.0f32; 2 * 100]).collect();
        let c = GroupCusum::calibrate(&groups(), 2.0, 0.01, &series).unwrap();
        assert!(
            c.groups
                .iter()
                .all(|g| g.sd == 0.0 && g.threshold.is_infinite())
        );
        let mut state = vec![0.0; 2];
        assert_eq!(c.step(&[100.0, 100.0, 100.0], &mut state), None);
    }
}
