//! Operator commands to the controller's task delegator: a request-response service, so every
//! command gets an answer (accepted, or refused with its reason) and the delegator's state.

use iceoryx2::prelude::ZeroCopySend;

use crate::{MessageHeader, POSE_DIM};

/// Length of the reason text in a [`ControlReply`].
pub const CONTROL_MESSAGE_LEN: usize = 128;

/// What an operator asks; stored as `u32` in [`ControlRequest::command`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControlCommand {
    /// Insert the needle: `params` = entry x, y, z (mm), yaw, pitch (rad), depth (mm).
    Insert = 1,
    /// Move the tip: `params` = x, y, z (mm), yaw, pitch (rad).
    Move = 2,
    /// Return home.
    Home = 3,
    /// Acknowledge a halt with `decision`.
    Acknowledge = 4,
    /// Only report the state.
    Status = 5,
    /// FAULT INJECTION: a sweep; `params` = onset tick (negative: the next tick), duration ticks,
    /// overshoot mm, lateral mm.
    InjectSweep = 6,
    /// Halt motion now: an operator stop, latched like an alarm halt until acknowledged.
    Stop = 7,
}

impl ControlCommand {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        use ControlCommand::*;
        Some(match raw {
            1 => Insert,
            2 => Move,
            3 => Home,
            4 => Acknowledge,
            5 => Status,
            6 => InjectSweep,
            7 => Stop,
            _ => return None,
        })
    }
}

/// An operator's decision after a halt; stored as `u32` in [`ControlRequest::decision`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AckDecision {
    /// Continue the task.
    Resume = 1,
    /// Retract to the ready point and stop.
    Retract = 2,
    /// Drop the task and hold.
    Abort = 3,
    /// Trust the monitor that now publishes the heartbeat and alarms: after the monitor the
    /// delegator started with was restarted, the new one vouches only once an operator accepts
    /// it (not a halt acknowledgement; valid in any state).
    AcceptMonitor = 4,
}

/// A command to the delegator.
///
/// Layout (`#[repr(C)]`, size 112, align 8):
///
/// | offset | type | field |
/// |---|---|---|
/// | 0 | [`MessageHeader`] | `header` |
/// | 32 | u64 | `request_id` (echoed) |
/// | 40 | u32 | `command` ([`ControlCommand`]) |
/// | 44 | u32 | `decision` ([`AckDecision`], for acknowledgements) |
/// | 48 | f64 × 8 | `params` (by command) |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::ControlRequest")]
pub struct ControlRequest {
    /// Common header.
    pub header: MessageHeader,
    /// Chosen by the requester, echoed in the reply.
    pub request_id: u64,
    /// [`ControlCommand`] as its raw value.
    pub command: u32,
    /// [`AckDecision`] as its raw value.
    pub decision: u32,
    /// Command parameters.
    pub params: [f64; 8],
}

/// Whether the controller takes injected faults, and the one pending; stored as `u32` in
/// [`ControlReply::fault_injection`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultInjection {
    /// The rig's configuration does not allow fault injection: `inject-sweep` is refused.
    Off = 0,
    /// Allowed, and none pending.
    Ready = 1,
    /// A sweep is scheduled from [`ControlReply::fault_onset_tick`] (it may be under way).
    Scheduled = 2,
    /// A sweep is armed for the next motion of kind [`ControlReply::fault_motion`].
    Armed = 3,
}

impl FaultInjection {
    /// Decodes a raw `u32`, `None` if unknown.
    pub fn from_raw(raw: u32) -> Option<Self> {
        Some(match raw {
            0 => Self::Off,
            1 => Self::Ready,
            2 => Self::Scheduled,
            3 => Self::Armed,
            _ => return None,
        })
    }
}

