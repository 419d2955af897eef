//! What the bridge puts on Zenoh, as JSON (`application/json`), one object per sample. Key
//! expressions are `sabir/<rig>/<topic>`:
//!
//! | key | when | object |
//! |---|---|---|
//! | `sabir/<rig>/alarm` | every alarm publication the bridge believes | [`alarm`] |
//! | `sabir/<rig>/status` | every monitor status (20 Hz by default) | [`status`] |
//! | `sabir/<rig>/heartbeat` | every tenth monitor heartbeat (10 Hz by default) | [`heartbeat`] |
//! | `sabir/<rig>/plan` | every planned motion | [`plan`] |
//! | `sabir/<rig>/state` | the controller's state at `bridge.state-hz` | [`state`] |
//! | `sabir/<rig>/robot` | the delegator's state, asked for at 10 Hz | [`robot`], [`robot_unreachable`] |
//! | `sabir/<rig>/summary` | queryable: the rig now | [`summary`] |
//! | `sabir/<rig>/incidents`, `.../incidents/<file>` | queryable: the incident files' names; one file's bytes | |
//! | `sabir/<rig>/bridge` | liveliness token, while the bridge runs | |
//!
//! Numbers that are not finite (a NaN score, an infinite threshold) are `null`. Enumerations
//! are lower-case names (`detection`, `critical`, `raised`, `motor_tilt`). `published_mono_ns`
//! (alarms, status) is the rig host's `CLOCK_MONOTONIC` when the monitor published the sample:
//! comparable with clocks of that host only (the latency bench uses it on loopback).

use serde_json::{Value, json};

use sabir_protocol::schema::state_schema;
use sabir_protocol::{
    Alarm, ControlReply, Heartbeat, MonitorStatus, MotionKind, PlannedMotion, SoftwareSample,
};

use crate::view::{
    Authenticity, RigView, cause_name, health_name, kind_name, severity_name, state_name,
};

/// Every key of a rig starts with this, then the rig's name.
pub const ROOT: &str = "sabir";

/// The key of `topic` for rig `rig`.
pub fn key(rig: &str, topic: &str) -> String {
    format!("{ROOT}/{rig}/{topic}")
}

/// A number for JSON: `null` unless finite.
fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn authenticated(a: Authenticity) -> Value {
    match a {
        Authenticity::Verified => json!(true),
        Authenticity::Unchecked => Value::Null,
        Authenticity::Forged => json!(false),
    }
}

/// An alarm: identity, kind, severity, state, ticks, score and threshold, the motor or
/// subsystem it points at, its top variables by name, and whether its tag verified (`null`
/// without a key).
pub fn alarm(rig: &str, a: &Alarm, authenticity: Authenticity) -> Value {
    let schema = state_schema();
    let count = (a.contributor_count as usize).min(a.contributor_index.len());
    let contributors: Vec<Value> = (0..count)
        .map(|k| {
            let i = a.contributor_index[k] as usize;
            json!({
                "variable": schema.get(i).map_or("?", |v| v.name.as_str()),
                "nats": num(a.contributor_nll[k]),
            })
        })
        .collect();
    json!({
        "rig": rig,
        "alarm_id": a.alarm_id,
        "kind": kind_name(a.kind),
        "severity": severity_name(a.severity),
        "state": state_name(a.state),
        "tick": a.header.tick,
        "onset_tick": a.onset_tick,
        "score": num(a.score),
        "threshold": num(a.threshold),
        "cause": cause_name(a.cause),
        "contributors": contributors,
        "horizon_ticks": a.horizon_ticks,
        "lead_time_s": num(a.lead_time_s),
        "predicted_deviation_mm": num(f64::from(a.predicted_deviation_mm)),
        "sequence": a.sequence,
        "authenticated": authenticated(authenticity),
        "published_mono_ns": a.header.mono_ns,
    })
}

/// The names of the alarm kinds set in `bits`.
fn active(bits: u32) -> Vec<&'static str> {
    (0..32)
        .filter(|b| bits & (1 << b) != 0)
        .map(kind_name)
        .collect()
}

