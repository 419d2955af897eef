//! Fault injection into a running plant: a request-response service, so a bad request gets an
//! answer that says what is wrong with it.

use iceoryx2::prelude::ZeroCopySend;

use crate::MessageHeader;

/// `onset_tick` value meaning "at the next tick the plant simulates".
pub const ONSET_NEXT_TICK: u64 = u64::MAX;

/// Plant-side fault kinds; stored as `u32` in [`FaultRequest::fault_kind`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// A motor's encoder reading is lost: frozen at its last value (`mode` 0) or dropped to zero
    /// (`mode` 1).
    EncoderFailure = 1,
    /// A tendon slips on its capstan by `magnitude` rad of motor angle.
    TendonSlip = 2,
    /// A motor's amplifier saturates at `magnitude` (a fraction in (0, 1]) of its voltage limit.
    TorqueSaturation = 3,
    /// A motor's encoder and current sensor get extra noise: `magnitude` is the encoder noise
    /// standard deviation in rad (joint side).
    NoiseBurst = 4,
    /// The robot's interface corrupts the hardware samples it publishes (the physics is
    /// unaffected): `mode` 0 puts NaN in `motor`'s position, 1 moves the tick `magnitude` ticks
    /// ahead, 2 moves it `magnitude` ticks back, 3 writes another protocol version. What a
    /// broken driver or a forged sample looks like to the controller and the monitor.
    CorruptSample = 5,
    /// Removes every active and scheduled fault.
    ClearAll = 100,
}

impl FaultKind {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        use FaultKind::*;
        Some(match raw {
            1 => EncoderFailure,
            2 => TendonSlip,
            3 => TorqueSaturation,
            4 => NoiseBurst,
            5 => CorruptSample,
            100 => ClearAll,
            _ => return None,
        })
    }

    /// Bit of this kind in [`crate::PlantTruth::active_faults`].
    pub fn bit(self) -> u32 {
        match self {
            FaultKind::ClearAll => 0,
            other => 1 << (other as u32),
        }
    }
}

/// A request to inject a fault.
///
/// Layout (`#[repr(C)]`, size 80, align 8):
///
/// | offset | type | field | unit |
/// |---|---|---|---|
/// | 0 | [`MessageHeader`] | `header` | |
/// | 32 | u64 | `request_id` | echoed in the reply |
/// | 40 | u64 | `onset_tick` | tick, or [`ONSET_NEXT_TICK`] |
/// | 48 | u64 | `duration_ticks` | 0 = until cleared |
/// | 56 | u32 | `fault_kind` | [`FaultKind`] |
/// | 60 | u32 | `motor` | 0..5 |
/// | 64 | u32 | `mode` | kind-specific |
/// | 68 | u32 | `reserved` | 0 |
/// | 72 | f64 | `magnitude` | kind-specific |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::FaultRequest")]
pub struct FaultRequest {
    /// Common header.
    pub header: MessageHeader,
    /// Chosen by the requester, echoed in the reply.
    pub request_id: u64,
    /// When the fault starts.
    pub onset_tick: u64,
    /// How long it lasts; 0 means until cleared.
    pub duration_ticks: u64,
    /// [`FaultKind`] as its raw value.
    pub fault_kind: u32,
    /// Which motor (0-based).
    pub motor: u32,
    /// Kind-specific mode.
    pub mode: u32,
    /// Always 0.
    pub reserved: u32,
    /// Kind-specific magnitude.
    pub magnitude: f64,
}

/// Outcome of a fault request; stored as `u32` in [`FaultReply::status`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultStatus {
    /// Scheduled (or applied) as requested.
    Accepted = 0,
    /// `fault_kind` is not a known kind.
    UnknownKind = 1,
    /// `motor` is not in 0..5.
    BadMotor = 2,
    /// `magnitude` is not finite or out of the kind's range.
    BadMagnitude = 3,
    /// `mode` is not valid for the kind.
    BadMode = 4,
    /// `onset_tick` is already in the past.
    OnsetInPast = 5,
    /// The plant cannot hold more scheduled faults.
    TooManyFaults = 6,
    /// The request's header is of another protocol version or kind.
    BadHeader = 7,
}

impl FaultStatus {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        use FaultStatus::*;
        Some(match raw {
            0 => Accepted,
            1 => UnknownKind,
            2 => BadMotor,
            3 => BadMagnitude,
            4 => BadMode,
            5 => OnsetInPast,
            6 => TooManyFaults,
            7 => BadHeader,
            _ => return None,
        })
    }

    /// A sentence saying what the status means, for operators.
    pub fn describe(self) -> &'static str {
        match self {
            FaultStatus::Accepted => "accepted",
            FaultStatus::UnknownKind => "unknown fault kind",
            FaultStatus::BadMotor => "motor index out of range (0..5)",
            FaultStatus::BadMagnitude => "magnitude not finite or out of range for this kind",
            FaultStatus::BadMode => "mode not valid for this kind",
            FaultStatus::OnsetInPast => "onset tick is in the past",
            FaultStatus::TooManyFaults => "too many faults scheduled",
            FaultStatus::BadHeader => "request header has another protocol version or kind",
        }
    }
}

/// The plant's answer to a [`FaultRequest`].
///
/// Layout (`#[repr(C)]`, size 56, align 8):
///
/// | offset | type | field |
/// |---|---|---|
/// | 0 | [`MessageHeader`] | `header` (`tick`: the plant's tick when it answered) |
/// | 32 | u64 | `request_id` |
/// | 40 | u64 | `onset_tick` (when the fault starts, if accepted) |
/// | 48 | u32 | `status` ([`FaultStatus`]) |
/// | 52 | u32 | `reserved` |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::FaultReply")]
pub struct FaultReply {
    /// Common header.
    pub header: MessageHeader,
    /// The request's id.
    pub request_id: u64,
    /// Tick at which the fault starts.
    pub onset_tick: u64,
    /// [`FaultStatus`] as its raw value.
    pub status: u32,
    /// Always 0.
    pub reserved: u32,
}
