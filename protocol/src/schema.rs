//! The SABiR state vector (the paper's Table 1, 153 variables): one table of names, groups, units
//! and docs shared by the whole workspace. Index 0..15 are the [`crate::HardwareSample`]'s values
//! in its field order (joint positions 0..5, joint speeds 5..10, motor torques 10..15), the rest
//! the [`crate::SoftwareSample`]'s `values` in their order: one ordering everywhere, the one
//! [`state_vector`] builds and `protocol.json` lists.
//!
//! The constants `SW_*` give offsets into [`crate::SoftwareSample::values`].

use std::sync::OnceLock;

use crate::SOFTWARE_SAMPLE_LEN;

/// The role of a variable in the DBN.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Group {
    /// Constant over a task; predicts, never predicted.
    Parameter,
    /// Set or estimated by the controller software.
    Software,
    /// Measured by the robot's sensors, or computed directly from them.
    Hardware,
}

/// One variable of the state vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Variable {
    /// Unique snake_case name.
    pub name: String,
    /// Parameter, software or hardware.
    pub group: Group,
    /// Unit (`mm`, `rad`, `N`, `1` for dimensionless, ...).
    pub unit: &'static str,
    /// What it is.
    pub doc: String,
}

/// Number of hardware-sample values at the start of the state vector.
pub const HARDWARE_LEN: usize = 15;
/// Number of variables in the state vector.
pub const STATE_LEN: usize = HARDWARE_LEN + SOFTWARE_SAMPLE_LEN;

/// Offset of the task's target pose (x, y, z, axis dx, dy, dz) in the software sample.
pub const SW_REFERENCE_POSE: usize = 0;
/// Offset of the pose where the task started.
pub const SW_START_POSE: usize = 6;
/// Offset of the pose where the task ends.
pub const SW_END_POSE: usize = 12;
/// Offset of the pose where insertion begins (the entry point on the surface).
pub const SW_INSERTION_POSE: usize = 18;
/// Offset of the insert distance from the ready point.
pub const SW_INSERT_DISTANCE: usize = 24;
/// Offset of the high-level action code.
pub const SW_ACTION: usize = 25;
/// Offset of the motion phase code.
pub const SW_PHASE: usize = 26;
/// Offset of the depth estimated from forces.
pub const SW_DEPTH_FORCE: usize = 27;
/// Offset of the depth estimated from the fixed tissue geometry.
pub const SW_DEPTH_GEOMETRY: usize = 28;
/// Offset of the estimated force on the needle (3).
pub const SW_FORCE: usize = 29;
/// Offset of the estimated torque on the needle (3).
pub const SW_TORQUE: usize = 32;
/// Offset of the 87 intermediate results.
pub const SW_INTERMEDIATE: usize = 35;
/// Number of intermediate results.
pub const INTERMEDIATE_LEN: usize = 87;
/// Offset of the tip pose from forward kinematics of the encoders (6).
pub const SW_TIP_POSE: usize = 122;
/// Offset of the joint position errors, reference − encoder (5).
pub const SW_POSITION_ERROR: usize = 128;
/// Offset of the joint speed errors, reference − measured (5).
pub const SW_SPEED_ERROR: usize = 133;

/// Offsets inside the intermediate results (add [`SW_INTERMEDIATE`]).
pub mod intermediate {
    /// Task Jacobian d(x, y, z, yaw, pitch)/dq, row-major (25).
    pub const JACOBIAN: usize = 0;
    /// Cartesian pose error at the last outer-loop update (5).
    pub const CARTESIAN_ERROR: usize = 25;
    /// Corrected Cartesian command of the outer loop (5).
    pub const CARTESIAN_COMMAND: usize = 30;
    /// Joint targets from the outer loop (5).
    pub const JOINT_TARGET: usize = 35;
    /// Ramped joint references given to the inner loops (5).
    pub const JOINT_REFERENCE: usize = 40;
    /// Commanded voltages (5).
    pub const VOLTAGE: usize = 45;
    /// Integrator states of the joint loops (5).
    pub const INTEGRATOR: usize = 50;
    /// Observer: armature currents (5).
    pub const OBSERVED_CURRENT: usize = 55;
    /// Observer: motor speeds, joint side (5).
    pub const OBSERVED_MOTOR_SPEED: usize = 60;
    /// Observer: joint angles (5).
    pub const OBSERVED_JOINT_ANGLE: usize = 65;
    /// Observer: joint speeds (5).
    pub const OBSERVED_JOINT_SPEED: usize = 70;
    /// Observer innovation, encoder − prediction, joint side (5).
    pub const INNOVATION: usize = 75;
    /// Progress of the current motion, 0 to 1.
    pub const PROGRESS: usize = 80;
    /// Reference tip speed.
    pub const REFERENCE_SPEED: usize = 81;
    /// Time since the current motion started.
    pub const MOTION_TIME: usize = 82;
    /// Condition number of the task Jacobian.
    pub const CONDITION: usize = 83;
    /// 1 when the last inverse kinematics failed, else 0.
    pub const IK_FAILED: usize = 84;
    /// Number of joint loops whose voltage saturated.
    pub const SATURATED: usize = 85;
    /// Tick within the 20-tick outer-loop cycle.
    pub const OUTER_PHASE: usize = 86;
}

