//! Why a detection fired: each variable's excess NLL over what the model expects of normal
//! operation, averaged over the same window as the smoothed score, and the motor or subsystem
//! ([`Cause`]) whose variables are, on average, furthest in excess.
//!
//! The excess of one variable at one tick is `r²/2 - 1/2` (`r` its residual in σ, capped as
//! the NLL is; [`models::DbnModel::score_with_excess`]): zero on average where the model fits,
//! so a variable that is merely noisy or has a large log-normalizer does not crowd out the one
//! that moved. A single tick's terms (what alarms carried before) change from tick to tick;
//! the window's mean is what the smoothed score crossed the threshold with.

use sabir_protocol::{ALARM_CONTRIBUTORS, Cause, cause_of};

/// How many causes there are (the length of [`Cause::ALL`]).
const CAUSES: usize = Cause::ALL.len();

/// How a cause's share is taken from its variables' positive excesses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroupRule {
    /// Their mean over the cause's predicted variables (what the monitor uses): a cause is
    /// named for how far its variables are, typically, out of the normal, so the kinematics'
    /// 43 variables, each a function of every encoder, do not outvote a motor's 12.
    Mean,
    /// Their sum (measured against `Mean` in docs/results.md, "Root cause").
    Sum,
}

/// The explanation of a detection: its top variables and the cause they point at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Explanation {
    /// Top variables (state-vector index, mean excess NLL over the window, nats), largest
    /// first; `count` are meaningful, all of them positive.
    pub contributors: [(u16, f64); ALARM_CONTRIBUTORS],
    /// Meaningful entries of `contributors`.
    pub count: usize,
    /// The cause whose variables' positive excesses are largest by the rule
    /// ([`Cause::Unexplained`] when no variable is in excess).
    pub cause: Cause,
    /// That cause's share, nats (the mean or the sum of its variables' positive excesses).
    pub cause_excess: f64,
}

/// Explains `values` (one per state variable: a window's mean excess, or any per-variable
/// evidence) by the monitor's rule, [`GroupRule::Mean`], counting only the variables
/// `predicted` marks. No allocation.
pub fn explain(values: &[f64], predicted: &[bool]) -> Explanation {
    explain_with(values, predicted, GroupRule::Mean)
}

/// As [`explain`], grouping by `rule`. No allocation.
pub fn explain_with(values: &[f64], predicted: &[bool], rule: GroupRule) -> Explanation {
    let mut top = [(0u16, f64::NEG_INFINITY); ALARM_CONTRIBUTORS];
    let mut per_cause = [0.0f64; CAUSES];
    let mut members = [0usize; CAUSES];
    for (i, (&v, &p)) in values.iter().zip(predicted).enumerate() {
        if !p {
            continue;
        }
        let c = cause_of(i) as usize;
        members[c] += 1;
        if v.is_nan() || v <= 0.0 {
            continue;
        }
        per_cause[c] += v;
        if v > top[ALARM_CONTRIBUTORS - 1].1 {
            let mut k = ALARM_CONTRIBUTORS - 1;
            while k > 0 && top[k - 1].1 < v {
                top[k] = top[k - 1];
                k -= 1;
            }
            top[k] = (i as u16, v);
        }
    }
    let count = top.iter().filter(|t| t.1.is_finite()).count();
    let (mut cause, mut cause_excess) = (Cause::Unexplained, 0.0);
    for c in Cause::ALL {
        let k = c as usize;
        let share = match rule {
            GroupRule::Sum => per_cause[k],
            GroupRule::Mean if members[k] > 0 => per_cause[k] / members[k] as f64,
            GroupRule::Mean => 0.0,
        };
        if share > cause_excess {
            cause = c;
            cause_excess = share;
        }
    }
    for t in &mut top[count..] {
        *t = (0, 0.0);
    }
    Explanation {
        contributors: top,
        count,
        cause,
        cause_excess,
    }
}

/// Each variable's mean excess over the last `window` scored transitions, kept in O(width) per
/// transition with a ring and running sums; one variable's sum is recomputed exactly per
/// transition, in turn, so rounding cannot drift. Allocates only in [`Self::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct WindowedExcess {
    width: usize,
    window: usize,
    ring: Vec<f64>,
    sums: Vec<f64>,
    means: Vec<f64>,
    next: usize,
    filled: usize,
    refresh: usize,
}

