//! Ground truth from the simulator, for tests and evaluation tools only.

use iceoryx2::prelude::ZeroCopySend;

use crate::{MessageHeader, NUM_JOINTS};

/// What really happened in the simulated plant at a tick. A real robot has no such topic; the
/// monitor never subscribes to it (it sees faults only through their effects).
///
/// Layout (`#[repr(C)]`, size 224, align 8):
///
/// | offset | type | field | unit |
/// |---|---|---|---|
/// | 0 | [`MessageHeader`] | `header` | |
/// | 32 | f64 × 5 | `joint_angle` | rad, true load-side angles |
/// | 72 | f64 × 3 | `tip_position` | mm |
/// | 96 | f64 × 3 | `needle_axis` | unit vector |
/// | 120 | f64 × 3 | `tissue_force` | N, on the needle |
/// | 144 | f64 × 3 | `tissue_moment` | N·mm, about the tip |
/// | 168 | f64 × 2 | `inserted_length` | mm, in the outer and inner block |
/// | 184 | u32 | `punctured` | bit 0 outer block, bit 1 inner block |
/// | 188 | u32 | `active_faults` | bit per [`crate::FaultKind`] (`FaultKind::bit`) |
/// | 192 | u64 | `first_fault_onset_tick` | `u64::MAX` if no fault has started |
/// | 200 | u32 | `first_fault_kind` | [`crate::FaultKind`], 0 if none |
/// | 204 | u32 | `fault_limited` | bit per motor whose command a saturation fault cut last period |
/// | 208 | f64 × 2 | `contact_force` | N, pre-puncture surface force magnitude per block |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::PlantTruth")]
pub struct PlantTruth {
    /// Common header.
    pub header: MessageHeader,
    /// True joint angles (after tendon compliance), not the encoder readings.
    pub joint_angle: [f64; NUM_JOINTS],
    /// True needle-tip position.
    pub tip_position: [f64; 3],
    /// True needle axis, hub to tip.
    pub needle_axis: [f64; 3],
    /// Total tissue force on the needle.
    pub tissue_force: [f64; 3],
    /// Total tissue moment about the tip.
    pub tissue_moment: [f64; 3],
    /// Needle length inside each block.
    pub inserted_length: [f64; 2],
    /// Which blocks have been punctured.
    pub punctured: u32,
    /// Which fault kinds are active now.
    pub active_faults: u32,
    /// Onset of the first fault of the run.
    pub first_fault_onset_tick: u64,
    /// Kind of the first fault of the run.
    pub first_fault_kind: u32,
    /// Motors (bit per motor) whose commanded voltage a saturation fault's reduced limit cut
    /// in the last period: whether a saturation has had any effect.
    pub fault_limited: u32,
    /// Surface (pre-puncture) force per block.
    pub contact_force: [f64; 2],
}
