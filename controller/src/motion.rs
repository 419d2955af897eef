//! The motion layer: the active reference motion and the 100 Hz Cartesian loop that turns it into
//! ramped joint references for the 2 kHz joint loops.
//!
//! Every `outer-period-ticks` ticks the outer loop reads the tip pose from forward kinematics of
//! the encoders, takes the reference one outer period ahead, adds `outer-gain` times the current
//! Cartesian error, and solves inverse kinematics for the joint targets; the inner references are
//! ramped linearly from the previous targets to these over the next period. When inverse
//! kinematics fails (a target the delegator should never have let through) the loop falls back to
//! a resolved-rate step `Δq = J⁻¹ Δx`, which is what a controller without a workspace check does
//! near and beyond the edge of its workspace.

use nalgebra::{Matrix5, SVector};
use sabir_protocol::trajectory::LineMotion;
use sabir_protocol::{MotionKind, POSE_DIM};
use sabir_robot::kinematics::{JOINTS, Joints, Kinematics, NeedleState, Pose};

/// A basic motion being executed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveMotion {
    /// Which basic motion.
    pub kind: MotionKind,
    /// The line it follows.
    pub line: LineMotion,
    /// Tick at which it started.
    pub start_tick: u64,
    /// Least duration (holds), s.
    pub min_duration: f64,
}

impl ActiveMotion {
    /// Time since the start at `tick`, s.
    pub fn elapsed(&self, tick: u64, period_s: f64) -> f64 {
        tick.saturating_sub(self.start_tick) as f64 * period_s
    }

    /// Progress from 0 to 1 at `tick`: along the line, or through the hold time for holds.
    pub fn progress(&self, tick: u64, period_s: f64) -> f64 {
        let t = self.elapsed(tick, period_s);
        if self.min_duration > self.line.duration() {
            (t / self.min_duration).min(1.0)
        } else {
            self.line.progress(t)
        }
    }

    /// Whether it is over at `tick`.
    pub fn finished(&self, tick: u64, period_s: f64) -> bool {
        self.elapsed(tick, period_s) >= self.line.duration().max(self.min_duration)
    }
}

/// The outer loop's results of its last update (published as software state).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OuterLoopState {
    /// Task Jacobian at the measured joints.
    pub jacobian: Matrix5<f64>,
    /// Its condition number.
    pub condition: f64,
    /// Reference minus measured pose.
    pub cartesian_error: Pose,
    /// The corrected Cartesian command.
    pub cartesian_command: Pose,
    /// Whether inverse kinematics failed.
    pub ik_failed: bool,
}

/// The Cartesian loop and the joint-reference ramp.
#[derive(Debug, Clone, PartialEq)]
pub struct OuterLoop {
    period_ticks: u64,
    gain: f64,
    /// Targets at the start of the current ramp.
    from: Joints,
    /// Targets at its end.
    to: Joints,
    /// Tick at which the current ramp started.
    ramp_start: u64,
    /// Results of the last update.
    pub state: OuterLoopState,
}

impl OuterLoop {
    /// A loop holding the joints at `q`.
    pub fn new(q: Joints, period_ticks: usize, gain: f64) -> Self {
        Self {
            period_ticks: period_ticks as u64,
            gain,
            from: q,
            to: q,
            ramp_start: 0,
            state: OuterLoopState::default(),
        }
    }

    /// Whether the outer loop updates at `tick`.
    pub fn due(&self, tick: u64) -> bool {
        tick.is_multiple_of(self.period_ticks)
    }

    /// The tick within the outer cycle.
    pub fn phase(&self, tick: u64) -> u64 {
        tick % self.period_ticks
    }

    /// Ticks per outer period.
    pub fn period_ticks(&self) -> u64 {
        self.period_ticks
    }

    /// The joint targets the current ramp ends at.
    pub fn target(&self) -> Joints {
        self.to
    }

    /// Holds the joints at `q` from `tick` on, whatever the references were (the measured joints
    /// of a controller that starts on a robot away from home).
    pub fn hold_at(&mut self, q: Joints, tick: u64) {
        self.from = q;
        self.to = q;
        self.ramp_start = tick;
    }

    /// Freezes the joint references where they are now (a halt).
    pub fn freeze(&mut self, tick: u64) {
        let (q, _) = self.reference(tick);
        self.from = q;
        self.to = q;
        self.ramp_start = tick;
    }

    /// One outer update at `tick`: `measured` is the needle from the encoders (if forward
    /// kinematics succeeded), `now` and `ahead` the reference poses at this tick and one outer
    /// period later.
    pub fn update(
        &mut self,
        tick: u64,
        kinematics: &Kinematics,
        measured_q: &Joints,
        measured: Option<&NeedleState>,
        now: &Pose,
        ahead: &Pose,
    ) {
        let (q_now, _) = self.reference(tick);
        let mut error = [0.0; POSE_DIM];
        if let Some(n) = measured {
            let pose = n.pose();
            for i in 0..POSE_DIM {
                error[i] = now[i] - pose[i];
            }
            if let Ok(j) = kinematics.pose_jacobian(measured_q, n) {
                self.state.jacobian = j;
                let sv = j.singular_values();
                self.state.condition = sv.max() / sv.min().max(1e-300);
            }
        }
        let command: Pose = std::array::from_fn(|i| ahead[i] + self.gain * error[i]);
        let target = match kinematics.inverse(&command) {
            Ok(q) => {
                self.state.ik_failed = false;
                q
            }
            Err(_) => {
                self.state.ik_failed = true;
                self.resolved_rate_step(kinematics, &command)
            }
        };
        self.state.cartesian_error = error;
        self.state.cartesian_command = command;
        self.from = q_now;
        self.to = target;
        self.ramp_start = tick;
    }

    fn resolved_rate_step(&self, kinematics: &Kinematics, command: &Pose) -> Joints {
        let Ok(needle) = kinematics.forward(&self.to) else {
            return self.to;
        };
        let Ok(j) = kinematics.pose_jacobian(&self.to, &needle) else {
            return self.to;
        };
        let Some(j_inv) = j.try_inverse() else {
            return self.to;
        };
        let pose = needle.pose();
        let dx = SVector::<f64, POSE_DIM>::from_fn(|i, _| command[i] - pose[i]);
        let dq = j_inv * dx;
        std::array::from_fn(|k| self.to[k] + dq[k])
    }

    /// The ramped joint reference at `tick` and its rate (rad, rad/s per tick period).
    pub fn reference(&self, tick: u64) -> (Joints, Joints) {
        let f = ((tick.saturating_sub(self.ramp_start)) as f64 / self.period_ticks as f64).min(1.0);
        let q = std::array::from_fn(|k| self.from[k] + f * (self.to[k] - self.from[k]));
        let rate = if f < 1.0 {
            std::array::from_fn(|k| (self.to[k] - self.from[k]) / self.period_ticks as f64)
        } else {
            [0.0; JOINTS]
        };
        (q, rate)
    }
}