/// A monitor status: counters, scores, processing percentiles, latched alarm kinds, the model.
pub fn status(rig: &str, s: &MonitorStatus) -> Value {
    json!({
        "rig": rig,
        "tick": s.header.tick,
        "samples_seen": s.samples_seen,
        "samples_lost": s.samples_lost,
        "invalid_samples": s.invalid_samples,
        "score": num(s.score),
        "threshold": num(s.threshold),
        "prediction_score": num(s.prediction_score),
        "prediction_threshold": num(s.prediction_threshold),
        "proc_p50_ns": s.proc_p50_ns,
        "proc_p99_ns": s.proc_p99_ns,
        "proc_p999_ns": s.proc_p999_ns,
        "proc_max_ns": s.proc_max_ns,
        "active_alarms": active(s.active_alarms),
        "ticks_behind": s.ticks_behind,
        "uptime_ms": s.uptime_ms,
        "published_mono_ns": s.header.mono_ns,
        "model_hash": format!("crc32:{:08x},bytes:{}", s.model_hash >> 32, s.model_hash & 0xFFFF_FFFF),
    })
}

/// A monitor heartbeat: sequence, health, whether it vouches, whether its tag verified.
pub fn heartbeat(rig: &str, h: &Heartbeat, authenticity: Authenticity) -> Value {
    json!({
        "rig": rig,
        "sequence": h.sequence,
        "health": health_name(h.health, h.armed),
        "vouches": h.vouches(),
        "authenticated": authenticated(authenticity),
    })
}

/// A planned motion: task, kind, start tick, poses (x, y, z mm, axis), limits, duration.
pub fn plan(rig: &str, p: &PlannedMotion) -> Value {
    let kind = motion_name(p.motion_kind).unwrap_or_else(|| "unknown".to_owned());
    json!({
        "rig": rig,
        "tick": p.header.tick,
        "task_id": p.task_id,
        "motion_index": p.motion_index,
        "motion_kind": kind,
        "start_tick": p.start_tick,
        "start_pose": p.start_pose.iter().map(|&v| num(v)).collect::<Vec<_>>(),
        "end_pose": p.end_pose.iter().map(|&v| num(v)).collect::<Vec<_>>(),
        "max_speed": num(p.max_speed),
        "duration_s": num(p.duration_s),
    })
}

/// The delegator's state names on the wire, by code.
pub const DELEGATOR_STATES: [&str; 3] = ["idle", "running", "halted"];

/// Whether the delegator trusts the monitor, by its `monitor_alive` code.
pub const MONITOR_TRUST: [&str; 3] = ["not_vouching", "vouches", "new_monitor"];

/// Fault injection on the controller, by its `fault_injection` code ([`sabir_protocol::FaultInjection`]).
pub const FAULT_INJECTION: [&str; 4] = ["off", "ready", "scheduled", "armed"];

/// A motion kind's name on the wire (`insert`, `retract`, ...), `None` for no motion.
pub fn motion_name(raw: u32) -> Option<String> {
    MotionKind::from_raw(raw).map(|k| format!("{k:?}").to_lowercase())
}

