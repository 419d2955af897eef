//! Fixed payloads and console states, for the rendering tests and the unit tests: the screens in
//! `console/tests/screens/` are drawn from these.

use sabir_protocol::{
    ALARM_CONTRIBUTORS, Alarm, AlarmKind, AlarmState, CONTROL_REPLY_BYTES, ControlReply, Health,
    Heartbeat, MessageHeader, MonitorStatus, MotionKind, PayloadKind, Severity,
};

use crate::state::{ConsoleState, EntryLine, Needle};

/// A detection alarm `id` in `state` at `tick`, no contributors.
pub fn alarm(id: u64, state: AlarmState, tick: u64) -> Alarm {
    Alarm {
        header: MessageHeader::new(PayloadKind::Alarm, tick, 0, 0),
        alarm_id: id,
        onset_tick: tick.saturating_sub(20),
        kind: AlarmKind::Detection as u32,
        severity: Severity::Critical as u32,
        state: state as u32,
        horizon_ticks: 0,
        score: -540.0,
        threshold: -600.0,
        lead_time_s: f64::NAN,
        contributor_index: [0; ALARM_CONTRIBUTORS],
        contributor_count: 0,
        predicted_deviation_mm: f32::NAN,
        contributor_nll: [0.0; ALARM_CONTRIBUTORS],
        cause: 0,
        reserved: 0,
        sequence: id,
        boot_nonce: 7,
        mac: [0; sabir_protocol::auth::MAC_LEN],
    }
}

/// A monitor status with smoothed `score` against a threshold of −600.
pub fn status(score: f64) -> MonitorStatus {
    MonitorStatus {
        header: MessageHeader::new(PayloadKind::Status, 0, 0, 0),
        samples_seen: 48_000,
        samples_lost: 0,
        invalid_samples: 0,
        model_hash: 0,
        score,
        threshold: -600.0,
        prediction_score: -12.0,
        prediction_threshold: -1.3,
        prediction_lead_s: f64::NAN,
        prediction_refresh_s: 0.005,
        proc_p50_ns: 2_000,
        proc_p99_ns: 9_000,
        proc_p999_ns: 30_000,
        proc_max_ns: 400_000,
        active_alarms: 0,
        reserved: 0,
        ticks_behind: 0,
        uptime_ms: 24_000,
    }
}

/// A monitor heartbeat, armed or not.
pub fn heartbeat(armed: bool) -> Heartbeat {
    Heartbeat {
        header: MessageHeader::new(PayloadKind::Heartbeat, 0, 0, 0),
        sequence: 1,
        component: sabir_protocol::Component::Monitor as u32,
        health: if armed {
            Health::Ok as u32
        } else {
            Health::Degraded as u32
        },
        pid: 1,
        armed: u32::from(armed),
        boot_nonce: 7,
        mac: [0; sabir_protocol::auth::MAC_LEN],
    }
}

/// A delegator status: `state` (0 idle, 1 running, 2 halted) in `phase`.
pub fn reply(state: u32, phase: MotionKind, progress: f64) -> ControlReply {
    let mut r = ControlReply::from_bytes(&[0; CONTROL_REPLY_BYTES]);
    r.header = MessageHeader::new(PayloadKind::ControlReply, 24_000, 0, 0);
    r.accepted = 1;
    r.task_id = 3;
    r.state = state;
    r.phase = phase as u32;
    r.step_index = 4;
    r.step_count = 8;
    r.progress = progress;
    r.reference = [103.2, 1.1, -0.9, 0.02, 0.0];
    r.monitor_alive = 1;
    r.completed_tasks = 2;
    r
}

/// The console during the demo's insertion, monitor quiet, no alarm.
pub fn inserting() -> ConsoleState {
    let mut s = ConsoleState::new("sabir");
    s.take_robot(reply(1, MotionKind::Insert, 0.42));
    s.entry = Some(EntryLine {
        entry: [95.0, 1.0, -1.0],
        yaw: 0.02,
        pitch: 0.0,
    });
    s.needle = Some(Needle {
        tick: 24_000,
        tip: [103.1, 1.16, -0.98],
        force: [-0.21, 0.01, 0.0],
    });
    for i in 0..200 {
        let t = i as f64 * 0.05;
        s.take_status(status(-680.0 + 15.0 * (t * 1.3).sin()), t);
    }
    s.heartbeat = Some(heartbeat(true));
    s.heartbeat_age_ms = 4.0;
    s.status_age_ms = 20.0;
    s
}

/// The console after an encoder freeze halted the insertion.
pub fn halted() -> ConsoleState {
    let mut s = inserting();
    let mut r = reply(2, MotionKind::Insert, 0.61);
    r.halt_reason = 1;
    r.halt_alarm_id = 1;
    r.halt_tick = 25_830;
    r.halt_alarm_kind = AlarmKind::Detection as u32;
    r.halt_severity = Severity::Critical as u32;
    r.set_message("halted at tick 25830: Critical Detection alarm #1 at tick 25829");
    s.take_robot(r);
    let schema = sabir_protocol::schema::state_schema();
    let idx = |n: &str| schema.iter().position(|v| v.name == n).unwrap() as u16;
    let mut a = alarm(1, AlarmState::Raised, 25_829);
    a.onset_tick = 25_812;
    a.score = -531.4;
    a.contributor_count = 4;
    a.contributor_index[..4].copy_from_slice(&[
        idx("motor_position_rear1"),
        idx("innovation_rear1"),
        idx("motor_speed_rear1"),
        idx("speed_error_front2"),
    ]);
    a.contributor_nll[..4].copy_from_slice(&[52.3, 21.8, 9.6, 2.1]);
    a.cause = sabir_protocol::Cause::MotorRear1 as u32;
    s.take_alarm(a);
    let mut st = status(-531.4);
    st.active_alarms = 1;
    s.take_status(st, 10.0);
    s
}
