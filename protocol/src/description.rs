//! A machine-readable description of the wire protocol, generated from the Rust types: every
//! payload (iceoryx2 type name, size, alignment, each field's offset, type and count), every
//! enum's values, the service names and which payload each carries, the constants, and the state
//! vector (index, name, group, unit, where the value comes from). `protocol/protocol.json` is
//! this description as committed; `tests/description.rs` regenerates it and fails when the two
//! differ (`SABIR_BLESS=1` rewrites the file). A client in another language (the Python watcher)
//! loads it instead of copying constants by hand.
//!
//! The compiler checks the listing: each payload's field list is a destructuring pattern without
//! `..` (a field missing from the list does not compile) and each declared type is checked
//! against the field's; each enum's list is an exhaustive `match`.

use std::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use serde_json::{Value, json};

use crate::schema::{Group, HARDWARE_LEN, state_schema};
use crate::*;

/// One field of a payload.
fn field(name: &str, offset: usize, ty: &str, count: usize) -> Value {
    json!({ "name": name, "offset": offset, "type": ty, "count": count })
}

/// The scalar element type of a field type written as `T` or `[T; N]`, and N.
fn element(ty: &str) -> (String, usize) {
    let t = ty.replace(' ', "");
    if let Some(inner) = t.strip_prefix('[').and_then(|t| t.strip_suffix(']')) {
        let (elem, n) = inner.split_once(';').expect("an array type has a length");
        let count = match n {
            "NUM_JOINTS" => NUM_JOINTS,
            "POSE_DIM" => POSE_DIM,
            "ALARM_CONTRIBUTORS" => ALARM_CONTRIBUTORS,
            "SOFTWARE_SAMPLE_LEN" => SOFTWARE_SAMPLE_LEN,
            "CONTROL_MESSAGE_LEN" => CONTROL_MESSAGE_LEN,
            other => other
                .parse()
                .expect("an array length is a known constant or a number"),
        };
        (elem.to_owned(), count)
    } else {
        (t, 1)
    }
}

macro_rules! payload {
    ($ty:ident { $($field:ident : $fty:ty),* $(,)? }) => {{
        #[allow(dead_code, clippy::needless_borrow)]
        fn _every_field_with_its_type(v: &$ty) {
            let $ty { $($field: _),* } = v;
            $(let _: &$fty = &v.$field;)*
        }
        // SAFETY: `type_name` only returns the static name the derive macro gave the type.
        let type_name = unsafe { <$ty as ZeroCopySend>::type_name() };
        let fields = vec![$({
            let (elem, count) = element(stringify!($fty));
            field(stringify!($field), offset_of!($ty, $field), &elem, count)
        }),*];
        (stringify!($ty), json!({
            "type_name": type_name,
            "size": size_of::<$ty>(),
            "align": align_of::<$ty>(),
            "fields": fields,
        }))
    }};
}

macro_rules! enumeration {
    ($ty:ident : $repr:ty { $($variant:ident),* $(,)? }) => {{
        #[allow(dead_code)]
        fn _every_variant(v: $ty) {
            match v { $($ty::$variant => {}),* }
        }
        let values: serde_json::Map<String, Value> = [$(
            (stringify!($variant).to_owned(), json!($ty::$variant as $repr)),
        )*].into_iter().collect();
        (stringify!($ty), json!({ "repr": stringify!($repr), "values": values }))
    }};
}

