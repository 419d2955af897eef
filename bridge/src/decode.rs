//! The inverse of [`crate::wire`]: a remote client's way from the JSON a bridge published back
//! to the payloads the rig's own processes exchange, so a remote view (the console with
//! `--zenoh`) draws from the same types as a local one.
//!
//! What the wire leaves out comes back neutral: no MAC or boot nonce (an alarm or heartbeat
//! from the network was judged by the rig's bridge, which drops what does not verify, and says
//! `authenticated`), no simulation time, the status's prediction lead and refresh as NaN and 0.
//! Names are mapped back through the same functions that wrote them, so the two cannot drift;
//! an object that misses a field or names a value no encoder writes is a [`Malformed`] that
//! says which topic and which field.

use serde_json::Value;

use sabir_protocol::schema::state_schema;
use sabir_protocol::{
    ALARM_CONTRIBUTORS, Alarm, CONTROL_REPLY_BYTES, Component, ControlReply, Health, Heartbeat,
    MessageHeader, MonitorStatus, PayloadKind, auth::MAC_LEN,
};

use crate::view::{cause_name, health_name, kind_name, severity_name, state_name};
use crate::wire::{DELEGATOR_STATES, FAULT_INJECTION, MONITOR_TRUST, motion_name};

/// An object a bridge would not have published: which topic, which field, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("a {topic} object from the network: field `{field}` {problem}")]
pub struct Malformed {
    /// The topic (`alarm`, `status`, `heartbeat`, `state`, `robot`).
    pub topic: &'static str,
    /// The field at fault.
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
}

/// Reads the fields of one object of one topic, naming the field at fault when one is wrong.
struct Fields<'a> {
    topic: &'static str,
    v: &'a Value,
}

impl<'a> Fields<'a> {
    fn malformed(&self, field: &str, problem: &str) -> Malformed {
        Malformed {
            topic: self.topic,
            field: field.to_owned(),
            problem: problem.to_owned(),
        }
    }

    fn u64(&self, field: &str) -> Result<u64, Malformed> {
        self.v[field]
            .as_u64()
            .ok_or_else(|| self.malformed(field, "is not a whole number"))
    }

    fn u32(&self, field: &str) -> Result<u32, Malformed> {
        u32::try_from(self.u64(field)?).map_err(|_| self.malformed(field, "is out of range"))
    }

    /// A number, `null` read as NaN (the wire's way of writing a value that is not finite).
    fn f64(&self, field: &str) -> Result<f64, Malformed> {
        match &self.v[field] {
            Value::Null => Ok(f64::NAN),
            v => v
                .as_f64()
                .ok_or_else(|| self.malformed(field, "is not a number")),
        }
    }

    fn str(&self, field: &str) -> Result<&'a str, Malformed> {
        self.v[field]
            .as_str()
            .ok_or_else(|| self.malformed(field, "is not a string"))
    }

    /// The position in `names` of the field's string.
    fn named(&self, field: &str, names: &[&str]) -> Result<u32, Malformed> {
        let name = self.str(field)?;
        names
            .iter()
            .position(|n| *n == name)
            .map(|p| p as u32)
            .ok_or_else(|| self.malformed(field, &format!("names no known value ({name:?})")))
    }

    /// The code among `0..limit` whose name `name_of` gives is the field's.
    fn code(
        &self,
        field: &str,
        limit: u32,
        name_of: impl Fn(u32) -> String,
    ) -> Result<u32, Malformed> {
        let name = self.str(field)?;
        (0..limit)
            .find(|&c| name_of(c) == name)
            .ok_or_else(|| self.malformed(field, &format!("names no known value ({name:?})")))
    }

    /// `n` numbers of an array field (`null` as NaN).
    fn numbers<const N: usize>(&self, field: &str) -> Result<[f64; N], Malformed> {
        let a = self.v[field]
            .as_array()
            .filter(|a| a.len() == N)
            .ok_or_else(|| self.malformed(field, &format!("is not an array of {N}")))?;
        let mut out = [f64::NAN; N];
        for (o, x) in out.iter_mut().zip(a) {
            *o = match x {
                Value::Null => f64::NAN,
                x => x
                    .as_f64()
                    .ok_or_else(|| self.malformed(field, "holds something not a number"))?,
            };
        }
        Ok(out)
    }
}

