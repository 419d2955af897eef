//! The wire protocol every SABiR process speaks over iceoryx2 shared memory.
//!
//! Each payload is a `#[repr(C)]`, fixed-size, `Copy` struct that derives `ZeroCopySend`, has a
//! stable type name (`sabir::<Name>`, checked by iceoryx2 when a service is opened) and starts with
//! a [`MessageHeader`] (protocol version, payload kind, tick, simulated and monotonic time). The
//! doc comment of each payload gives its byte layout, so a client in another language (the
//! iceoryx2 Python or C bindings) can declare the same struct; `tests/layout.rs` checks those
//! tables against the compiler's layout.
//!
//! Service names are one function of a configurable prefix ([`ServicePrefix::name`]), and every
//! service is opened through [`ipc`] with the configured queue sizes and port counts.
//!
//! `protocol/protocol.json` describes all of it for clients in other languages (payloads with
//! their iceoryx2 type names and field offsets, enums, services, the state vector's names): see
//! [`description`].

pub mod auth;
pub mod cause;
pub mod description;
pub mod exit;
pub mod header;
pub mod hex;
pub mod ipc;
pub mod payload;
pub mod runtime;
pub mod schema;
pub mod service;
pub mod services;
pub mod time;
pub mod trajectory;

pub use cause::{Cause, cause_of};
pub use header::{HeaderError, MessageHeader, PROTOCOL_VERSION, PayloadKind};
pub use payload::alarm::{ALARM_CONTRIBUTORS, Alarm, AlarmKind, AlarmState, Severity};
pub use payload::command::MotorCommand;
pub use payload::control::{
    AckDecision, CONTROL_MESSAGE_LEN, CONTROL_REPLY_BYTES, CONTROL_REQUEST_BYTES, ControlCommand,
    ControlReply, ControlRequest, FaultInjection,
};
pub use payload::fault::{FaultKind, FaultReply, FaultRequest, FaultStatus, ONSET_NEXT_TICK};
pub use payload::hardware::{HW_FLAG_DRIVES_TRIPPED, HW_FLAG_LOCKSTEP, HardwareSample, NO_COMMAND};
pub use payload::plan::{MotionKind, PlannedMotion};
pub use payload::software::{SOFTWARE_SAMPLE_LEN, SoftwareSample};
pub use payload::status::{Component, Health, Heartbeat, MonitorStatus};
pub use payload::truth::PlantTruth;
pub use services::{DEFAULT_PREFIX, PrefixError, ServicePrefix, Topic};

/// Number of motors and joints of the robot.
pub const NUM_JOINTS: usize = 5;
/// Components of a needle pose: tip `x, y, z` (mm) and axis `yaw, pitch` (rad).
pub const POSE_DIM: usize = 5;
/// The largest forward step of a sample's tick a receiver adopts. Ticks are consecutive (a
/// plant that stalls re-anchors its clock without skipping ticks), so a larger jump is a forged
/// or garbage sample: the controller and the monitor refuse it (the monitor with an
/// invalid-sample alarm) and never take it as their clock; the real stream keeps being used.
/// As deep as the monitor's join ring and the subscriber queue.
pub const MAX_TICK_STEP: u64 = 4096;
/// The control period: 0.5 ms (2 kHz).
pub const TICK_NS: u64 = 500_000;