/// Every payload, by Rust name.
fn payloads() -> serde_json::Map<String, Value> {
    [
        payload!(MessageHeader {
            version: u16,
            kind: u16,
            flags: u32,
            tick: u64,
            sim_time_ns: u64,
            mono_ns: u64
        }),
        payload!(HardwareSample {
            header: MessageHeader,
            joint_position: [f64; NUM_JOINTS],
            joint_speed: [f64; NUM_JOINTS],
            motor_torque: [f64; NUM_JOINTS],
            applied_command_tick: u64,
            late_commands: u32,
            deadline_misses: u32,
        }),
        payload!(MotorCommand {
            header: MessageHeader,
            voltage: [f64; NUM_JOINTS],
            enable: u32,
            reserved: u32
        }),
        payload!(SoftwareSample {
            header: MessageHeader,
            values: [f64; SOFTWARE_SAMPLE_LEN]
        }),
        payload!(PlannedMotion {
            header: MessageHeader,
            task_id: u64,
            motion_index: u32,
            motion_kind: u32,
            start_tick: u64,
            start_pose: [f64; POSE_DIM],
            end_pose: [f64; POSE_DIM],
            max_speed: f64,
            max_accel: f64,
            max_angular_speed: f64,
            duration_s: f64,
        }),
        payload!(Alarm {
            header: MessageHeader,
            alarm_id: u64,
            onset_tick: u64,
            kind: u32,
            severity: u32,
            state: u32,
            horizon_ticks: u32,
            score: f64,
            threshold: f64,
            lead_time_s: f64,
            contributor_index: [u16; ALARM_CONTRIBUTORS],
            contributor_count: u32,
            predicted_deviation_mm: f32,
            contributor_nll: [f64; ALARM_CONTRIBUTORS],
            cause: u32,
            reserved: u32,
            sequence: u64,
            boot_nonce: u64,
            mac: [u8; 32],
        }),
        payload!(MonitorStatus {
            header: MessageHeader,
            samples_seen: u64,
            samples_lost: u64,
            invalid_samples: u64,
            model_hash: u64,
            score: f64,
            threshold: f64,
            prediction_score: f64,
            prediction_threshold: f64,
            prediction_lead_s: f64,
            prediction_refresh_s: f64,
            proc_p50_ns: u32,
            proc_p99_ns: u32,
            proc_p999_ns: u32,
            proc_max_ns: u32,
            active_alarms: u32,
            reserved: u32,
            ticks_behind: u64,
            uptime_ms: u64,
        }),
        payload!(Heartbeat {
            header: MessageHeader,
            sequence: u64,
            component: u32,
            health: u32,
            pid: u32,
            armed: u32,
            boot_nonce: u64,
            mac: [u8; 32],
        }),
        payload!(ControlRequest {
            header: MessageHeader,
            request_id: u64,
            command: u32,
            decision: u32,
            params: [f64; 8]
        }),
        payload!(ControlReply {
            header: MessageHeader,
            request_id: u64,
            task_id: u64,
            halt_alarm_id: u64,
            halt_tick: u64,
            completed_tasks: u64,
            accepted: u32,
            state: u32,
            phase: u32,
            step_index: u32,
            step_count: u32,
            halt_reason: u32,
            halt_alarm_kind: u32,
            halt_severity: u32,
            progress: f64,
            reference: [f64; POSE_DIM],
            monitor_alive: u32,
            message_len: u32,
            message: [u8; CONTROL_MESSAGE_LEN],
            ticks_seen: u64,
            fault_injection: u32,
            fault_motion: u32,
            fault_onset_tick: u64,
        }),
        payload!(FaultRequest {
            header: MessageHeader,
            request_id: u64,
            onset_tick: u64,
            duration_ticks: u64,
            fault_kind: u32,
            motor: u32,
            mode: u32,
            reserved: u32,
            magnitude: f64,
        }),
        payload!(FaultReply {
            header: MessageHeader,
            request_id: u64,
            onset_tick: u64,
            status: u32,
            reserved: u32
        }),
        payload!(PlantTruth {
            header: MessageHeader,
            joint_angle: [f64; NUM_JOINTS],
            tip_position: [f64; 3],
            needle_axis: [f64; 3],
            tissue_force: [f64; 3],
            tissue_moment: [f64; 3],
            inserted_length: [f64; 2],
            punctured: u32,
            active_faults: u32,
            first_fault_onset_tick: u64,
            first_fault_kind: u32,
            fault_limited: u32,
            contact_force: [f64; 2],
        }),
    ]
    .into_iter()
    .map(|(name, v)| (name.to_owned(), v))
    .collect()
}

/// Every enum carried in a payload field, by Rust name.
fn enums() -> serde_json::Map<String, Value> {
    [
        enumeration!(PayloadKind: u16 {
            Hardware, MotorCommand, Software, Plan, Alarm, Status, Heartbeat, FaultRequest, FaultReply,
            Truth, ControlRequest, ControlReply,
        }),
        enumeration!(AlarmKind: u32 {
            Detection, Prediction, StaleInput, InvalidSample, ModelMismatch, MonitorOverload, OutsideEnvelope,
        }),
        enumeration!(Severity: u32 { Info, Warning, Critical }),
        enumeration!(Cause: u32 {
            Unexplained, MotorFront1, MotorFront2, MotorRear1, MotorRear2, MotorTilt, Kinematics,
            CartesianLoop, NeedleTissue, Plan, Drives,
        }),
        enumeration!(AlarmState: u32 { Raised, Updated, Cleared }),
        enumeration!(Component: u32 { Plant, Controller, Monitor }),
        enumeration!(Health: u32 { Ok, Degraded, Stopping }),
        enumeration!(MotionKind: u32 { Ready, Align, Approach, Insert, Hold, Retract, Home, Move }),
        enumeration!(ControlCommand: u32 { Insert, Move, Home, Acknowledge, Status, InjectSweep, Stop }),
        enumeration!(AckDecision: u32 { Resume, Retract, Abort, AcceptMonitor }),
        enumeration!(FaultInjection: u32 { Off, Ready, Scheduled, Armed }),
        enumeration!(FaultKind: u32 { EncoderFailure, TendonSlip, TorqueSaturation, NoiseBurst, CorruptSample, ClearAll }),
        enumeration!(FaultStatus: u32 {
            Accepted, UnknownKind, BadMotor, BadMagnitude, BadMode, OnsetInPast, TooManyFaults, BadHeader,
        }),
    ]
    .into_iter()
    .map(|(name, v)| (name.to_owned(), v))
    .collect()
}

