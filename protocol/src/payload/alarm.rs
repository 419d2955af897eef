//! Alarms the monitor raises and the task delegator acts on.

use iceoryx2::prelude::ZeroCopySend;

use crate::MessageHeader;

/// How many top-contributing variables an [`Alarm`] carries.
pub const ALARM_CONTRIBUTORS: usize = 8;

/// What an alarm is about; stored as `u32` in [`Alarm::kind`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AlarmKind {
    /// The smoothed NLL of observed transitions crossed its threshold.
    Detection = 1,
    /// A k-step rollout departs from the planned reference: an event is expected.
    Prediction = 2,
    /// Samples stopped arriving or arrive late (a dead or stalled peer).
    StaleInput = 3,
    /// A sample with NaN, infinite or out-of-range values, or ticks going backwards.
    InvalidSample = 4,
    /// The model's variable schema does not match the live data.
    ModelMismatch = 5,
    /// The monitor cannot keep up with the 2 kHz stream.
    MonitorOverload = 6,
    /// A task parameter lies outside the range the model was trained on (`score` its value,
    /// `threshold` the bound it crossed, the contributor the parameter).
    OutsideEnvelope = 7,
}

impl AlarmKind {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        use AlarmKind::*;
        Some(match raw {
            1 => Detection,
            2 => Prediction,
            3 => StaleInput,
            4 => InvalidSample,
            5 => ModelMismatch,
            6 => MonitorOverload,
            7 => OutsideEnvelope,
            _ => return None,
        })
    }
}

/// How serious an alarm is; stored as `u32` in [`Alarm::severity`]. Ordered: a delegator halts on
/// alarms at or above its configured severity.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    /// Worth showing; no action expected.
    Info = 1,
    /// Something is off; an operator should look.
    Warning = 2,
    /// Motion must stop.
    Critical = 3,
}

impl Severity {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        Some(match raw {
            1 => Severity::Info,
            2 => Severity::Warning,
            3 => Severity::Critical,
            _ => return None,
        })
    }
}

/// Where in its life an alarm is; stored as `u32` in [`Alarm::state`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AlarmState {
    /// First publication of a new alarm.
    Raised = 1,
    /// The same alarm, with newer figures.
    Updated = 2,
    /// The condition has gone; the alarm is over.
    Cleared = 3,
}

impl AlarmState {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        Some(match raw {
            1 => AlarmState::Raised,
            2 => AlarmState::Updated,
            3 => AlarmState::Cleared,
            _ => return None,
        })
    }
}

