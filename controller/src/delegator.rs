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