/// Which payload (or request and response) each service carries, and whether an event service
/// of the same name signals new samples.
fn services() -> Vec<Value> {
    Topic::ALL
        .iter()
        .map(|&t| {
            let (pattern, payload, event) = match t {
                Topic::Hardware => ("publish_subscribe", json!("HardwareSample"), true),
                Topic::Command => ("publish_subscribe", json!("MotorCommand"), true),
                Topic::Software => ("publish_subscribe", json!("SoftwareSample"), true),
                Topic::Plan => ("publish_subscribe", json!("PlannedMotion"), false),
                Topic::Alarm => ("publish_subscribe", json!("Alarm"), true),
                Topic::Status => ("publish_subscribe", json!("MonitorStatus"), false),
                Topic::MonitorHeartbeat => ("publish_subscribe", json!("Heartbeat"), false),
                Topic::Truth => ("publish_subscribe", json!("PlantTruth"), false),
                Topic::FaultInjection => (
                    "request_response",
                    json!({ "request": "FaultRequest", "response": "FaultReply" }),
                    false,
                ),
                Topic::Control => (
                    "request_response",
                    json!({ "request": "ControlRequest", "response": "ControlReply" }),
                    false,
                ),
            };
            json!({
                "name": format!("<prefix>/{}", t.suffix()),
                "pattern": pattern,
                "payload": payload,
                "event": event,
            })
        })
        .collect()
}

/// The state vector, index by index, with where each value comes from.
fn state_vector() -> Vec<Value> {
    const HARDWARE_FIELDS: [&str; 3] = ["joint_position", "joint_speed", "motor_torque"];
    state_schema()
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let source = if i < HARDWARE_LEN {
                format!(
                    "HardwareSample.{}[{}]",
                    HARDWARE_FIELDS[i / NUM_JOINTS],
                    i % NUM_JOINTS
                )
            } else {
                format!("SoftwareSample.values[{}]", i - HARDWARE_LEN)
            };
            json!({
                "index": i,
                "name": v.name,
                "group": match v.group {
                    Group::Parameter => "parameter",
                    Group::Software => "software",
                    Group::Hardware => "hardware",
                },
                "unit": v.unit,
                "cause": format!("{:?}", crate::cause::cause_of(i)),
                "source": source,
                "doc": v.doc,
            })
        })
        .collect()
}

/// The whole description (what `protocol/protocol.json` holds).
pub fn describe() -> Value {
    json!({
        "about": "SABiR wire protocol over iceoryx2 (generated from the Rust types by sabir_protocol::description; do not edit by hand)",
        "protocol_version": PROTOCOL_VERSION,
        "byte_order": "little-endian",
        "constants": {
            "NUM_JOINTS": NUM_JOINTS,
            "POSE_DIM": POSE_DIM,
            "TICK_NS_DEFAULT": TICK_NS,
            "ALARM_CONTRIBUTORS": ALARM_CONTRIBUTORS,
            "SOFTWARE_SAMPLE_LEN": SOFTWARE_SAMPLE_LEN,
            "STATE_LEN": crate::schema::STATE_LEN,
            "HARDWARE_LEN": HARDWARE_LEN,
            "CONTROL_MESSAGE_LEN": CONTROL_MESSAGE_LEN,
            "HW_FLAG_LOCKSTEP": HW_FLAG_LOCKSTEP,
            "HW_FLAG_DRIVES_TRIPPED": HW_FLAG_DRIVES_TRIPPED,
            "NO_COMMAND": NO_COMMAND,
            "ONSET_NEXT_TICK": ONSET_NEXT_TICK,
        },
        "services": services(),
        "payloads": payloads(),
        "enums": enums(),
        "state_vector": state_vector(),
    })
}

/// The description as the committed file holds it: pretty JSON with a final newline.
pub fn describe_json() -> String {
    let mut s = serde_json::to_string_pretty(&describe()).expect("a JSON value serializes");
    s.push('\n');
    s
}
