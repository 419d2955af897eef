//! The monitor's lower-rate status stream and every daemon's heartbeat.

use iceoryx2::prelude::ZeroCopySend;

use crate::MessageHeader;

/// The monitor's view of itself, published at a few tens of hertz. iceoryx2 type name
/// `sabir::MonitorStatus`, on `<prefix>/monitor/status`; `protocol/protocol.json` describes it
/// for other languages.
///
/// Layout (`#[repr(C)]`, size 152, align 8):
///
/// | offset | type | field | unit |
/// |---|---|---|---|
/// | 0 | [`MessageHeader`] | `header` | |
/// | 32 | u64 | `samples_seen` | |
/// | 40 | u64 | `samples_lost` | |
/// | 48 | u64 | `invalid_samples` | |
/// | 56 | u64 | `model_hash` | `crc32(model file) << 32 \| model file length in bytes` |
/// | 64 | f64 | `score` | nats, smoothed NLL |
/// | 72 | f64 | `threshold` | nats |
/// | 80 | f64 | `prediction_score` | nats |
/// | 88 | f64 | `prediction_threshold` | nats |
/// | 96 | f64 | `prediction_lead_s` | s (NaN when nothing is predicted) |
/// | 104 | f64 | `prediction_refresh_s` | s between rollouts |
/// | 112 | u32 | `proc_p50_ns` | per-tick processing time |
/// | 116 | u32 | `proc_p99_ns` | |
/// | 120 | u32 | `proc_p999_ns` | |
/// | 124 | u32 | `proc_max_ns` | |
/// | 128 | u32 | `active_alarms` | bit per [`crate::AlarmKind`] (bit = kind) |
/// | 132 | u32 | `reserved` | 0 |
/// | 136 | u64 | `ticks_behind` | how late the newest sample was scored after its publication, in ticks |
/// | 144 | u64 | `uptime_ms` | |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::MonitorStatus")]
pub struct MonitorStatus {
    /// Common header; `tick` is the newest scored tick.
    pub header: MessageHeader,
    /// Joined state vectors scored since start.
    pub samples_seen: u64,
    /// Ticks that never arrived (gaps in the tick sequence).
    pub samples_lost: u64,
    /// Samples refused as invalid.
    pub invalid_samples: u64,
    /// Identity of the model file in use: its CRC-32 (IEEE) in the high 32 bits, its length in
    /// bytes in the low 32 (what `monitor run` logs and incident files record).
    pub model_hash: u64,
    /// Current smoothed NLL.
    pub score: f64,
    /// Detection threshold in use.
    pub threshold: f64,
    /// Score of the newest rollout.
    pub prediction_score: f64,
    /// Prediction threshold in use.
    pub prediction_threshold: f64,
    /// Expected lead of the predicted event, NaN if none.
    pub prediction_lead_s: f64,
    /// Time between the two newest rollouts.
    pub prediction_refresh_s: f64,
    /// Median per-tick processing time.
    pub proc_p50_ns: u32,
    /// 99th percentile per-tick processing time.
    pub proc_p99_ns: u32,
    /// 99.9th percentile per-tick processing time.
    pub proc_p999_ns: u32,
    /// Largest per-tick processing time.
    pub proc_max_ns: u32,
    /// Latched alarm kinds, one bit per kind.
    pub active_alarms: u32,
    /// Always 0.
    pub reserved: u32,
    /// How late the newest sample was scored after its publication, in ticks.
    pub ticks_behind: u64,
    /// Time since the monitor started.
    pub uptime_ms: u64,
}

impl MonitorStatus {
    /// The figures an operator's one-line summary shows (`tick T, scored S, lost L, invalid I,
    /// p99 P us, score A / B`), written into `out`: the monitor's `systemctl status` line and
    /// the bridge's say the same in the same words. No allocation of its own.
    pub fn write_counters(&self, out: &mut impl std::fmt::Write) -> std::fmt::Result {
        write!(
            out,
            "tick {}, scored {}, lost {}, invalid {}, p99 {} us, score {:.1} / {:.1}",
            self.header.tick,
            self.samples_seen,
            self.samples_lost,
            self.invalid_samples,
            self.proc_p99_ns / 1000,
            self.score,
            self.threshold
        )
    }
}

/// Which daemon a heartbeat comes from; stored as `u32` in [`Heartbeat::component`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Component {
    /// The plant process (or a robot driver).
    Plant = 1,
    /// The controller process.
    Controller = 2,
    /// The monitor process.
    Monitor = 3,
}

/// How a daemon judges its own health; stored as `u32` in [`Heartbeat::health`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Health {
    /// Running, inputs fresh, able to vouch for what it watches.
    Ok = 1,
    /// Running but degraded (for example inputs stale): do not rely on it.
    Degraded = 2,
    /// Shutting down cleanly.
    Stopping = 3,
}

/// Proof of life, published at a fixed rate; the delegator's dead-man watches the monitor's.
/// iceoryx2 type name `sabir::Heartbeat`, on `<prefix>/monitor/heartbeat`.
///
/// Layout (`#[repr(C)]`, size 96, align 8):
///
/// | offset | type | field |
/// |---|---|---|
/// | 0 | [`MessageHeader`] | `header` |
/// | 32 | u64 | `sequence` (increments by one per heartbeat, from 1) |
/// | 40 | u32 | `component` ([`Component`]) |
/// | 44 | u32 | `health` ([`Health`]) |
/// | 48 | u32 | `pid` |
/// | 52 | u32 | `armed` (1: the sender can raise every alarm it is responsible for; 0: it cannot) |
/// | 56 | u64 | `boot_nonce` (random, drawn at the sender's start) |
/// | 64 | u8 × 32 | `mac` (HMAC-SHA256 of bytes 0..64 with the services' key, [`crate::auth`]) |
///
/// The delegator's dead-man accepts a monitor heartbeat only when it is authenticated, from the
/// boot and publisher it accepted, next in sequence, fresh, from [`Component::Monitor`],
/// [`Health::Ok`] and armed: a monitor that cannot vouch for the robot (inputs stale,
/// overloaded, fed data its model does not describe) stops motion like a missing one.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::Heartbeat")]
pub struct Heartbeat {
    /// Common header.
    pub header: MessageHeader,
    /// Increments by one per heartbeat; a gap means heartbeats were lost.
    pub sequence: u64,
    /// [`Component`] as its raw value.
    pub component: u32,
    /// [`Health`] as its raw value.
    pub health: u32,
    /// Process id of the sender.
    pub pid: u32,
    /// 1 when the sender is armed (able to raise every alarm it is responsible for), else 0.
    pub armed: u32,
    /// Random number the sender drew at start: the same in every heartbeat and alarm of one run.
    pub boot_nonce: u64,
    /// HMAC-SHA256 of every byte before it, keyed with the services' secret.
    pub mac: [u8; crate::auth::MAC_LEN],
}

impl Heartbeat {
    /// Whether this heartbeat lets a delegator allow motion: a monitor's, healthy and armed (the
    /// header is checked separately, and freshness by the receiver's clock).
    pub fn vouches(&self) -> bool {
        self.component == Component::Monitor as u32
            && self.health == Health::Ok as u32
            && self.armed == 1
    }
}
