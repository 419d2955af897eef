//! What the robot's sensors give every tick: the plant publishes it, controller and monitor read it.

use iceoryx2::prelude::ZeroCopySend;

use crate::{MessageHeader, NUM_JOINTS};

/// Header flag: the plant runs in the `lockstep` clock (ticks advance on commands, not wall time).
pub const HW_FLAG_LOCKSTEP: u32 = 1 << 0;
/// Header flag: the robot's drives are off by their own safety check (a new controller moved a
/// motor while settling in after taking over the commands): amplifiers off, brakes on, until the
/// next change of command writer. A controller that sees it halts.
pub const HW_FLAG_DRIVES_TRIPPED: u32 = 1 << 1;

/// Value of [`HardwareSample::applied_command_tick`] before any command was applied.
pub const NO_COMMAND: u64 = u64::MAX;

/// One tick of hardware state, published by the plant (or a real robot's driver) at 2 kHz.
///
/// Layout (`#[repr(C)]`, size 168, align 8):
///
/// | offset | type | field | unit |
/// |---|---|---|---|
/// | 0 | [`MessageHeader`] | `header` | |
/// | 32 | f64 × 5 | `joint_position` | rad (joint side, from the motor encoder) |
/// | 72 | f64 × 5 | `joint_speed` | rad/s (joint side, motor tachometer) |
/// | 112 | f64 × 5 | `motor_torque` | N·m (motor side, `K_t · i`) |
/// | 152 | u64 | `applied_command_tick` | tick of the command applied over the last period |
/// | 160 | u32 | `late_commands` | count since start |
/// | 164 | u32 | `deadline_misses` | count since start |
///
/// Joint order: front stage motor 1, front stage motor 2, rear stage motor 1, rear stage motor 2,
/// rear-plane tilt.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::HardwareSample")]
pub struct HardwareSample {
    /// Common header; `tick` is the tick this state was measured at.
    pub header: MessageHeader,
    /// Encoder readings converted to joint angles.
    pub joint_position: [f64; NUM_JOINTS],
    /// Motor speeds converted to joint speeds.
    pub joint_speed: [f64; NUM_JOINTS],
    /// Motor torques from the measured armature currents.
    pub motor_torque: [f64; NUM_JOINTS],
    /// Tick of the [`crate::MotorCommand`] applied during the period that led to this sample,
    /// [`NO_COMMAND`] if none had arrived yet.
    pub applied_command_tick: u64,
    /// Commands that arrived after the period they were meant for had started.
    pub late_commands: u32,
    /// Periods the plant started late (realtime clock only).
    pub deadline_misses: u32,
}
