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
    /// The controller (re)started: it holds the pose it measured in its first hardware sample
    /// and commands no motion until an operator acknowledges. A controller that starts, for the
    /// first time or after a crash or a watchdog kill, never moves first: it cannot know what
    /// the robot was doing, and the needle may be in tissue.
    Restarted,
    /// The robot's drives switched themselves off (their standstill check after a change of
    /// controller tripped): nothing the controller commands reaches the motors.
    DrivesTripped,
    /// This controller did not run for longer than the drives' command watchdog (a stop, an
    /// overloaded host): the amplifiers switched off and the brakes on while its references
    /// ran on, so its plan no longer matches the robot.
    Stalled {
        /// How long it did not answer, ms.
        ms: u64,
    },
}

impl HaltReason {
    /// Code published in status replies: 1 alarm, 2 dead-man, 3 foreign hardware samples, 4 an
    /// operator's stop, 5 the controller (re)started, 6 the drives tripped themselves off, 7 the controller stalled past the drives' watchdog.
    pub fn code(&self) -> u32 {
        match self {
            HaltReason::Alarm { .. } => 1,
            HaltReason::DeadMan => 2,
            HaltReason::ForeignHardware => 3,
            HaltReason::Operator => 4,
            HaltReason::Restarted => 5,
            HaltReason::DrivesTripped => 6,
            HaltReason::Stalled { .. } => 7,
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
            HaltReason::DrivesTripped => write!(
                f,
                "the drives tripped off (a motor moved while a new controller settled in): restart the controller"
            ),
            HaltReason::Stalled { ms } => write!(
                f,
                "the controller did not run for {ms} ms (past the drives' watchdog): holding the measured pose"
            ),
            HaltReason::Restarted => write!(
                f,
                "restarted: holding the measured pose until acknowledged (ack --abort: hold; --retract: pull out)"
            ),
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
        "alarm #{0} is still raised: the cause is still there; wait for the monitor to clear it, or `ack --abort`"
    )]
    AlarmRaised(u64),
    /// More alarms were raised than the delegator remembers; not all were cleared.
    #[error(
        "alarms the monitor raised are not all cleared: `controller ack --abort`, or accept a new monitor"
    )]
    AlarmsRaised,
    /// Alarms the replaced monitor raised still count: the new monitor has not yet vouched long
    /// enough with no alarm of its own.
    #[error(
        "the replaced monitor's alarms still count until the new one vouches {} s with no alarm of its own; or `ack --abort`",
        crate::raised::INHERITED_CLEAR_S
    )]
    InheritedAlarms,
    /// A controller that has just started has not yet read the robot's pose: it cannot say what
    /// it would hold.
    #[error(
        "the controller has not yet measured the robot's pose (no hardware sample or no valid encoder pose): nothing to hold yet"
    )]
    PoseUnknown,
    /// The robot's drives tripped themselves off: they take commands again only from the next
    /// controller (a restart of this one).
    #[error(
        "the drives tripped themselves off; they take commands only from a restarted controller: `ack --abort`, then restart it"
    )]
    DrivesOff,
    /// A retract after a restart needs the needle in tissue; it is not.
    #[error(
        "the needle is not in the tissue: there is nothing to retract; `controller ack --abort` holds the pose"
    )]
    NotInTissue,
}
