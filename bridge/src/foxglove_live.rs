//! The rig live in Foxglove: a WebSocket server speaking the Foxglove protocol (the `foxglove`
//! crate) on `bridge.foxglove-listen`, which a Foxglove app opens with "Open connection" and
//! the layout `docs/foxglove-layout.json` arranges (the same layout opens a recording or an
//! incident file: its plots name both the live and the recorded topics). Every channel is JSON
//! with a JSON schema:
//!
//! | topic | schema | content | rate |
//! |---|---|---|---|
//! | `/log` | `foxglove.Log` | each alarm the bridge believes as a log line (critical: error, warning: warning, cleared: info), for the Log panel; recordings and incident files carry the same on the same topic | as raised, updated, cleared |
//! | `/monitor/alarm` | `sabir.Alarm` | the alarm object of `sabir/<rig>/alarm` on Zenoh | same |
//! | `/monitor/score` | `sabir.MonitorScore` | tick, smoothed NLL (`score`), its `threshold`, the prediction score and threshold | every status (20 Hz) |
//! | `/rig/state` | `sabir.RigState` | the state stream of Zenoh: tick, phase, tip and reference (mm), depths, force | `bridge.state-hz` |
//! | `/rig/tip`, `/rig/reference` | `foxglove.PoseInFrame` | the tip and its reference in frame `sabir` (m), for the 3D panel | `bridge.state-hz` |
//!
//! The server runs on a runtime of its own (the crate's, two worker threads here); logging a
//! message only hands it to that runtime, so a slow viewer never holds the bridge's loop, and
//! a channel nobody subscribes to costs nothing. It has no authentication: loopback, or a
//! tunnel.

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::{ChannelBuilder, Context, RawChannel, Schema, WebSocketServer};
use models::recording::log::{
    LOG_JSON_SCHEMA, LOG_MESSAGE_ENCODING, LOG_SCHEMA_ENCODING, LOG_SCHEMA_NAME, LogLevel,
    foxglove_time, log_message,
};
use models::recording::unix_now_ns;
use sabir_protocol::{Alarm, AlarmState, MonitorStatus, Severity, SoftwareSample};
use serde_json::{Value, json};

use crate::error::BridgeError;

/// The foxglove crate's per-connection send and receive loop, which logs an ERROR for every
/// message still queued to a viewer that went away (a laptop closed, a tab shut): a viewer
/// leaving is not news to an operator, and the bridge keeps serving the others either way.
pub const QUIET_LOG_TARGETS: [&str; 1] = ["foxglove::websocket::connected_client::poller"];
use crate::view::Authenticity;
use crate::wire::{self, Decimator, StateFields};

/// The frame the poses are in: the robot's base frame (the state's x, y, z).
pub const FRAME: &str = "sabir";

/// Who the alarms' log lines come from (as in recordings).
const LOG_NAME: &str = "sabir.monitor";

const SCORE_SCHEMA: &str = r#"{"title":"sabir.MonitorScore","type":"object","properties":{"rig":{"type":"string"},"tick":{"type":"integer"},"score":{"type":["number","null"],"description":"smoothed NLL, nats"},"threshold":{"type":["number","null"]},"prediction_score":{"type":["number","null"]},"prediction_threshold":{"type":["number","null"]}}}"#;

const STATE_SCHEMA: &str = r#"{"title":"sabir.RigState","type":"object","properties":{"rig":{"type":"string"},"tick":{"type":"integer"},"phase":{"type":["string","null"]},"tip_mm":{"type":"array","items":{"type":["number","null"]}},"reference_mm":{"type":"array","items":{"type":["number","null"]}},"depth_from_force_mm":{"type":["number","null"]},"depth_from_geometry_mm":{"type":["number","null"]},"force_n":{"type":"array","items":{"type":["number","null"]}}}}"#;

const ALARM_SCHEMA: &str = r#"{"title":"sabir.Alarm","type":"object","properties":{"rig":{"type":"string"},"alarm_id":{"type":"integer"},"kind":{"type":"string"},"severity":{"type":"string"},"state":{"type":"string"},"tick":{"type":"integer"},"onset_tick":{"type":"integer"},"score":{"type":["number","null"]},"threshold":{"type":["number","null"]},"cause":{"type":"string"},"contributors":{"type":"array","items":{"type":"object","properties":{"variable":{"type":"string"},"nats":{"type":["number","null"]}}}},"authenticated":{"type":["boolean","null"]}}}"#;

const POSE_SCHEMA: &str = r#"{"title":"foxglove.PoseInFrame","description":"A timestamped pose for an object or reference frame in 3D space","type":"object","properties":{"timestamp":{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}},"frame_id":{"type":"string"},"pose":{"title":"foxglove.Pose","type":"object","properties":{"position":{"title":"foxglove.Vector3","type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"title":"foxglove.Quaternion","type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}"#;

/// The server and its channels.
pub struct FoxgloveLive {
    server: foxglove::WebSocketServerHandle,
    _context: Arc<Context>,
    rig: String,
    alarm_log: Arc<RawChannel>,
    alarm: Arc<RawChannel>,
    score: Arc<RawChannel>,
    state: Arc<RawChannel>,
    tip: Arc<RawChannel>,
    reference: Arc<RawChannel>,
    fields: StateFields,
    decimator: Decimator,
}

