//! The paper's sweep event as a fault the controller's motion layer can be given: the
//! displacement it adds to the reference ([`SweepFault`]), and an operator's request for one
//! ([`SweepRequest`]), placed at a tick or armed for the next basic motion of a kind, so a fault
//! campaign can put it in a phase whatever the request's latency.

use sabir_protocol::MotionKind;

/// How a sweep fault's displacement evolves over its window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SweepProfile {
    /// A half-sine bump: out and back within the window (a corrupted approach waypoint).
    Bump,
    /// A linear drift from zero to the full displacement over the window, then held (a drift
    /// term in the Cartesian loop): the tip strays steadily from the planned path.
    Drift,
}

/// A fault injected into the controller's motion layer: the paper's sweep event. During the
/// window the reference the Cartesian loop follows is displaced towards the tissue along the
/// needle axis and sideways, so the tip strays from the planned path and grazes the surface away
/// from the planned entry point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepFault {
    /// First tick of the perturbation.
    pub onset_tick: u64,
    /// Its length in ticks (for a drift: the ramp to the full displacement).
    pub duration_ticks: u64,
    /// Peak displacement along the needle axis, mm.
    pub overshoot_mm: f64,
    /// Peak sideways displacement, mm (in the horizontal plane, perpendicular to the axis's yaw,
    /// rotated by `lateral_angle` about the axis).
    pub lateral_mm: f64,
    /// Direction of the sideways displacement about the needle axis, rad (0: horizontal).
    pub lateral_angle: f64,
    /// Bump or drift.
    pub profile: SweepProfile,
}

impl SweepFault {
    /// The default bump sweep starting at `onset_tick`: 0.6 s, 8 mm along the axis, 3 mm
    /// sideways, out and back.
    pub fn at(onset_tick: u64) -> Self {
        Self {
            onset_tick,
            duration_ticks: 1200,
            overshoot_mm: 8.0,
            lateral_mm: 3.0,
            lateral_angle: 0.0,
            profile: SweepProfile::Bump,
        }
    }

    /// The largest displacement along the needle axis a sweep may have, mm.
    pub const MAX_OVERSHOOT_MM: f64 = 20.0;
    /// The largest sideways displacement a sweep may have, mm.
    pub const MAX_LATERAL_MM: f64 = 10.0;
    /// The longest window a sweep may have, ticks (10 s at 2 kHz).
    pub const MAX_DURATION_TICKS: u64 = 20_000;

    /// Checks the fault's sizes against their bounds.
    pub fn check_bounds(&self) -> Result<(), SweepRequestError> {
        for (what, value, max) in [
            ("overshoot (mm)", self.overshoot_mm, Self::MAX_OVERSHOOT_MM),
            (
                "lateral displacement (mm)",
                self.lateral_mm,
                Self::MAX_LATERAL_MM,
            ),
            (
                "duration (ticks)",
                self.duration_ticks as f64,
                Self::MAX_DURATION_TICKS as f64,
            ),
        ] {
            if value > max {
                return Err(SweepRequestError::TooLarge { what, value, max });
            }
        }
        Ok(())
    }

    /// Growth past the graze: a drift aimed at a graze ramps on to this times its displacement
    /// at the graze, and holds.
    pub const DRIFT_RAMP: f64 = 1.25;

    /// A drift starting at `onset_tick` that reaches `axial_mm` along the needle axis and
    /// `lateral_mm` sideways (turned `lateral_angle` about the axis) at `graze_tick`, then ramps
    /// on to [`Self::DRIFT_RAMP`] times that and holds: the paper's stray before a graze, as the
    /// lab stages it and `controller inject-sweep --drift` injects it.
    pub fn drift_to_graze(
        onset_tick: u64,
        graze_tick: u64,
        axial_mm: f64,
        lateral_mm: f64,
        lateral_angle: f64,
    ) -> Self {
        let lead = graze_tick.saturating_sub(onset_tick).max(1);
        Self {
            onset_tick,
            duration_ticks: (lead as f64 * Self::DRIFT_RAMP).round() as u64,
            overshoot_mm: axial_mm * Self::DRIFT_RAMP,
            lateral_mm: lateral_mm * Self::DRIFT_RAMP,
            lateral_angle,
            profile: SweepProfile::Drift,
        }
    }