/// The delegator's answer to a status request: its state, the task and its motion, the
/// reference pose, whether it trusts the monitor, the halt (`null` unless halted: the reason's
/// code, the alarm that caused it, its kind and severity, the tick), its message and fault
/// injection (`off`, `ready`, a sweep `scheduled` from `onset_tick`, or `armed` for the next
/// motion of kind `armed_for`).
pub fn robot(rig: &str, r: &ControlReply) -> Value {
    let name =
        |names: &[&'static str], code: u32| names.get(code as usize).copied().unwrap_or("unknown");
    let halt = match r.state {
        2 => json!({
            "reason_code": r.halt_reason,
            "alarm_id": r.halt_alarm_id,
            "alarm_kind": kind_name(r.halt_alarm_kind),
            "severity": severity_name(r.halt_severity),
            "tick": r.halt_tick,
        }),
        _ => Value::Null,
    };
    json!({
        "rig": rig,
        "reachable": true,
        "state": name(&DELEGATOR_STATES, r.state),
        "task_id": r.task_id,
        "completed_tasks": r.completed_tasks,
        "motion": motion_name(r.phase),
        "step_index": r.step_index,
        "step_count": r.step_count,
        "progress": num(r.progress),
        "reference_pose": r.reference.iter().map(|&v| num(v)).collect::<Vec<_>>(),
        "monitor": name(&MONITOR_TRUST, r.monitor_alive),
        "halt": halt,
        "message": r.message(),
        "ticks_seen": r.ticks_seen,
        "fault_injection": {
            "state": name(&FAULT_INJECTION, r.fault_injection),
            "armed_for": motion_name(r.fault_motion),
            "onset_tick": r.fault_onset_tick,
        },
    })
}

/// The delegator did not answer the bridge: `reachable` false and why.
pub fn robot_unreachable(rig: &str, why: &str) -> Value {
    json!({ "rig": rig, "reachable": false, "error": why })
}

/// Which ticks of the controller's 2 kHz state a stream at a lower rate passes on.
#[derive(Debug, Clone)]
pub struct Decimator {
    every_ticks: u64,
    next_tick: u64,
}

impl Decimator {
    /// A stream at `hz` of a state published every `period_ns`.
    pub fn new(hz: u32, period_ns: u64) -> Self {
        let period_s = period_ns.max(1) as f64 * 1e-9;
        Self {
            every_ticks: ((1.0 / (f64::from(hz.max(1)) * period_s)).round() as u64).max(1),
            next_tick: 0,
        }
    }

    /// Whether the sample of `tick` is due; a tick that jumped back (a restarted controller)
    /// starts the stream afresh.
    pub fn due(&mut self, tick: u64) -> bool {
        if tick < self.next_tick && self.next_tick - tick <= self.every_ticks {
            return false;
        }
        self.next_tick = tick + self.every_ticks;
        true
    }
}

/// Where the state stream's variables sit in a [`SoftwareSample`], found by name once.
#[derive(Debug, Clone)]
pub struct StateFields {
    phase: Option<usize>,
    tip: [Option<usize>; 3],
    reference: [Option<usize>; 3],
    depths: [Option<usize>; 2],
    force: [Option<usize>; 3],
}

impl StateFields {
    /// Looks the variables up in the state schema (software values follow the 15 hardware
    /// ones).
    pub fn new() -> Self {
        let schema = state_schema();
        let hardware = schema.len() - sabir_protocol::SOFTWARE_SAMPLE_LEN;
        let at = |name: &str| {
            schema
                .iter()
                .position(|v| v.name == name)
                .and_then(|i| i.checked_sub(hardware))
        };
        Self {
            phase: at("phase"),
            tip: ["tip_x", "tip_y", "tip_z"].map(at),
            reference: ["reference_x", "reference_y", "reference_z"].map(at),
            depths: ["depth_from_force", "depth_from_geometry"].map(at),
            force: ["force_x", "force_y", "force_z"].map(at),
        }
    }

    /// One sample of the state stream: the tick, the phase, the tip and its reference (mm),
    /// the two depth estimates (mm), the estimated force (N).
    pub fn state(&self, rig: &str, s: &SoftwareSample) -> Value {
        let v = |i: Option<usize>| {
            i.and_then(|i| s.values.get(i))
                .map_or(Value::Null, |&x| num(x))
        };
        let phase = self
            .phase
            .and_then(|i| s.values.get(i))
            .and_then(|&p| motion_name(p as u32))
            .map_or(Value::Null, Value::String);
        json!({
            "rig": rig,
            "tick": s.header.tick,
            "phase": phase,
            "tip_mm": self.tip.map(v),
            "reference_mm": self.reference.map(v),
            "depth_from_force_mm": v(self.depths[0]),
            "depth_from_geometry_mm": v(self.depths[1]),
            "force_n": self.force.map(v),
        })
    }
}

impl Default for StateFields {
    fn default() -> Self {
        Self::new()
    }
}

/// The rig now, for the fleet listing: whether the monitor vouches, its health, counters, the
/// alarms raised since the bridge started, and the newest alarm.
pub fn summary(rig: &str, v: &RigView, now_ns: u64) -> Value {
    let status = v.fresh_status(now_ns);
    let last = v.last_alarm.as_ref().map(|(a, _)| {
        json!({
            "alarm_id": a.alarm_id,
            "kind": kind_name(a.kind),
            "state": state_name(a.state),
            "severity": severity_name(a.severity),
            "cause": cause_name(a.cause),
            "tick": a.header.tick,
        })
    });
    json!({
        "rig": rig,
        "monitor_up": v.monitor_vouches(now_ns),
        "health": v.fresh_heartbeat(now_ns).map(|h| health_name(h.heartbeat.health, h.heartbeat.armed)),
        "tick": status.map(|s| s.header.tick),
        "samples_seen": status.map(|s| s.samples_seen),
        "samples_lost": status.map(|s| s.samples_lost),
        "invalid_samples": status.map(|s| s.invalid_samples),
        "proc_p99_ns": status.map(|s| s.proc_p99_ns),
        "alarms_raised": v.raised.values().sum::<u64>(),
        "last_alarm": last,
    })
}
