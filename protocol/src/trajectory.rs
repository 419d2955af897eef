//! Reference trajectories: straight lines between needle poses with a trapezoidal speed profile
//! (constant cruise speed, acceleration and deceleration limited). The controller plans with it,
//! and any subscriber of a [`crate::PlannedMotion`] evaluates the same reference with it.

use crate::{POSE_DIM, PlannedMotion};

/// A trapezoidal (or, for short distances, triangular) speed profile over a distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trapezoid {
    /// Distance covered, ≥ 0.
    pub distance: f64,
    /// Peak speed reached (the cruise speed, or less for a triangular profile).
    pub peak_speed: f64,
    /// Acceleration limit.
    pub accel: f64,
    /// Time spent accelerating (and decelerating).
    pub accel_time: f64,
    /// Total duration.
    pub duration: f64,
}

impl Trapezoid {
    /// The fastest profile over `distance` with cruise speed `max_speed` and acceleration limit
    /// `max_accel` (both > 0).
    pub fn new(distance: f64, max_speed: f64, max_accel: f64) -> Self {
        let distance = distance.abs();
        if distance == 0.0 {
            return Self {
                distance,
                peak_speed: 0.0,
                accel: max_accel,
                accel_time: 0.0,
                duration: 0.0,
            };
        }
        if distance >= max_speed * max_speed / max_accel {
            let accel_time = max_speed / max_accel;
            Self {
                distance,
                peak_speed: max_speed,
                accel: max_accel,
                accel_time,
                duration: distance / max_speed + accel_time,
            }
        } else {
            let peak = (max_accel * distance).sqrt();
            let accel_time = peak / max_accel;
            Self {
                distance,
                peak_speed: peak,
                accel: max_accel,
                accel_time,
                duration: 2.0 * accel_time,
            }
        }
    }

    /// Distance covered at time `t` (clamped to `[0, duration]`).
    pub fn position(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.duration);
        let (ta, a, v) = (self.accel_time, self.accel, self.peak_speed);
        if t <= ta {
            0.5 * a * t * t
        } else if t <= self.duration - ta {
            0.5 * a * ta * ta + v * (t - ta)
        } else {
            let r = self.duration - t;
            self.distance - 0.5 * a * r * r
        }
    }

    /// Speed at time `t` (0 outside the profile).
    pub fn speed(&self, t: f64) -> f64 {
        if t <= 0.0 || t >= self.duration {
            return 0.0;
        }
        let (ta, a) = (self.accel_time, self.accel);
        if t <= ta {
            a * t
        } else if t <= self.duration - ta {
            self.peak_speed
        } else {
            a * (self.duration - t)
        }
    }
}

/// A straight-line motion between two poses. The tip moves along the line with a trapezoid built
/// from the tip limits; the axis angles move by the same fraction of their change (so orientation
/// is constant when start and end share it). When the angles need longer than the tip at their
/// own rate limit, the profile is stretched to the angular duration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineMotion {
    /// Pose at the start.
    pub start: [f64; POSE_DIM],
    /// Pose at the end.
    pub end: [f64; POSE_DIM],
    /// The profile of the normalized progress `s/distance`, over `profile.distance`.
    pub profile: Trapezoid,
}

impl LineMotion {
    /// Plans a motion with tip limits `max_speed`, `max_accel` (mm/s, mm/s²) and an angular rate
    /// limit `max_angular_speed` (rad/s; the angular acceleration limit is ten times that per s).
    pub fn new(
        start: [f64; POSE_DIM],
        end: [f64; POSE_DIM],
        max_speed: f64,
        max_accel: f64,
        max_angular_speed: f64,
    ) -> Self {
        let tip = ((0..3).map(|i| (end[i] - start[i]).powi(2)).sum::<f64>()).sqrt();
        let angle = (end[3] - start[3]).abs().max((end[4] - start[4]).abs());
        let linear = Trapezoid::new(tip, max_speed, max_accel);
        let angular = Trapezoid::new(angle, max_angular_speed, 10.0 * max_angular_speed);
        let profile = if angular.duration > linear.duration {
            // Progress as a fraction, timed by the angular profile.
            let mut p = angular;
            let scale = 1.0 / angle;
            p.distance = 1.0;
            p.peak_speed *= scale;
            p.accel *= scale;
            p
        } else if tip > 0.0 {
            let mut p = linear;
            let scale = 1.0 / tip;
            p.distance = 1.0;
            p.peak_speed *= scale;
            p.accel *= scale;
            p
        } else {
            Trapezoid::new(0.0, 1.0, 1.0)
        };
        Self {
            start,
            end,
            profile,
        }
    }