/// An alarm, with what an operator needs to act on it. iceoryx2 type name `sabir::Alarm`, on
/// `<prefix>/monitor/alarm` (with an event service of the same name); enums: [`AlarmKind`],
/// [`Severity`], [`AlarmState`] (values in `protocol/protocol.json`).
///
/// `header.tick` is the monitor's newest accepted tick when the alarm is published (an
/// InvalidSample alarm never carries the invalid sample's own tick, which may be garbage or
/// forged). `onset_tick` is the tick at which the condition first held, the same in every
/// publication of one alarm, `Cleared` included. The contributors are variables the model
/// predicts, largest first; `contributor_index` is a state-vector index, named by
/// `protocol/protocol.json`'s `state_vector` (hardware first, in `HardwareSample` field order).
/// For a detection each contributor's value is its mean excess NLL over the smoothing window
/// (beyond what the model expects of normal operation) and `cause` names the motor or
/// subsystem whose variables carry the most of it (each variable's cause is in
/// `protocol.json`'s `state_vector`).
///
/// `sequence` counts the monitor's alarm publications from 1, `boot_nonce` is its heartbeat's,
/// and `mac` authenticates the rest ([`crate::auth`]): the delegator acts only on alarms of the
/// monitor it accepted, next in sequence.
///
/// Layout (`#[repr(C)]`, size 232, align 8):
///
/// | offset | type | field | unit |
/// |---|---|---|---|
/// | 0 | [`MessageHeader`] | `header` | `tick`: newest accepted tick at publication |
/// | 32 | u64 | `alarm_id` | same for every publication of one alarm |
/// | 40 | u64 | `onset_tick` | tick at which the condition first held |
/// | 48 | u32 | `kind` | [`AlarmKind`] |
/// | 52 | u32 | `severity` | [`Severity`] |
/// | 56 | u32 | `state` | [`AlarmState`] |
/// | 60 | u32 | `horizon_ticks` | prediction horizon k, 0 for other kinds |
/// | 64 | f64 | `score` | nats (smoothed NLL or rollout NLL) |
/// | 72 | f64 | `threshold` | nats |
/// | 80 | f64 | `lead_time_s` | s, expected time to the event (NaN if not a prediction) |
/// | 88 | u16 × 8 | `contributor_index` | state-vector index of the top variables |
/// | 104 | u32 | `contributor_count` | valid entries in the two contributor arrays (predicted variables only) |
/// | 108 | f32 | `predicted_deviation_mm` | mm, the tip's predicted distance from its plan at the horizon (NaN if not a prediction) |
/// | 112 | f64 × 8 | `contributor_nll` | nats, each variable's share of the score |
/// | 176 | u32 | `cause` | [`Cause`](crate::Cause): the motor or subsystem a detection points at (`Plan` for `OutsideEnvelope`, 0 for other kinds) |
/// | 180 | u32 | `reserved` | 0 |
/// | 184 | u64 | `sequence` | alarm publications of this monitor run, from 1 |
/// | 192 | u64 | `boot_nonce` | the monitor run's random nonce (as in its heartbeat) |
/// | 200 | u8 × 32 | `mac` | HMAC-SHA256 of bytes 0..200 with the services' key |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::Alarm")]
pub struct Alarm {
    /// Common header.
    pub header: MessageHeader,
    /// Identifies one alarm across its raised, updated and cleared publications.
    pub alarm_id: u64,
    /// Tick at which the condition first held.
    pub onset_tick: u64,
    /// [`AlarmKind`] as its raw value.
    pub kind: u32,
    /// [`Severity`] as its raw value.
    pub severity: u32,
    /// [`AlarmState`] as its raw value.
    pub state: u32,
    /// Prediction horizon in ticks (0 unless `kind` is prediction).
    pub horizon_ticks: u32,
    /// The score that crossed the threshold.
    pub score: f64,
    /// The threshold it crossed.
    pub threshold: f64,
    /// Expected time until the predicted event; NaN for other kinds.
    pub lead_time_s: f64,
    /// State-vector indices of the variables contributing most to the score, largest first.
    pub contributor_index: [u16; ALARM_CONTRIBUTORS],
    /// How many entries of the contributor arrays are valid.
    pub contributor_count: u32,
    /// The tip's predicted distance from its planned path at the horizon, mm; NaN unless `kind`
    /// is prediction (and NaN for a rollout prediction, which does not estimate it).
    pub predicted_deviation_mm: f32,
    /// Each contributor's NLL, in the order of `contributor_index`.
    pub contributor_nll: [f64; ALARM_CONTRIBUTORS],
    /// [`Cause`](crate::Cause) as its raw value: for a detection, the motor or subsystem whose variables carry
    /// the most excess NLL over the smoothing window; `Plan` for an `OutsideEnvelope` alarm;
    /// [`Cause::Unexplained`](crate::Cause::Unexplained) for other kinds.
    pub cause: u32,
    /// Always 0 (keeps the layout free of implicit padding, which the MAC would cover).
    pub reserved: u32,
    /// Counts this monitor run's alarm publications from 1; a gap means an alarm was lost.
    pub sequence: u64,
    /// The monitor run's random nonce, as in its heartbeat.
    pub boot_nonce: u64,
    /// HMAC-SHA256 of every byte before it, keyed with the services' secret.
    pub mac: [u8; crate::auth::MAC_LEN],
}