/// Codes tried when a name is mapped back (every enumeration of ours is far smaller).
const CODES: u32 = 256;

/// An alarm object of [`crate::wire::alarm`].
pub fn alarm(v: &Value) -> Result<Alarm, Malformed> {
    let f = Fields { topic: "alarm", v };
    let schema = state_schema();
    let mut contributor_index = [0u16; ALARM_CONTRIBUTORS];
    let mut contributor_nll = [0.0; ALARM_CONTRIBUTORS];
    let listed = v["contributors"]
        .as_array()
        .ok_or_else(|| f.malformed("contributors", "is not an array"))?;
    if listed.len() > ALARM_CONTRIBUTORS {
        return Err(f.malformed(
            "contributors",
            &format!("lists more than {ALARM_CONTRIBUTORS}"),
        ));
    }
    for (k, c) in listed.iter().enumerate() {
        let name = c["variable"].as_str().unwrap_or("");
        let index = schema
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| f.malformed("contributors", &format!("names no variable {name:?}")))?;
        contributor_index[k] = index as u16;
        contributor_nll[k] = Fields {
            topic: "alarm",
            v: c,
        }
        .f64("nats")?;
    }
    let tick = f.u64("tick")?;
    Ok(Alarm {
        header: MessageHeader::new(PayloadKind::Alarm, tick, 0, f.u64("published_mono_ns")?),
        alarm_id: f.u64("alarm_id")?,
        onset_tick: f.u64("onset_tick")?,
        kind: f.code("kind", CODES, |c| kind_name(c).to_owned())?,
        severity: f.code("severity", CODES, |c| severity_name(c).to_owned())?,
        state: f.code("state", CODES, |c| state_name(c).to_owned())?,
        horizon_ticks: f.u32("horizon_ticks")?,
        score: f.f64("score")?,
        threshold: f.f64("threshold")?,
        lead_time_s: f.f64("lead_time_s")?,
        contributor_index,
        contributor_count: listed.len() as u32,
        predicted_deviation_mm: f.f64("predicted_deviation_mm")? as f32,
        contributor_nll,
        cause: f.code("cause", CODES, cause_name)?,
        reserved: 0,
        sequence: f.u64("sequence")?,
        boot_nonce: 0,
        mac: [0; MAC_LEN],
    })
}

/// A status object of [`crate::wire::status`].
pub fn status(v: &Value) -> Result<MonitorStatus, Malformed> {
    let f = Fields { topic: "status", v };
    let mut active_alarms = 0u32;
    let names = v["active_alarms"]
        .as_array()
        .ok_or_else(|| f.malformed("active_alarms", "is not an array"))?;
    for n in names {
        let name = n.as_str().unwrap_or("");
        let bit = (0..32)
            .find(|&b| kind_name(b) == name)
            .ok_or_else(|| f.malformed("active_alarms", &format!("names no kind {name:?}")))?;
        active_alarms |= 1 << bit;
    }
    let hash = f.str("model_hash")?;
    let model_hash = hash
        .strip_prefix("crc32:")
        .and_then(|h| h.split_once(",bytes:"))
        .and_then(|(crc, bytes)| {
            Some((u64::from_str_radix(crc, 16).ok()? << 32) | bytes.parse::<u64>().ok()?)
        })
        .ok_or_else(|| f.malformed("model_hash", "is not crc32:<hex>,bytes:<n>"))?;
    Ok(MonitorStatus {
        header: MessageHeader::new(
            PayloadKind::Status,
            f.u64("tick")?,
            0,
            f.u64("published_mono_ns")?,
        ),
        samples_seen: f.u64("samples_seen")?,
        samples_lost: f.u64("samples_lost")?,
        invalid_samples: f.u64("invalid_samples")?,
        model_hash,
        score: f.f64("score")?,
        threshold: f.f64("threshold")?,
        prediction_score: f.f64("prediction_score")?,
        prediction_threshold: f.f64("prediction_threshold")?,
        prediction_lead_s: f64::NAN,
        prediction_refresh_s: 0.0,
        proc_p50_ns: f.u32("proc_p50_ns")?,
        proc_p99_ns: f.u32("proc_p99_ns")?,
        proc_p999_ns: f.u32("proc_p999_ns")?,
        proc_max_ns: f.u32("proc_max_ns")?,
        active_alarms,
        reserved: 0,
        ticks_behind: f.u64("ticks_behind")?,
        uptime_ms: f.u64("uptime_ms")?,
    })
}