impl WindowedExcess {
    /// Windowed means of `width` variables over `window` transitions (≥ 1).
    pub fn new(width: usize, window: usize) -> Self {
        let window = window.max(1);
        Self {
            width,
            window,
            ring: vec![0.0; width * window],
            sums: vec![0.0; width],
            means: vec![0.0; width],
            next: 0,
            filled: 0,
            refresh: 0,
        }
    }

    /// Adds one transition's excesses (`width` values, finite).
    pub fn push(&mut self, excess: &[f64]) {
        let row = &mut self.ring[self.next * self.width..(self.next + 1) * self.width];
        for ((sum, old), &new) in self.sums.iter_mut().zip(row.iter_mut()).zip(excess) {
            *sum += new - *old;
            *old = new;
        }
        self.next = (self.next + 1) % self.window;
        self.filled = (self.filled + 1).min(self.window);
        if self.width > 0 {
            let i = self.refresh;
            self.sums[i] = (0..self.filled)
                .map(|k| self.ring[k * self.width + i])
                .sum();
            self.refresh = (i + 1) % self.width;
        }
    }

    /// Each variable's mean over the window (0 before the first transition). No allocation
    /// after the first call.
    pub fn means(&mut self) -> &[f64] {
        let n = self.filled.max(1) as f64;
        for (m, s) in self.means.iter_mut().zip(&self.sums) {
            *m = s / n;
        }
        &self.means
    }

    /// Empties the window.
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.sums.fill(0.0);
        self.next = 0;
        self.filled = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sabir_protocol::schema::{STATE_LEN, state_schema};

    fn index_of(name: &str) -> usize {
        state_schema().iter().position(|v| v.name == name).unwrap()
    }

    #[test]
    fn the_windowed_means_are_the_last_windows_means() {
        let mut w = WindowedExcess::new(3, 4);
        let rows: Vec<[f64; 3]> = (0..20)
            .map(|k| [k as f64, (k * k) as f64 * 0.1, -(k as f64)])
            .collect();
        for (k, r) in rows.iter().enumerate() {
            w.push(r);
            let from = (k + 1).saturating_sub(4);
            let n = (k + 1 - from) as f64;
            let means = w.means().to_vec();
            for i in 0..3 {
                let want: f64 = rows[from..=k].iter().map(|r| r[i]).sum::<f64>() / n;
                assert!((means[i] - want).abs() < 1e-9, "tick {k} var {i}");
            }
        }
        w.reset();
        assert!(w.means().iter().all(|&m| m == 0.0));
    }

    #[test]
    fn the_cause_is_the_group_furthest_in_excess_not_the_largest_variable() {
        let predicted = vec![true; STATE_LEN];
        let mut values = vec![-0.3; STATE_LEN];
        // One kinematic variable far out, but rear2's loop is further out on average.
        values[index_of("jacobian_x_front1")] = 9.0;
        values[index_of("motor_position_rear2")] = 4.0;
        values[index_of("innovation_rear2")] = 3.5;
        values[index_of("voltage_rear2")] = 3.0;
        let e = explain(&values, &predicted);
        assert_eq!(e.cause, Cause::MotorRear2);
        assert!(
            (e.cause_excess - 10.5 / 12.0).abs() < 1e-12,
            "mean over its 12"
        );
        // Many kinematic variables slightly out outweigh it in sum, not on average.
        for name in ["x", "y", "z", "yaw", "pitch"] {
            for j in sabir_protocol::cause::JOINT_NAMES {
                values[index_of(&format!("jacobian_{name}_{j}"))] = 0.5;
            }
        }
        values[index_of("jacobian_x_front1")] = 9.0;
        assert_eq!(explain(&values, &predicted).cause, Cause::MotorRear2);
        assert_eq!(
            explain_with(&values, &predicted, GroupRule::Sum).cause,
            Cause::Kinematics
        );
        assert_eq!(e.count, 4, "only variables in excess are named");
        assert_eq!(
            e.contributors[0],
            (index_of("jacobian_x_front1") as u16, 9.0)
        );
        // Unpredicted variables never count.
        let mut only = predicted.clone();
        only[index_of("motor_position_rear2")] = false;
        only[index_of("innovation_rear2")] = false;
        assert_eq!(explain(&values, &only).cause, Cause::Kinematics);
        // Nothing in excess: nothing named.
        let calm = explain(&vec![-0.5; STATE_LEN], &predicted);
        assert_eq!((calm.cause, calm.count), (Cause::Unexplained, 0));
    }
}
