//! What part of the robot a detection points at: one of the five motors, or a subsystem. Every
//! state variable belongs to exactly one [`Cause`] ([`cause_of`]), and a detection alarm names
//! the cause whose variables carry the most excess NLL over the smoothing window
//! ([`crate::Alarm::cause`]).
//!
//! A variable belongs to motor `j` when it is that motor's drive, sensor or joint-loop state:
//! its encoder, speed, torque, commanded voltage, integrator, observer states and innovation,
//! and its position and speed errors. The joint targets and references come from the Cartesian
//! loop's inverse kinematics over all joints, so they belong to [`Cause::Kinematics`] with the
//! Jacobian, its condition, the IK flag and the tip pose from forward kinematics.

use std::sync::OnceLock;

use crate::NUM_JOINTS;
pub use crate::schema::JOINT_NAMES;
use crate::schema::state_schema;

/// What a detection points at; stored as `u32` in [`crate::Alarm::cause`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Cause {
    /// Nothing named: not a detection, or no variable in excess.
    Unexplained = 0,
    /// Motor `front1`: its drive, encoder and joint loop.
    MotorFront1 = 1,
    /// Motor `front2`.
    MotorFront2 = 2,
    /// Motor `rear1`.
    MotorRear1 = 3,
    /// Motor `rear2`.
    MotorRear2 = 4,
    /// Motor `tilt`.
    MotorTilt = 5,
    /// Kinematics: Jacobian and its condition, inverse kinematics (joint targets and
    /// references, its failure flag), the tip pose from the encoders.
    Kinematics = 6,
    /// The Cartesian loop: its error and corrected command.
    CartesianLoop = 7,
    /// Needle and tissue: estimated forces and torques, depths.
    NeedleTissue = 8,
    /// The task and its trajectory: task parameters, action, phase, progress, reference speed,
    /// motion time, outer-loop phase.
    Plan = 9,
    /// The drives together: how many joint loops saturated.
    Drives = 10,
}

impl Cause {
    /// Every cause, in raw-value order.
    pub const ALL: [Cause; 11] = [
        Cause::Unexplained,
        Cause::MotorFront1,
        Cause::MotorFront2,
        Cause::MotorRear1,
        Cause::MotorRear2,
        Cause::MotorTilt,
        Cause::Kinematics,
        Cause::CartesianLoop,
        Cause::NeedleTissue,
        Cause::Plan,
        Cause::Drives,
    ];

    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        Self::ALL.get(raw as usize).copied()
    }

    /// The cause of motor `joint` (0..5), `None` beyond.
    pub fn motor(joint: usize) -> Option<Self> {
        (joint < NUM_JOINTS).then(|| Self::ALL[1 + joint])
    }

    /// The motor this cause is, if it is one.
    pub fn joint(self) -> Option<usize> {
        let raw = self as usize;
        (1..=NUM_JOINTS).contains(&raw).then(|| raw - 1)
    }

    /// In an operator's words: `motor rear2`, `kinematics`, ...
    pub fn describe(self) -> String {
        match self.joint() {
            Some(j) => format!("motor {}", JOINT_NAMES[j]),
            None => match self {
                Cause::Kinematics => "kinematics".into(),
                Cause::CartesianLoop => "Cartesian loop".into(),
                Cause::NeedleTissue => "needle and tissue".into(),
                Cause::Plan => "task and trajectory".into(),
                Cause::Drives => "drives".into(),
                _ => "unexplained".into(),
            },
        }
    }
}

/// The cause variable `index` of the state vector belongs to ([`Cause::Unexplained`] outside it).
pub fn cause_of(index: usize) -> Cause {
    static TABLE: OnceLock<Vec<Cause>> = OnceLock::new();
    TABLE
        .get_or_init(|| {
            state_schema()
                .iter()
                .map(|v| cause_of_name(&v.name))
                .collect()
        })
        .get(index)
        .copied()
        .unwrap_or(Cause::Unexplained)
}

fn cause_of_name(name: &str) -> Cause {
    const MOTOR_PREFIXES: [&str; 12] = [
        "motor_position_",
        "motor_speed_",
        "motor_torque_",
        "voltage_",
        "integrator_",
        "observed_current_",
        "observed_motor_speed_",
        "observed_joint_angle_",
        "observed_joint_speed_",
        "innovation_",
        "position_error_",
        "speed_error_",
    ];
    let starts = |prefixes: &[&str]| prefixes.iter().any(|p| name.starts_with(p));
    if starts(&MOTOR_PREFIXES) {
        return JOINT_NAMES
            .iter()
            .position(|j| name.ends_with(&format!("_{j}")))
            .and_then(Cause::motor)
            .unwrap_or(Cause::Unexplained);
    }
    if starts(&[
        "jacobian_",
        "joint_target_",
        "joint_reference_",
        "ik_failed",
        "tip_",
    ]) {
        return Cause::Kinematics;
    }
    if starts(&["cartesian_error_", "cartesian_command_"]) {
        return Cause::CartesianLoop;
    }
    if starts(&["depth_", "force_", "torque_"]) {
        return Cause::NeedleTissue;
    }
    if name == "saturated_joints" {
        return Cause::Drives;
    }
    Cause::Plan
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::STATE_LEN;

    fn index_of(name: &str) -> usize {
        state_schema().iter().position(|v| v.name == name).unwrap()
    }

    #[test]
    fn each_motors_drive_and_loop_variables_are_its_own() {
        for (j, joint) in JOINT_NAMES.iter().enumerate() {
            let motor = Cause::motor(j).unwrap();
            assert_eq!(motor.joint(), Some(j));
            let own = (0..STATE_LEN).filter(|&i| cause_of(i) == motor).count();
            // 3 hardware readings, 7 joint-loop states, 2 tracking errors.
            assert_eq!(own, 12, "{joint}");
            assert_eq!(cause_of(index_of(&format!("voltage_{joint}"))), motor);
            assert_eq!(
                cause_of(index_of(&format!("joint_target_{joint}"))),
                Cause::Kinematics
            );
            assert_eq!(
                cause_of(index_of(&format!("jacobian_x_{joint}"))),
                Cause::Kinematics
            );
        }
    }

    #[test]
    fn every_variable_has_a_named_cause_and_raw_values_round_trip() {
        assert!((0..STATE_LEN).all(|i| cause_of(i) != Cause::Unexplained));
        assert_eq!(cause_of(index_of("force_x")), Cause::NeedleTissue);
        assert_eq!(cause_of(index_of("depth_from_force")), Cause::NeedleTissue);
        assert_eq!(
            cause_of(index_of("cartesian_error_y")),
            Cause::CartesianLoop
        );
        assert_eq!(cause_of(index_of("phase")), Cause::Plan);
        assert_eq!(cause_of(index_of("reference_x")), Cause::Plan);
        assert_eq!(cause_of(index_of("saturated_joints")), Cause::Drives);
        assert_eq!(cause_of(STATE_LEN), Cause::Unexplained);
        for c in Cause::ALL {
            assert_eq!(Cause::from_raw(c as u32), Some(c));
        }
        assert_eq!(Cause::from_raw(99), None);
        assert_eq!(Cause::MotorRear2.describe(), "motor rear2");
    }
}