    /// The motion a [`PlannedMotion`] describes.
    pub fn from_plan(plan: &PlannedMotion) -> Self {
        Self::new(
            plan.start_pose,
            plan.end_pose,
            plan.max_speed,
            plan.max_accel,
            plan.max_angular_speed,
        )
    }

    /// Duration in seconds.
    pub fn duration(&self) -> f64 {
        self.profile.duration
    }

    /// Progress in `[0, 1]` at time `t` after the start.
    pub fn progress(&self, t: f64) -> f64 {
        if self.profile.distance == 0.0 {
            1.0
        } else {
            self.profile.position(t)
        }
    }

    /// The reference pose at time `t` after the start (the end pose after the end).
    pub fn pose_at(&self, t: f64) -> [f64; POSE_DIM] {
        let f = self.progress(t);
        std::array::from_fn(|i| self.start[i] + f * (self.end[i] - self.start[i]))
    }

    /// The reference tip speed (mm/s) at time `t`.
    pub fn tip_speed(&self, t: f64) -> f64 {
        let tip = ((0..3)
            .map(|i| (self.end[i] - self.start[i]).powi(2))
            .sum::<f64>())
        .sqrt();
        self.profile.speed(t) * tip
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_respects_its_limits_and_hits_its_endpoints() {
        for (d, v, a) in [(10.0, 5.0, 50.0), (0.2, 5.0, 50.0), (30.0, 20.0, 100.0)] {
            let p = Trapezoid::new(d, v, a);
            assert_eq!(p.position(0.0), 0.0);
            assert!((p.position(p.duration) - d).abs() < 1e-12);
            let dt = 1e-4;
            let mut t = 0.0;
            let mut prev_speed = 0.0;
            while t < p.duration {
                let s = p.speed(t);
                assert!(s <= v + 1e-12, "speed {s}");
                assert!((s - prev_speed).abs() <= a * dt + 1e-9, "accel");
                // Speed is the derivative of position.
                let fd = (p.position(t + 1e-7) - p.position(t)) / 1e-7;
                assert!((fd - s).abs() < 1e-3 * (1.0 + s), "{fd} vs {s}");
                prev_speed = s;
                t += dt;
            }
        }
        let short = Trapezoid::new(0.2, 5.0, 50.0);
        assert!(short.peak_speed < 5.0, "a short move is triangular");
    }

    #[test]
    fn line_motion_interpolates_and_stretches_for_rotation() {
        let m = LineMotion::new([0.0; 5], [10.0, 0.0, 0.0, 0.0, 0.0], 5.0, 50.0, 0.2);
        assert!((m.duration() - (2.0 + 0.1)).abs() < 1e-12);
        assert_eq!(m.pose_at(m.duration()), [10.0, 0.0, 0.0, 0.0, 0.0]);
        assert!((m.tip_speed(1.0) - 5.0).abs() < 1e-9);
        let r = LineMotion::new([0.0; 5], [0.0, 0.0, 0.0, 0.1, 0.0], 5.0, 50.0, 0.2);
        assert!(r.duration() > 0.5, "rotation at 0.2 rad/s takes over 0.5 s");
        assert!((r.pose_at(r.duration())[3] - 0.1).abs() < 1e-12);
        let still = LineMotion::new([1.0; 5], [1.0; 5], 5.0, 50.0, 0.2);
        assert_eq!(still.duration(), 0.0);
        assert_eq!(still.pose_at(0.3), [1.0; 5]);
    }
}