/// The delegator's answer and state.
///
/// Layout (`#[repr(C)]`, size 312, align 8):
///
/// | offset | type | field |
/// |---|---|---|
/// | 0 | [`MessageHeader`] | `header` (`tick`: the controller's newest tick) |
/// | 32 | u64 | `request_id` |
/// | 40 | u64 | `task_id` (the accepted or current task, 0 if none) |
/// | 48 | u64 | `halt_alarm_id` |
/// | 56 | u64 | `halt_tick` |
/// | 64 | u64 | `completed_tasks` |
/// | 72 | u32 | `accepted` (1 yes, 0 refused) |
/// | 76 | u32 | `state` (0 idle, 1 running, 2 halted) |
/// | 80 | u32 | `phase` ([`crate::MotionKind`], 0 none) |
/// | 84 | u32 | `step_index` |
/// | 88 | u32 | `step_count` |
/// | 92 | u32 | `halt_reason` (0 none, 1 alarm, 2 dead-man, 3 hardware samples from a foreign publisher, 4 an operator's stop, 5 the controller (re)started and holds the pose it measured, 6 the robot's drives tripped themselves off, 7 the controller stalled past the drives' command watchdog) |
/// | 96 | u32 | `halt_alarm_kind` ([`crate::AlarmKind`], 0 none) |
/// | 100 | u32 | `halt_severity` ([`crate::Severity`], 0 none) |
/// | 104 | f64 | `progress` (of the current motion, 0 to 1) |
/// | 112 | f64 × 5 | `reference` (pose now) |
/// | 152 | u32 | `monitor_alive` (1 the monitor vouches; 0 it does not; 2 a new monitor publishes and waits for `AcceptMonitor`) |
/// | 156 | u32 | `message_len` |
/// | 160 | u8 × 128 | `message` (UTF-8: the refusal reason or a summary) |
/// | 288 | u64 | `ticks_seen` |
/// | 296 | u32 | `fault_injection` ([`FaultInjection`]) |
/// | 300 | u32 | `fault_motion` ([`crate::MotionKind`] an armed sweep waits for, 0 none) |
/// | 304 | u64 | `fault_onset_tick` (a scheduled sweep's first tick, 0 none) |
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("sabir::ControlReply")]
pub struct ControlReply {
    /// Common header.
    pub header: MessageHeader,
    /// The request's id.
    pub request_id: u64,
    /// The task concerned.
    pub task_id: u64,
    /// The alarm that caused the halt.
    pub halt_alarm_id: u64,
    /// Tick of the halt.
    pub halt_tick: u64,
    /// Tasks completed since start.
    pub completed_tasks: u64,
    /// 1 if the command was accepted.
    pub accepted: u32,
    /// Delegator state code.
    pub state: u32,
    /// Current motion kind.
    pub phase: u32,
    /// Index of the current motion.
    pub step_index: u32,
    /// Motions in the task.
    pub step_count: u32,
    /// Halt reason code.
    pub halt_reason: u32,
    /// Kind of the halting alarm.
    pub halt_alarm_kind: u32,
    /// Severity of the halting alarm.
    pub halt_severity: u32,
    /// Progress of the current motion.
    pub progress: f64,
    /// Reference pose now.
    pub reference: [f64; POSE_DIM],
    /// 1 the monitor vouches (fresh, healthy, armed heartbeat from the accepted monitor); 0 it
    /// does not; 2 a new monitor publishes and waits for [`AckDecision::AcceptMonitor`].
    pub monitor_alive: u32,
    /// Valid bytes of `message`.
    pub message_len: u32,
    /// Reason or summary text.
    pub message: [u8; CONTROL_MESSAGE_LEN],
    /// Hardware ticks the controller has processed.
    pub ticks_seen: u64,
    /// [`FaultInjection`] as its raw value: whether injected faults are allowed, and the one
    /// pending (cleared when the task ends).
    pub fault_injection: u32,
    /// The [`crate::MotionKind`] an armed sweep waits for (0 none).
    pub fault_motion: u32,
    /// A scheduled sweep's first tick (0 none).
    pub fault_onset_tick: u64,
}

impl ControlReply {
    /// The message as text.
    pub fn message(&self) -> &str {
        let n = (self.message_len as usize).min(CONTROL_MESSAGE_LEN);
        std::str::from_utf8(&self.message[..n]).unwrap_or("<invalid UTF-8>")
    }

    /// What an operator must see of fault injection, if anything: `None` when it is off; else
    /// that it is on, and the sweep pending.
    pub fn fault_summary(&self) -> Option<String> {
        let kind = crate::MotionKind::from_raw(self.fault_motion);
        match FaultInjection::from_raw(self.fault_injection)? {
            FaultInjection::Off => None,
            FaultInjection::Ready => Some("fault injection on, none pending".to_owned()),
            FaultInjection::Scheduled => Some(format!(
                "FAULT INJECTION: sweep from tick {}",
                self.fault_onset_tick
            )),
            FaultInjection::Armed => Some(match kind {
                Some(k) => format!("FAULT INJECTION: sweep armed for the next {k:?} motion"),
                None => "FAULT INJECTION: sweep armed".to_owned(),
            }),
        }
    }