    /// The perturbation's shape at `tick`, 0 to 1: 0 before the window; inside it a half-sine
    /// bump (back to 0 after it) or a linear ramp (held at 1 after it).
    pub fn shape(&self, tick: u64) -> f64 {
        if tick < self.onset_tick {
            return 0.0;
        }
        let f = (tick - self.onset_tick) as f64 / self.duration_ticks.max(1) as f64;
        match self.profile {
            SweepProfile::Bump if f >= 1.0 => 0.0,
            SweepProfile::Bump => (std::f64::consts::PI * f).sin(),
            SweepProfile::Drift => f.min(1.0),
        }
    }
}

/// When a requested sweep starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SweepOnset {
    /// At this tick.
    AtTick(u64),
    /// `progress` (0 to 1) of the way through the next basic motion of `kind`, whenever that
    /// motion starts: a fault placed in a phase, however late the request arrived before it.
    IntoMotion {
        /// The kind of motion it waits for.
        kind: MotionKind,
        /// How far through that motion's reference it starts, 0 (its first tick) to below 1.
        progress: f64,
    },
}

/// An operator's request for a sweep fault, before it is placed in time: what
/// `controller inject-sweep` asks for. `None` fields take [`SweepFault::at`]'s defaults, except
/// for a drift without a duration, which is aimed at the graze (see [`SweepRequest::place`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepRequest {
    /// When it starts.
    pub onset: SweepOnset,
    /// Its length in ticks.
    pub duration_ticks: Option<u64>,
    /// Peak displacement along the needle axis, mm.
    pub overshoot_mm: Option<f64>,
    /// Peak sideways displacement, mm.
    pub lateral_mm: Option<f64>,
    /// A drift (ramp and hold) instead of a bump.
    pub drift: bool,
    /// Direction of the sideways displacement about the needle axis, rad.
    pub lateral_angle: f64,
}

/// Why a sweep request cannot be placed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SweepRequestError {
    /// A drift without a duration is aimed at the approach's end, and no approach is running
    /// (or the request is armed for a motion that is not an approach).
    #[error(
        "a drift without --duration-ticks is aimed at the approach's end: inject it during an approach, or arm it with --into approach"
    )]
    DriftOutsideApproach,
    /// The progress into a motion is outside [0, 1).
    #[error("the progress into the motion must be in [0, 1), got {0}")]
    Progress(f64),
    /// A size or angle is not a finite number, or a size is negative.
    #[error("the sweep's {0} must be a finite number (sizes not negative)")]
    NotFinite(&'static str),
    /// A size is past its bound ([`SweepFault::MAX_OVERSHOOT_MM`] and the others).
    #[error("the sweep's {what} {value} is past its bound {max}")]
    TooLarge {
        /// Which size.
        what: &'static str,
        /// The size asked for (or aimed at).
        value: f64,
        /// Its bound.
        max: f64,
    },
    /// The rig's configuration does not allow fault injection.
    #[error(
        "fault injection is off here: enable `[controller.fault-injection] sweep` or `run --fault-allow-sweep`"
    )]
    Disabled,
    /// A sweep placed at a tick needs a task under way: idle or halted, it would move a robot
    /// that has nothing to do.
    #[error("no task under way: a sweep at a tick would move an idle robot; arm it with --into")]
    NoTask,
}

/// The sweep a request placed, as the controller acknowledges it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SweepScheduled {
    /// Scheduled: this fault, from its onset tick.
    At(SweepFault),
    /// Armed: it is placed when the next motion of `kind` starts, `progress` of the way through.
    Armed {
        /// The kind of motion it waits for.
        kind: MotionKind,
        /// How far through that motion it starts.
        progress: f64,
    },
}

