//! What goes in and out of the controller each tick (hardware readings, alarms, the voltages
//! commanded), the delegator's snapshot for operators, and why a controller cannot be built.

use sabir_protocol::{AlarmKind, MotionKind, Severity};
use sabir_robot::kinematics::{Joints, Pose};

use crate::delegator::DelegatorState;
use crate::pole_placement::PlacementError;

/// One tick of hardware readings, as the robot proxy delivers them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HardwareInput {
    /// The tick they were measured at.
    pub tick: u64,
    /// Encoder readings, rad.
    pub position: Joints,
    /// Joint speeds, rad/s.
    pub speed: Joints,
    /// Motor torques, N·m.
    pub torque: Joints,
}

/// An alarm as the delegator sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmInput {
    /// Its id.
    pub alarm_id: u64,
    /// Its kind.
    pub kind: AlarmKind,
    /// Its severity.
    pub severity: Severity,
    /// The tick of its publication.
    pub tick: u64,
}

/// What the controller commands for the next period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// Amplifier voltages.
    pub voltage: Joints,
    /// Whether the drives are enabled.
    pub enable: bool,
}

/// A snapshot of the delegator for operators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// What it is doing.
    pub state: DelegatorState,
    /// The current task's id (0 if none).
    pub task_id: u64,
    /// The current motion (None if none).
    pub phase: Option<MotionKind>,
    /// Index of the current motion in its task.
    pub step_index: usize,
    /// Number of motions in the task.
    pub step_count: usize,
    /// Progress of the current motion, 0 to 1.
    pub progress: f64,
    /// Tasks completed since start.
    pub completed_tasks: u64,
    /// The reference pose now.
    pub reference: Pose,
    /// Fault injection: allowed or not, and the fault pending.
    pub fault: InjectedFault,
}

/// Fault injection as operators see it (`controller status`, the console).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InjectedFault {
    /// The rig's configuration does not allow it.
    Off,
    /// Allowed; none pending.
    Ready,
    /// A sweep is scheduled from this tick (it may be under way).
    Scheduled {
        /// Its first tick.
        onset_tick: u64,
    },
    /// A sweep is armed for the next motion of this kind.
    Armed {
        /// The kind of motion it waits for.
        kind: MotionKind,
    },
}

/// Why the controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The joint loops could not be designed.
    #[error("joint-loop design failed: {0}")]
    Design(#[from] PlacementError),
    /// The home pose is not valid.
    #[error("the home pose is not valid: {0}")]
    Home(#[from] sabir_robot::kinematics::KinematicsError),
}