    /// Sets the message, cut at a character boundary to fit.
    pub fn set_message(&mut self, text: &str) {
        let mut n = text.len().min(CONTROL_MESSAGE_LEN);
        while !text.is_char_boundary(n) {
            n -= 1;
        }
        self.message = [0; CONTROL_MESSAGE_LEN];
        self.message[..n].copy_from_slice(&text.as_bytes()[..n]);
        self.message_len = n as u32;
    }
}

/// The bytes of a plain `#[repr(C)]` payload without padding, as they travel on the operator
/// socket (the same layout as on the iceoryx2 control service).
fn bytes_of<T: Copy, const N: usize>(value: &T) -> [u8; N] {
    const { assert!(std::mem::size_of::<T>() == N) };
    let mut out = [0u8; N];
    // SAFETY: `T` is `Copy`, `#[repr(C)]` and has no padding (the layout tables above and
    // `protocol/tests/layout.rs` hold every offset), so all of its `N` bytes are initialized.
    unsafe {
        std::ptr::copy_nonoverlapping((value as *const T).cast::<u8>(), out.as_mut_ptr(), N);
    }
    out
}

/// The value whose bytes are `bytes`; every bit pattern is a valid value of these payloads
/// (integers, floats and byte arrays only), so the caller validates the header and fields after.
fn from_bytes<T: Copy, const N: usize>(bytes: &[u8; N]) -> T {
    const { assert!(std::mem::size_of::<T>() == N) };
    // SAFETY: `T` consists of integers, floats and byte arrays only, for which every bit pattern
    // is valid, and `bytes` holds exactly `size_of::<T>()` bytes; `read_unaligned` needs no
    // alignment of the source.
    unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
}

/// Bytes of a [`ControlRequest`] on the operator socket.
pub const CONTROL_REQUEST_BYTES: usize = std::mem::size_of::<ControlRequest>();
/// Bytes of a [`ControlReply`] on the operator socket.
pub const CONTROL_REPLY_BYTES: usize = std::mem::size_of::<ControlReply>();

impl ControlRequest {
    /// The request as it is written to the operator socket (native byte order, the layout above).
    pub fn to_bytes(&self) -> [u8; CONTROL_REQUEST_BYTES] {
        bytes_of(self)
    }

    /// A request read from the operator socket; check its header before acting on it.
    pub fn from_bytes(bytes: &[u8; CONTROL_REQUEST_BYTES]) -> Self {
        from_bytes(bytes)
    }
}

impl ControlReply {
    /// The reply as it is written to the operator socket (native byte order, the layout above).
    pub fn to_bytes(&self) -> [u8; CONTROL_REPLY_BYTES] {
        bytes_of(self)
    }

    /// A reply read from the operator socket; check its header before believing it.
    pub fn from_bytes(bytes: &[u8; CONTROL_REPLY_BYTES]) -> Self {
        from_bytes(bytes)
    }
}

#[cfg(test)]
mod wire_tests {
    use super::*;
    use crate::PayloadKind;

    #[test]
    fn requests_and_replies_survive_the_socket_bytes() {
        let request = ControlRequest {
            header: MessageHeader::new(PayloadKind::ControlRequest, 3, 4, 5),
            request_id: 77,
            command: ControlCommand::Acknowledge as u32,
            decision: AckDecision::Retract as u32,
            params: [1.5, -2.0, 0.0, 4.0, 5.0, 6.0, 7.0, f64::MIN_POSITIVE],
        };
        assert_eq!(ControlRequest::from_bytes(&request.to_bytes()), request);
        let bytes = request.to_bytes();
        assert_eq!(
            &bytes[32..40],
            &77u64.to_ne_bytes(),
            "request_id at offset 32"
        );
        assert_eq!(&bytes[44..48], &2u32.to_ne_bytes(), "decision at offset 44");

        let mut reply: ControlReply = ControlReply::from_bytes(&[0; CONTROL_REPLY_BYTES]);
        reply.header = MessageHeader::new(PayloadKind::ControlReply, 9, 0, 1);
        reply.request_id = 77;
        reply.accepted = 1;
        reply.set_message("accepted: ü");
        reply.ticks_seen = u64::MAX;
        let back = ControlReply::from_bytes(&reply.to_bytes());
        assert_eq!(back, reply);
        assert_eq!(back.message(), "accepted: ü");
        assert_eq!(&reply.to_bytes()[288..296], &u64::MAX.to_ne_bytes());
    }
}