impl std::fmt::Display for SweepScheduled {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::At(fault) => write!(
                f,
                "sweep ({:?}) scheduled at tick {}",
                fault.profile, fault.onset_tick
            ),
            Self::Armed { kind, progress } => write!(
                f,
                "sweep armed: it starts {:.0}% into the next {kind:?} motion",
                progress * 100.0
            ),
        }
    }
}

impl SweepRequest {
    /// A bump at `onset` with every default.
    pub fn bump(onset: SweepOnset) -> Self {
        Self {
            onset,
            duration_ticks: None,
            overshoot_mm: None,
            lateral_mm: None,
            drift: false,
            lateral_angle: 0.0,
        }
    }

    /// Checks what can be checked before the request is placed in time.
    pub fn validate(&self) -> Result<(), SweepRequestError> {
        for (name, value) in [
            ("overshoot", self.overshoot_mm),
            ("lateral displacement", self.lateral_mm),
        ] {
            if value.is_some_and(|v| !v.is_finite() || v < 0.0) {
                return Err(SweepRequestError::NotFinite(name));
            }
        }
        if !self.lateral_angle.is_finite() {
            return Err(SweepRequestError::NotFinite("lateral angle"));
        }
        let given = SweepFault {
            duration_ticks: self.duration_ticks.unwrap_or(0),
            overshoot_mm: self.overshoot_mm.unwrap_or(0.0),
            lateral_mm: self.lateral_mm.unwrap_or(0.0),
            ..SweepFault::at(0)
        };
        given.check_bounds()?;
        if let SweepOnset::IntoMotion { kind, progress } = self.onset {
            if !(0.0..1.0).contains(&progress) {
                return Err(SweepRequestError::Progress(progress));
            }
            if self.aims_at_graze() && kind != MotionKind::Approach {
                return Err(SweepRequestError::DriftOutsideApproach);
            }
        }
        Ok(())
    }

    /// A drift without a duration: aimed at the graze at the approach's end.
    fn aims_at_graze(&self) -> bool {
        self.drift && self.duration_ticks.is_none()
    }