impl FoxgloveLive {
    /// Starts the server on `addr` for rig `rig`, its state channels at `state_hz` (ticks of
    /// `period_ns`).
    pub fn start(
        addr: SocketAddr,
        rig: &str,
        state_hz: u32,
        period_ns: u64,
    ) -> Result<Self, BridgeError> {
        let context = Context::new();
        // Every channel is JSON, the log's as well.
        let channel = |topic: &str, name: &str, encoding: &str, schema: &'static str| {
            ChannelBuilder::new(topic)
                .context(&context)
                .message_encoding(LOG_MESSAGE_ENCODING)
                .schema(Schema::new(name, encoding, schema.as_bytes()))
                .build_raw()
                .map_err(|e| BridgeError::Foxglove(format!("channel {topic}: {e}")))
        };
        let alarm_log = channel(
            "/log",
            LOG_SCHEMA_NAME,
            LOG_SCHEMA_ENCODING,
            LOG_JSON_SCHEMA,
        )?;
        let alarm = channel("/monitor/alarm", "sabir.Alarm", "jsonschema", ALARM_SCHEMA)?;
        let score = channel(
            "/monitor/score",
            "sabir.MonitorScore",
            "jsonschema",
            SCORE_SCHEMA,
        )?;
        let state = channel("/rig/state", "sabir.RigState", "jsonschema", STATE_SCHEMA)?;
        let tip = channel(
            "/rig/tip",
            "foxglove.PoseInFrame",
            "jsonschema",
            POSE_SCHEMA,
        )?;
        let reference = channel(
            "/rig/reference",
            "foxglove.PoseInFrame",
            "jsonschema",
            POSE_SCHEMA,
        )?;
        let server = WebSocketServer::new()
            .name(format!("sabir {rig}"))
            .bind(addr.ip().to_string(), addr.port())
            .context(&context)
            .start_blocking()
            .map_err(|e| BridgeError::Foxglove(format!("cannot serve on {addr}: {e}")))?;
        Ok(Self {
            server,
            _context: context,
            rig: rig.to_owned(),
            alarm_log,
            alarm,
            score,
            state,
            tip,
            reference,
            fields: StateFields::new(),
            decimator: Decimator::new(state_hz, period_ns),
        })
    }

    /// The port the server listens on (the one the system chose for port 0).
    pub fn port(&self) -> u16 {
        self.server.port()
    }

    fn send(channel: &RawChannel, v: &Value) {
        if channel.has_sinks() {
            channel.log(v.to_string().as_bytes());
        }
    }

    /// An alarm the bridge believes: its log line and its object.
    pub fn alarm(&self, a: &Alarm, authenticity: Authenticity) {
        let v = wire::alarm(&self.rig, a, authenticity);
        if self.alarm_log.has_sinks() {
            let level = LogLevel::for_alarm(
                a.severity == Severity::Critical as u32,
                a.state == AlarmState::Cleared as u32,
            );
            let line = crate::remote::describe_alarm(&v);
            self.alarm_log
                .log(&log_message(unix_now_ns(), level, LOG_NAME, &line));
        }
        Self::send(&self.alarm, &v);
    }

    /// A monitor status: its scores and thresholds.
    pub fn status(&self, s: &MonitorStatus) {
        if !self.score.has_sinks() {
            return;
        }
        let finite = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
        Self::send(
            &self.score,
            &json!({
                "rig": self.rig,
                "tick": s.header.tick,
                "score": finite(s.score),
                "threshold": finite(s.threshold),
                "prediction_score": finite(s.prediction_score),
                "prediction_threshold": finite(s.prediction_threshold),
            }),
        );
    }

    /// The controller's state, when due at the state rate: the state object and the two poses.
    pub fn state(&mut self, s: &SoftwareSample) {
        if !self.decimator.due(s.header.tick) {
            return;
        }
        let v = self.fields.state(&self.rig, s);
        Self::send(&self.state, &v);
        let now = unix_now_ns();
        for (channel, field) in [(&self.tip, "tip_mm"), (&self.reference, "reference_mm")] {
            if let Some(p) = pose(now, &v[field]) {
                Self::send(channel, &p);
            }
        }
    }

    /// Stops the server (its clients are disconnected).
    pub fn stop(self) {
        self.server.stop().wait_blocking();
    }
}

/// A `foxglove.PoseInFrame` at `unix_ns` for a position in mm (`[x, y, z]`), in metres, facing
/// along the frame; `None` unless all three are numbers.
fn pose(unix_ns: u64, mm: &Value) -> Option<Value> {
    let at = |i: usize| mm.get(i).and_then(Value::as_f64).map(|v| v * 1e-3);
    let (x, y, z) = (at(0)?, at(1)?, at(2)?);
    Some(json!({
        "timestamp": foxglove_time(unix_ns),
        "frame_id": FRAME,
        "pose": {
            "position": { "x": x, "y": y, "z": z },
            "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 },
        },
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_json_and_a_pose_is_in_metres() {
        for s in [SCORE_SCHEMA, STATE_SCHEMA, ALARM_SCHEMA, POSE_SCHEMA] {
            let v: Value = serde_json::from_str(s).unwrap();
            assert!(v["properties"].is_object(), "{s}");
        }
        let p = pose(1_500_000_000, &json!([95.0, 1.0, -1.0])).unwrap();
        assert_eq!(p["pose"]["position"]["x"], 0.095);
        assert_eq!(p["timestamp"]["nsec"], 500_000_000);
        assert!(pose(0, &json!([95.0, null, 1.0])).is_none());
    }
}
