//! The header that starts every payload: protocol version, payload kind, tick and timestamps.

use iceoryx2::prelude::ZeroCopySend;

/// Version of the wire protocol. Bump it whenever any payload layout changes; a receiver refuses
/// samples whose header carries another version.
pub const PROTOCOL_VERSION: u16 = 3;

/// Which payload a header belongs to; stored as `u16` in [`MessageHeader::kind`].
#[repr(u16)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PayloadKind {
    /// [`crate::HardwareSample`]
    Hardware = 1,
    /// [`crate::MotorCommand`]
    MotorCommand = 2,
    /// [`crate::SoftwareSample`]
    Software = 3,
    /// [`crate::PlannedMotion`]
    Plan = 4,
    /// [`crate::Alarm`]
    Alarm = 5,
    /// [`crate::MonitorStatus`]
    Status = 6,
    /// [`crate::Heartbeat`]
    Heartbeat = 7,
    /// [`crate::FaultRequest`]
    FaultRequest = 8,
    /// [`crate::FaultReply`]
    FaultReply = 9,
    /// [`crate::PlantTruth`]
    Truth = 10,
    /// [`crate::ControlRequest`]
    ControlRequest = 11,
    /// [`crate::ControlReply`]
    ControlReply = 12,
}

impl PayloadKind {
    /// Decodes the raw `u16` of a header, `None` for an unknown kind.
    pub fn from_raw(raw: u16) -> Option<Self> {
        use PayloadKind::*;
        Some(match raw {
            1 => Hardware,
            2 => MotorCommand,
            3 => Software,
            4 => Plan,
            5 => Alarm,
            6 => Status,
            7 => Heartbeat,
            8 => FaultRequest,
            9 => FaultReply,
            10 => Truth,
            11 => ControlRequest,
            12 => ControlReply,
            _ => return None,
        })
    }
}

/// The first 32 bytes of every payload.
///
/// Layout (little-endian, `#[repr(C)]`, size 32, align 8):
///
/// | offset | type | field |
/// |---|---|---|
/// | 0 | u16 | `version` |
/// | 2 | u16 | `kind` |
/// | 4 | u32 | `flags` (payload-specific, 0 unless documented) |
/// | 8 | u64 | `tick` |
/// | 16 | u64 | `sim_time_ns` |
/// | 24 | u64 | `mono_ns` |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("sabir::MessageHeader")]
pub struct MessageHeader {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub version: u16,
    /// [`PayloadKind`] as its raw value.
    pub kind: u16,
    /// Payload-specific flag bits.
    pub flags: u32,
    /// The 2 kHz control tick the payload belongs to (tick 0 is the plant's first sample).
    pub tick: u64,
    /// Simulated (or robot) time of that tick: `tick * period`, in nanoseconds.
    pub sim_time_ns: u64,
    /// `CLOCK_MONOTONIC` of the sending host when the payload was written, in nanoseconds.
    pub mono_ns: u64,
}

impl MessageHeader {
    /// A header of the current protocol version.
    pub fn new(kind: PayloadKind, tick: u64, sim_time_ns: u64, mono_ns: u64) -> Self {
        Self {
            version: PROTOCOL_VERSION,
            kind: kind as u16,
            flags: 0,
            tick,
            sim_time_ns,
            mono_ns,
        }
    }

    /// Checks that the header is of this protocol version and of the expected kind.
    pub fn check(&self, expected: PayloadKind) -> Result<(), HeaderError> {
        if self.version != PROTOCOL_VERSION {
            return Err(HeaderError::Version {
                got: self.version,
                expected: PROTOCOL_VERSION,
            });
        }
        if self.kind != expected as u16 {
            return Err(HeaderError::Kind {
                got: self.kind,
                expected,
            });
        }
        Ok(())
    }
}

/// Why a received header was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HeaderError {
    /// The sender speaks another protocol version.
    #[error("protocol version {got} received, this build speaks {expected}")]
    Version {
        /// Version in the received header.
        got: u16,
        /// Version of this build.
        expected: u16,
    },
    /// The payload kind does not match the service it arrived on.
    #[error("payload kind {got} received where {expected:?} was expected")]
    Kind {
        /// Raw kind in the received header.
        got: u16,
        /// Kind the service carries.
        expected: PayloadKind,
    },
}