/// A heartbeat object of [`crate::wire::heartbeat`].
pub fn heartbeat(v: &Value) -> Result<Heartbeat, Malformed> {
    let f = Fields {
        topic: "heartbeat",
        v,
    };
    let name = f.str("health")?;
    let (health, armed) = [
        (Health::Ok, 1),
        (Health::Ok, 0),
        (Health::Degraded, 0),
        (Health::Stopping, 0),
    ]
    .into_iter()
    .map(|(h, a)| (h as u32, a))
    .find(|&(h, a)| health_name(h, a) == name)
    .ok_or_else(|| f.malformed("health", &format!("names no known health ({name:?})")))?;
    Ok(Heartbeat {
        header: MessageHeader::new(PayloadKind::Heartbeat, 0, 0, 0),
        sequence: f.u64("sequence")?,
        component: Component::Monitor as u32,
        health,
        pid: 0,
        armed,
        boot_nonce: 0,
        mac: [0; MAC_LEN],
    })
}

/// The needle part of a state object of [`crate::wire::StateFields::state`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeedleState {
    /// The controller's tick.
    pub tick: u64,
    /// Tip position, mm (NaN where the wire had `null`).
    pub tip_mm: [f64; 3],
    /// Estimated force on the needle, N.
    pub force_n: [f64; 3],
    /// Depth past the entry by the geometry, mm.
    pub depth_from_geometry_mm: f64,
}

/// A state object's needle.
pub fn state(v: &Value) -> Result<NeedleState, Malformed> {
    let f = Fields { topic: "state", v };
    Ok(NeedleState {
        tick: f.u64("tick")?,
        tip_mm: f.numbers("tip_mm")?,
        force_n: f.numbers("force_n")?,
        depth_from_geometry_mm: f.f64("depth_from_geometry_mm")?,
    })
}

/// What a robot object says: the delegator's answer, or why the bridge had none.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotSeen {
    /// The delegator's state (its answer to a status request on the rig).
    Answer(Box<ControlReply>),
    /// The bridge could not reach the delegator, and why.
    Unreachable(String),
}

