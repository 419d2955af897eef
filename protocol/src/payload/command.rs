//! What the controller sends the drives every tick.

use iceoryx2::prelude::ZeroCopySend;

use crate::{MessageHeader, NUM_JOINTS};

/// Amplifier voltages for the five motors, computed from the hardware sample of `header.tick` and
/// applied by the plant over the period from that tick to the next.
///
/// Layout (`#[repr(C)]`, size 80, align 8):
///
/// | offset | type | field | unit |
/// |---|---|---|---|
/// | 0 | [`MessageHeader`] | `header` | |
/// | 32 | f64 × 5 | `voltage` | V |
/// | 72 | u32 | `enable` | 1 = drives enabled, 0 = amplifiers off (zero volts) |
/// | 76 | u32 | `reserved` | 0 |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::MotorCommand")]
pub struct MotorCommand {
    /// Common header; `tick` is the hardware tick this command answers.
    pub header: MessageHeader,
    /// Commanded amplifier voltage per motor; the plant clips it to its limits.
    pub voltage: [f64; NUM_JOINTS],
    /// 1 when the drives are enabled.
    pub enable: u32,
    /// Always 0; keeps the layout explicit.
    pub reserved: u32,
}