    /// The fault starting at `onset_tick`. `motion` is the basic motion in progress and the tick
    /// its reference ends, if one is: a drift without a duration, during an approach, is aimed at
    /// the paper's graze, 0.5 mm past the surface (the approach stops `approach_gap_mm` before
    /// it) and 3 mm sideways by the approach's end, unless the sizes are given.
    pub fn place(
        &self,
        onset_tick: u64,
        motion: Option<(MotionKind, u64)>,
        approach_gap_mm: f64,
    ) -> Result<SweepFault, SweepRequestError> {
        self.validate()?;
        let mut fault = SweepFault::at(onset_tick);
        fault.lateral_angle = self.lateral_angle;
        if self.drift {
            fault.profile = SweepProfile::Drift;
        }
        if self.aims_at_graze() {
            let Some((MotionKind::Approach, end)) = motion else {
                return Err(SweepRequestError::DriftOutsideApproach);
            };
            let aimed =
                SweepFault::drift_to_graze(onset_tick, end, approach_gap_mm + 0.5, 3.0, 0.0);
            fault.duration_ticks = aimed.duration_ticks;
            fault.overshoot_mm = aimed.overshoot_mm;
            fault.lateral_mm = aimed.lateral_mm;
        }
        if let Some(d) = self.duration_ticks {
            fault.duration_ticks = d;
        }
        if let Some(v) = self.overshoot_mm {
            fault.overshoot_mm = v;
        }
        if let Some(v) = self.lateral_mm {
            fault.lateral_mm = v;
        }
        fault.check_bounds()?;
        Ok(fault)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drift_without_duration_is_aimed_at_the_approach_end() {
        let req = SweepRequest {
            drift: true,
            ..SweepRequest::bump(SweepOnset::AtTick(100))
        };
        let f = req
            .place(100, Some((MotionKind::Approach, 1100)), 2.0)
            .unwrap();
        assert_eq!(f.profile, SweepProfile::Drift);
        assert_eq!(f.duration_ticks, 1250);
        assert!((f.overshoot_mm - 2.5 * SweepFault::DRIFT_RAMP).abs() < 1e-12);
        assert_eq!(
            req.place(100, Some((MotionKind::Insert, 1100)), 2.0),
            Err(SweepRequestError::DriftOutsideApproach)
        );
        assert_eq!(
            req.place(100, None, 2.0),
            Err(SweepRequestError::DriftOutsideApproach)
        );
    }

    #[test]
    fn given_sizes_override_the_defaults() {
        let req = SweepRequest {
            duration_ticks: Some(40),
            overshoot_mm: Some(1.0),
            lateral_mm: Some(0.5),
            ..SweepRequest::bump(SweepOnset::AtTick(7))
        };
        let f = req.place(7, None, 2.0).unwrap();
        assert_eq!(
            (f.onset_tick, f.duration_ticks, f.profile),
            (7, 40, SweepProfile::Bump)
        );
        assert_eq!((f.overshoot_mm, f.lateral_mm), (1.0, 0.5));
    }

    #[test]
    fn bad_requests_are_refused_with_what_is_wrong() {
        let into = |progress| SweepOnset::IntoMotion {
            kind: MotionKind::Insert,
            progress,
        };
        assert_eq!(
            SweepRequest::bump(into(1.0)).validate(),
            Err(SweepRequestError::Progress(1.0))
        );
        assert!(SweepRequest::bump(into(f64::NAN)).validate().is_err());
        let drift = SweepRequest {
            drift: true,
            ..SweepRequest::bump(into(0.5))
        };
        assert_eq!(
            drift.validate(),
            Err(SweepRequestError::DriftOutsideApproach)
        );
        let huge = SweepRequest {
            overshoot_mm: Some(SweepFault::MAX_OVERSHOOT_MM + 0.1),
            ..SweepRequest::bump(SweepOnset::AtTick(0))
        };
        assert!(matches!(
            huge.validate(),
            Err(SweepRequestError::TooLarge { what, .. }) if what.starts_with("overshoot")
        ));
        let long = SweepRequest {
            duration_ticks: Some(SweepFault::MAX_DURATION_TICKS + 1),
            ..SweepRequest::bump(SweepOnset::AtTick(0))
        };
        assert!(long.validate().is_err());
        let wide = SweepRequest {
            lateral_mm: Some(SweepFault::MAX_LATERAL_MM),
            ..SweepRequest::bump(SweepOnset::AtTick(0))
        };
        assert_eq!(wide.validate(), Ok(()), "the bound itself is allowed");
        let nan = SweepRequest {
            overshoot_mm: Some(f64::NAN),
            ..SweepRequest::bump(SweepOnset::AtTick(0))
        };
        assert_eq!(
            nan.validate(),
            Err(SweepRequestError::NotFinite("overshoot"))
        );
    }

    #[test]
    fn every_refusal_fits_in_a_control_reply() {
        let all = [
            SweepRequestError::DriftOutsideApproach,
            SweepRequestError::Progress(-123.456),
            SweepRequestError::NotFinite("lateral displacement"),
            SweepRequestError::TooLarge {
                what: "lateral displacement (mm)",
                value: 123_456.789,
                max: SweepFault::MAX_LATERAL_MM,
            },
            SweepRequestError::Disabled,
            SweepRequestError::NoTask,
        ];
        for e in all {
            let text = e.to_string();
            assert!(
                text.len() <= sabir_protocol::CONTROL_MESSAGE_LEN,
                "{} bytes: {text}",
                text.len()
            );
        }
    }
}