const POSE6: [&str; 6] = ["x", "y", "z", "dx", "dy", "dz"];
const POSE6_UNITS: [&str; 6] = ["mm", "mm", "mm", "1", "1", "1"];
const POSE5: [&str; 5] = ["x", "y", "z", "yaw", "pitch"];
const POSE5_UNITS: [&str; 5] = ["mm", "mm", "mm", "rad", "rad"];
/// The joints' names, as the state vector's per-joint variables end in them.
pub const JOINT_NAMES: [&str; crate::NUM_JOINTS] = ["front1", "front2", "rear1", "rear2", "tilt"];
const XYZ: [&str; 3] = ["x", "y", "z"];

fn build() -> Vec<Variable> {
    let mut v = Vec::with_capacity(STATE_LEN);
    let mut add = |name: String, group: Group, unit: &'static str, doc: String| {
        v.push(Variable {
            name,
            group,
            unit,
            doc,
        })
    };
    use Group::*;
    for j in JOINT_NAMES {
        add(
            format!("motor_position_{j}"),
            Hardware,
            "rad",
            format!("encoder reading of joint {j}"),
        );
    }
    for j in JOINT_NAMES {
        add(
            format!("motor_speed_{j}"),
            Hardware,
            "rad/s",
            format!("speed of joint {j}"),
        );
    }
    for j in JOINT_NAMES {
        add(
            format!("motor_torque_{j}"),
            Hardware,
            "N*m",
            format!("motor torque of joint {j} from its current"),
        );
    }
    for (prefix, doc) in [
        ("reference", "target pose of the task"),
        ("start", "pose where the task started"),
        ("end", "pose where the task ends"),
        ("insertion", "pose where insertion begins"),
    ] {
        for (c, unit) in POSE6.iter().zip(POSE6_UNITS) {
            add(
                format!("{prefix}_{c}"),
                Parameter,
                unit,
                format!("{doc}: {c}"),
            );
        }
    }
    add(
        "insert_distance".into(),
        Parameter,
        "mm",
        "insert distance from the ready point".into(),
    );
    add(
        "action".into(),
        Software,
        "1",
        "high-level action code (0 idle, 1 insert, 2 move, 3 home)".into(),
    );
    add(
        "phase".into(),
        Software,
        "1",
        "motion phase code (MotionKind, 0 none)".into(),
    );
    add(
        "depth_from_force".into(),
        Software,
        "mm",
        "depth estimated from the estimated forces".into(),
    );
    add(
        "depth_from_geometry".into(),
        Software,
        "mm",
        "depth assuming fixed tissue geometry".into(),
    );
    for c in XYZ {
        add(
            format!("force_{c}"),
            Software,
            "N",
            format!("estimated force on the needle, {c}"),
        );
    }
    for c in XYZ {
        add(
            format!("torque_{c}"),
            Software,
            "N*mm",
            format!("estimated torque on the needle, {c}"),
        );
    }
    for r in POSE5 {
        for j in JOINT_NAMES {
            add(
                format!("jacobian_{r}_{j}"),
                Software,
                "mm/rad",
                format!("task Jacobian d{r}/d{j}"),
            );
        }
    }
    let per_pose = [
        ("cartesian_error", "outer-loop Cartesian error"),
        (
            "cartesian_command",
            "outer-loop corrected Cartesian command",
        ),
    ];
    for (name, doc) in per_pose {
        for (c, unit) in POSE5.iter().zip(POSE5_UNITS) {
            add(format!("{name}_{c}"), Software, unit, format!("{doc}, {c}"));
        }
    }
    let per_joint: [(&str, &'static str, &str); 9] = [
        ("joint_target", "rad", "outer-loop joint target"),
        (
            "joint_reference",
            "rad",
            "ramped joint reference of the inner loop",
        ),
        ("voltage", "V", "commanded voltage"),
        ("integrator", "rad*tick", "joint-loop integrator state"),
        ("observed_current", "A", "observer: armature current"),
        (
            "observed_motor_speed",
            "rad/s",
            "observer: motor speed, joint side",
        ),
        ("observed_joint_angle", "rad", "observer: joint angle"),
        ("observed_joint_speed", "rad/s", "observer: joint speed"),
        ("innovation", "rad", "observer innovation, joint side"),
    ];
    for (name, unit, doc) in per_joint {
        for j in JOINT_NAMES {
            add(
                format!("{name}_{j}"),
                Software,
                unit,
                format!("{doc}, joint {j}"),
            );
        }
    }
    add(
        "progress".into(),
        Software,
        "1",
        "progress of the current motion".into(),
    );
    add(
        "reference_speed".into(),
        Software,
        "mm/s",
        "reference tip speed".into(),
    );
    add(
        "motion_time".into(),
        Software,
        "s",
        "time since the motion started".into(),
    );
    add(
        "jacobian_condition".into(),
        Software,
        "1",
        "condition number of the task Jacobian".into(),
    );
    add(
        "ik_failed".into(),
        Software,
        "1",
        "1 when the last inverse kinematics failed".into(),
    );
    add(
        "saturated_joints".into(),
        Software,
        "1",
        "joint loops whose voltage saturated".into(),
    );
    add(
        "outer_phase".into(),
        Software,
        "tick",
        "tick within the outer-loop cycle".into(),
    );
    for (c, unit) in POSE6.iter().zip(POSE6_UNITS) {
        add(
            format!("tip_{c}"),
            Hardware,
            unit,
            format!("tip pose from forward kinematics of the encoders, {c}"),
        );
    }
    for j in JOINT_NAMES {
        add(
            format!("position_error_{j}"),
            Hardware,
            "rad",
            format!("joint reference minus encoder, {j}"),
        );
    }
    for j in JOINT_NAMES {
        add(
            format!("speed_error_{j}"),
            Hardware,
            "rad/s",
            format!("reference minus measured speed, {j}"),
        );
    }
    v
}

