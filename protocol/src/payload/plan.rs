//! The planned reference trajectory of one basic motion, published when the motion starts.

use iceoryx2::prelude::ZeroCopySend;

use crate::{MessageHeader, POSE_DIM};

/// Basic motions a task is decomposed into; stored as `u32` in [`PlannedMotion::motion_kind`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MotionKind {
    /// Move to the ready point in front of the entry point.
    Ready = 1,
    /// Turn the needle axis at the ready point.
    Align = 2,
    /// Approach to just before the tissue surface.
    Approach = 3,
    /// Insert along the needle axis.
    Insert = 4,
    /// Hold still with the needle inserted.
    Hold = 5,
    /// Retract along the needle axis.
    Retract = 6,
    /// Return to the home pose.
    Home = 7,
    /// A free move to an operator-given pose.
    Move = 8,
}

impl MotionKind {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        use MotionKind::*;
        Some(match raw {
            1 => Ready,
            2 => Align,
            3 => Approach,
            4 => Insert,
            5 => Hold,
            6 => Retract,
            7 => Home,
            8 => Move,
            _ => return None,
        })
    }
}

/// A straight-line motion between two needle poses with a trapezoidal speed profile: enough for any
/// subscriber to evaluate the reference at every tick.
///
/// Poses are `(x, y, z, yaw, pitch)`: tip position in mm, needle-axis angles in rad, with the axis
/// `d = (cos p cos y, cos p sin y, -sin p)`.
///
/// Layout (`#[repr(C)]`, size 168, align 8):
///
/// | offset | type | field | unit |
/// |---|---|---|---|
/// | 0 | [`MessageHeader`] | `header` | |
/// | 32 | u64 | `task_id` | |
/// | 40 | u32 | `motion_index` | position of the motion in its task |
/// | 44 | u32 | `motion_kind` | [`MotionKind`] |
/// | 48 | u64 | `start_tick` | tick at which the motion starts |
/// | 56 | f64 × 5 | `start_pose` | mm, rad |
/// | 96 | f64 × 5 | `end_pose` | mm, rad |
/// | 136 | f64 | `max_speed` | mm/s |
/// | 144 | f64 | `max_accel` | mm/s² |
/// | 152 | f64 | `max_angular_speed` | rad/s |
/// | 160 | f64 | `duration_s` | s |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::PlannedMotion")]
pub struct PlannedMotion {
    /// Common header; `tick` is when the plan was published.
    pub header: MessageHeader,
    /// The task this motion belongs to.
    pub task_id: u64,
    /// Index of the motion within its task, from 0.
    pub motion_index: u32,
    /// [`MotionKind`] as its raw value.
    pub motion_kind: u32,
    /// Tick at which the reference leaves `start_pose`.
    pub start_tick: u64,
    /// Pose at `start_tick`.
    pub start_pose: [f64; POSE_DIM],
    /// Pose at the end of the motion.
    pub end_pose: [f64; POSE_DIM],
    /// Cruise speed of the tip.
    pub max_speed: f64,
    /// Acceleration and deceleration limit of the tip.
    pub max_accel: f64,
    /// Limit on the axis angles' rate.
    pub max_angular_speed: f64,
    /// Total duration of the motion.
    pub duration_s: f64,
}
