//! The controller's software state every tick: parameters, software variables and the hardware
//! variables it derives (tip pose, tracking errors).

use iceoryx2::prelude::ZeroCopySend;

use crate::MessageHeader;

/// Number of values in a [`SoftwareSample`]: 25 parameters, 97 software variables and 16 derived
/// hardware variables (tip pose 6, position error 5, speed error 5) of the paper's Table 1. With the
/// 15 values of the [`crate::HardwareSample`] they make the 153-variable state vector.
pub const SOFTWARE_SAMPLE_LEN: usize = 138;

/// One tick of the controller's state, published after the motor command of the same tick.
///
/// Layout (`#[repr(C)]`, size 1136, align 8):
///
/// | offset | type | field |
/// |---|---|---|
/// | 0 | [`MessageHeader`] | `header` |
/// | 32 | f64 × 138 | `values`, in the order of the variable schema |
///
/// Which index holds which variable (names, groups, units) is the workspace's variable schema,
/// defined with the controller; the monitor checks a model's schema against it.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::SoftwareSample")]
pub struct SoftwareSample {
    /// Common header; `tick` is the hardware tick this state was computed from.
    pub header: MessageHeader,
    /// Variable values in schema order.
    pub values: [f64; SOFTWARE_SAMPLE_LEN],
}
