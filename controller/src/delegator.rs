//! The task delegator's state: what it is doing, why it halted, and what an operator may decide.

use sabir_protocol::{AlarmKind, Severity};

/// Why motion halted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HaltReason {
    /// An alarm at or above the configured severity.
    Alarm {
        /// The alarm's id.
        alarm_id: u64,
        /// Its kind.
        kind: AlarmKind,
        /// Its severity.
        severity: Severity,
        /// The tick of the alarm publication.
        alarm_tick: u64,
    },
    /// The monitor's heartbeat went missing (dead-man).
    DeadMan,
    /// Hardware samples arrived from a publisher that is not the robot the controller started
    /// with (an impostor, or a restarted plant: restart the controller for a new robot).
    ForeignHardware,
    /// An operator asked for a stop (`controller stop`).
    Operator,
}

impl HaltReason {
    /// Code published in status replies: 1 alarm, 2 dead-man, 3 foreign hardware samples, 4 an
    /// operator's stop.
    pub fn code(&self) -> u32 {
        match self {
            HaltReason::Alarm { .. } => 1,
            HaltReason::DeadMan => 2,
            HaltReason::ForeignHardware => 3,
            HaltReason::Operator => 4,
        }
    }
}

impl std::fmt::Display for HaltReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            HaltReason::Alarm {
                alarm_id,
                kind,
                severity,
                alarm_tick,
            } => write!(
                f,
                "{severity:?} {kind:?} alarm #{alarm_id} at tick {alarm_tick}"
            ),
            HaltReason::DeadMan => write!(f, "the monitor's heartbeat is missing (dead-man)"),
            HaltReason::ForeignHardware => write!(
                f,
                "hardware samples from a publisher that is not the robot this controller started with"
            ),
            HaltReason::Operator => write!(f, "an operator's stop"),
        }
    }
}

/// What the delegator is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DelegatorState {
    /// No task; holding position.
    Idle,
    /// Executing a task.
    Running,
    /// Halted and latched until an operator acknowledges.
    Halted {
        /// Why.
        reason: HaltReason,
        /// Tick of the halt.
        tick: u64,
    },
}

impl DelegatorState {
    /// Code published in status replies: 0 idle, 1 running, 2 halted.
    pub fn code(&self) -> u32 {
        match self {
            DelegatorState::Idle => 0,
            DelegatorState::Running => 1,
            DelegatorState::Halted { .. } => 2,
        }
    }
}

/// An operator's decision after a halt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Continue the task from where it stopped.
    Resume,
    /// Pull the needle out along its axis to the ready point, then stop.
    Retract,
    /// Drop the task and hold position.
    Abort,
}

/// Why an acknowledgement was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AckRefusal {
    /// Nothing is halted.
    #[error("nothing to acknowledge: motion is not halted")]
    NotHalted,
    /// Resume or retract needs a task with something left to do.
    #[error(
        "there is no task to resume or retract from: clear the halt with `controller ack --abort`"
    )]
    NothingToDo,
    /// The dead-man still holds.
    #[error(
        "no heartbeat from the monitor, or it is not armed (stale input, overload, unknown data): motion is not allowed"
    )]
    NoMonitor,
    /// The alarm that halted motion (or another at the halt severity) is still raised.
    #[error(
        "alarm #{0} is still raised: the cause is still there; wait for the monitor to clear it, or `controller ack --abort`"
    )]
    AlarmRaised(u64),
    /// More alarms were raised than the delegator remembers; not all were cleared.
    #[error(
        "alarms the monitor raised are not all cleared: `controller ack --abort`, or accept a new monitor"
    )]
    AlarmsRaised,
}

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