/// A robot object of [`crate::wire::robot`] or [`crate::wire::robot_unreachable`].
pub fn robot(v: &Value) -> Result<RobotSeen, Malformed> {
    let f = Fields { topic: "robot", v };
    match v["reachable"].as_bool() {
        Some(true) => {}
        Some(false) => return Ok(RobotSeen::Unreachable(f.str("error")?.to_owned())),
        None => return Err(f.malformed("reachable", "is not true or false")),
    }
    let mut r = ControlReply::from_bytes(&[0; CONTROL_REPLY_BYTES]);
    r.header = MessageHeader::new(PayloadKind::ControlReply, f.u64("ticks_seen")?, 0, 0);
    r.accepted = 1;
    r.state = f.named("state", &DELEGATOR_STATES)?;
    r.task_id = f.u64("task_id")?;
    r.completed_tasks = f.u64("completed_tasks")?;
    r.phase = match &v["motion"] {
        Value::Null => u32::MAX,
        _ => f.code("motion", CODES, |c| motion_name(c).unwrap_or_default())?,
    };
    r.step_index = f.u32("step_index")?;
    r.step_count = f.u32("step_count")?;
    r.progress = f.f64("progress")?;
    r.reference = f.numbers("reference_pose")?;
    r.monitor_alive = f.named("monitor", &MONITOR_TRUST)?;
    r.ticks_seen = f.u64("ticks_seen")?;
    if !v["halt"].is_null() {
        let h = Fields {
            topic: "robot",
            v: &v["halt"],
        };
        r.halt_reason = h.u32("reason_code")?;
        r.halt_alarm_id = h.u64("alarm_id")?;
        r.halt_alarm_kind = h.code("alarm_kind", CODES, |c| kind_name(c).to_owned())?;
        r.halt_severity = h.code("severity", CODES, |c| severity_name(c).to_owned())?;
        r.halt_tick = h.u64("tick")?;
    }
    let fault = Fields {
        topic: "robot",
        v: &v["fault_injection"],
    };
    r.fault_injection = fault.named("state", &FAULT_INJECTION)?;
    r.fault_motion = match &v["fault_injection"]["armed_for"] {
        Value::Null => 0,
        _ => fault.code("armed_for", CODES, |c| motion_name(c).unwrap_or_default())?,
    };
    r.fault_onset_tick = fault.u64("onset_tick")?;
    r.set_message(f.str("message")?);
    Ok(RobotSeen::Answer(Box::new(r)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::view::Authenticity;
    use crate::wire;
    use sabir_protocol::{AlarmKind, AlarmState, Cause, MotionKind, Severity};

    fn an_alarm() -> Alarm {
        let schema = state_schema();
        let idx = |n: &str| schema.iter().position(|v| v.name == n).unwrap() as u16;
        let mut a = Alarm {
            header: MessageHeader::new(PayloadKind::Alarm, 25_829, 0, 123_456),
            alarm_id: 7,
            onset_tick: 25_812,
            kind: AlarmKind::Detection as u32,
            severity: Severity::Critical as u32,
            state: AlarmState::Raised as u32,
            horizon_ticks: 40,
            score: -531.5,
            threshold: -600.0,
            lead_time_s: f64::NAN,
            contributor_index: [0; ALARM_CONTRIBUTORS],
            contributor_count: 2,
            predicted_deviation_mm: 1.5,
            contributor_nll: [0.0; ALARM_CONTRIBUTORS],
            cause: Cause::MotorRear1 as u32,
            reserved: 0,
            sequence: 9,
            boot_nonce: 0,
            mac: [0; MAC_LEN],
        };
        a.contributor_index[..2]
            .copy_from_slice(&[idx("motor_position_rear1"), idx("innovation_rear1")]);
        a.contributor_nll[..2].copy_from_slice(&[52.25, 21.75]);
        a
    }

    #[test]
    fn an_alarm_comes_back_as_it_went_out() {
        let a = an_alarm();
        let back = alarm(&wire::alarm("rig-a", &a, Authenticity::Verified)).unwrap();
        // NaN is not equal to itself: compare it apart.
        assert!(back.lead_time_s.is_nan());
        let (mut a2, mut back2) = (a, back);
        a2.lead_time_s = 0.0;
        back2.lead_time_s = 0.0;
        assert_eq!(back2, a2);
    }

    #[test]
    fn a_status_comes_back_with_its_counters_kinds_and_model() {
        let mut s = MonitorStatus {
            header: MessageHeader::new(PayloadKind::Status, 48_000, 0, 99),
            samples_seen: 48_000,
            samples_lost: 2,
            invalid_samples: 1,
            model_hash: (0xdead_beef << 32) | 123_456,
            score: -640.0,
            threshold: f64::INFINITY,
            prediction_score: -12.0,
            prediction_threshold: -1.3,
            prediction_lead_s: f64::NAN,
            prediction_refresh_s: 0.0,
            proc_p50_ns: 2_000,
            proc_p99_ns: 9_000,
            proc_p999_ns: 30_000,
            proc_max_ns: 400_000,
            active_alarms: (1 << AlarmKind::Detection as u32) | (1 << AlarmKind::StaleInput as u32),
            reserved: 0,
            ticks_behind: 3,
            uptime_ms: 24_000,
        };
        let mut back = status(&wire::status("rig-a", &s)).unwrap();
        // An infinite threshold is written `null` and read as NaN: not finite either way.
        assert!(back.threshold.is_nan());
        assert!(back.prediction_lead_s.is_nan());
        back.threshold = s.threshold;
        back.prediction_lead_s = 0.0;
        s.prediction_lead_s = 0.0;
        assert_eq!(back, s);
    }

    #[test]
    fn a_heartbeat_keeps_whether_it_vouches() {
        for (health, armed) in [(Health::Ok, 1), (Health::Ok, 0), (Health::Degraded, 0)] {
            let h = Heartbeat {
                header: MessageHeader::new(PayloadKind::Heartbeat, 0, 0, 0),
                sequence: 5,
                component: Component::Monitor as u32,
                health: health as u32,
                pid: 0,
                armed,
                boot_nonce: 0,
                mac: [0; MAC_LEN],
            };
            let back = heartbeat(&wire::heartbeat("rig-a", &h, Authenticity::Verified)).unwrap();
            assert_eq!(back, h);
            assert_eq!(back.vouches(), h.vouches());
        }
    }

    #[test]
    fn a_halted_delegator_comes_back_with_its_halt_and_message() {
        let mut r = ControlReply::from_bytes(&[0; CONTROL_REPLY_BYTES]);
        r.header = MessageHeader::new(PayloadKind::ControlReply, 25_900, 0, 0);
        r.accepted = 1;
        r.state = 2;
        r.task_id = 3;
        r.completed_tasks = 1;
        r.phase = MotionKind::Insert as u32;
        r.step_index = 4;
        r.step_count = 8;
        r.progress = 0.5;
        r.reference = [103.25, 1.0, -1.0, 0.02, 0.0];
        r.monitor_alive = 1;
        r.halt_reason = 1;
        r.halt_alarm_id = 7;
        r.halt_alarm_kind = AlarmKind::Detection as u32;
        r.halt_severity = Severity::Critical as u32;
        r.halt_tick = 25_830;
        r.ticks_seen = 25_900;
        r.fault_injection = sabir_protocol::FaultInjection::Armed as u32;
        r.fault_motion = MotionKind::Insert as u32;
        r.set_message("halted at tick 25830: Critical Detection alarm #7");
        let RobotSeen::Answer(back) = robot(&wire::robot("rig-a", &r)).unwrap() else {
            panic!("a reachable delegator read as unreachable");
        };
        assert_eq!(*back, r);
        assert_eq!(
            robot(&wire::robot_unreachable("rig-a", "no reply within 300 ms")).unwrap(),
            RobotSeen::Unreachable("no reply within 300 ms".into())
        );
    }

    #[test]
    fn a_wrong_field_is_named() {
        let mut v = wire::alarm("rig-a", &an_alarm(), Authenticity::Verified);
        v["kind"] = "tremor".into();
        let e = alarm(&v).unwrap_err();
        assert_eq!((e.topic, e.field.as_str()), ("alarm", "kind"));
        assert!(e.to_string().contains("\"tremor\""), "{e}");
        let mut v = wire::alarm("rig-a", &an_alarm(), Authenticity::Verified);
        v.as_object_mut().unwrap().remove("onset_tick");
        assert_eq!(alarm(&v).unwrap_err().field, "onset_tick");
        let e = robot(&serde_json::json!({"rig": "rig-a"})).unwrap_err();
        assert_eq!(e.field, "reachable");
    }
}