/// The state vector of one tick: the hardware sample's values in field order, then the
/// software sample's values (see the module documentation).
pub fn state_vector(
    hardware: HardwareValues<'_>,
    software: &[f64; crate::SOFTWARE_SAMPLE_LEN],
    out: &mut [f64; STATE_LEN],
) {
    out[..5].copy_from_slice(hardware.joint_position);
    out[5..10].copy_from_slice(hardware.joint_speed);
    out[10..15].copy_from_slice(hardware.motor_torque);
    out[HARDWARE_LEN..].copy_from_slice(software);
}

/// The hardware values of one tick, from a [`crate::HardwareSample`] or a simulator's reading.
#[derive(Debug, Clone, Copy)]
pub struct HardwareValues<'a> {
    /// Joint positions (encoders), rad.
    pub joint_position: &'a [f64; crate::NUM_JOINTS],
    /// Joint speeds, rad/s.
    pub joint_speed: &'a [f64; crate::NUM_JOINTS],
    /// Motor torques, N·m.
    pub motor_torque: &'a [f64; crate::NUM_JOINTS],
}

impl<'a> From<&'a crate::HardwareSample> for HardwareValues<'a> {
    fn from(h: &'a crate::HardwareSample) -> Self {
        Self {
            joint_position: &h.joint_position,
            joint_speed: &h.joint_speed,
            motor_torque: &h.motor_torque,
        }
    }
}

/// The state vector's variables, in order.
pub fn state_schema() -> &'static [Variable] {
    static SCHEMA: OnceLock<Vec<Variable>> = OnceLock::new();
    SCHEMA.get_or_init(build)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_has_the_papers_counts_and_unique_names() {
        let s = state_schema();
        assert_eq!(s.len(), 153);
        let count = |g| s.iter().filter(|v| v.group == g).count();
        assert_eq!(count(Group::Parameter), 25);
        assert_eq!(count(Group::Software), 97);
        assert_eq!(count(Group::Hardware), 31);
        let mut names: Vec<&str> = s.iter().map(|v| v.name.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 153);
    }

    #[test]
    fn offsets_point_at_the_named_variables() {
        let s = state_schema();
        let at = |sw: usize| s[HARDWARE_LEN + sw].name.as_str();
        assert_eq!(at(SW_REFERENCE_POSE), "reference_x");
        assert_eq!(at(SW_INSERTION_POSE + 5), "insertion_dz");
        assert_eq!(at(SW_INSERT_DISTANCE), "insert_distance");
        assert_eq!(at(SW_ACTION), "action");
        assert_eq!(at(SW_PHASE), "phase");
        assert_eq!(at(SW_DEPTH_FORCE), "depth_from_force");
        assert_eq!(at(SW_DEPTH_GEOMETRY), "depth_from_geometry");
        assert_eq!(at(SW_FORCE), "force_x");
        assert_eq!(at(SW_TORQUE + 2), "torque_z");
        assert_eq!(
            at(SW_INTERMEDIATE + intermediate::JACOBIAN),
            "jacobian_x_front1"
        );
        assert_eq!(
            at(SW_INTERMEDIATE + intermediate::CARTESIAN_ERROR),
            "cartesian_error_x"
        );
        assert_eq!(
            at(SW_INTERMEDIATE + intermediate::JOINT_TARGET),
            "joint_target_front1"
        );
        assert_eq!(
            at(SW_INTERMEDIATE + intermediate::INNOVATION + 4),
            "innovation_tilt"
        );
        assert_eq!(
            at(SW_INTERMEDIATE + intermediate::OUTER_PHASE),
            "outer_phase"
        );
        assert_eq!(at(SW_TIP_POSE), "tip_x");
        assert_eq!(at(SW_POSITION_ERROR), "position_error_front1");
        assert_eq!(at(SW_SPEED_ERROR + 4), "speed_error_tilt");
        assert_eq!(SW_INTERMEDIATE + INTERMEDIATE_LEN, SW_TIP_POSE);
    }
}
