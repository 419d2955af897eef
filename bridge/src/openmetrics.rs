//! The rig's view as OpenMetrics text (the exposition format Prometheus scrapes, version
//! 1.0.0): one family per figure, every sample labelled with the rig, `# EOF` at the end.
//!
//! Families (all prefixed `sabir_`):
//!
//! | family | type | what |
//! |---|---|---|
//! | `monitor_up` | gauge | 1 while the monitor vouches for the robot (fresh, healthy, armed, authenticated heartbeat and a fresh status), else 0 |
//! | `monitor_status_age_seconds` | gauge | since the newest status arrived |
//! | `monitor_samples_scored`, `_lost`, `_invalid` | counter | the monitor's own counters (since it started) |
//! | `monitor_score_nats`, `monitor_threshold_nats` | gauge | the smoothed NLL and the threshold it is held against |
//! | `monitor_prediction_score_nats`, `monitor_prediction_threshold_nats` | gauge | the newest rollout's score and its threshold (NaN when off) |
//! | `monitor_processing_seconds{quantile}` | gauge | per-tick processing time: median, p99, p99.9 and the largest (`quantile="1"`) |
//! | `monitor_tick`, `monitor_ticks_behind`, `monitor_uptime_seconds` | gauge | newest scored tick, how late it was scored, time since start |
//! | `monitor_alarm_active{kind}` | gauge | 1 for each alarm kind latched now |
//! | `monitor_model` | info | the model file in use (`hash`: CRC-32 and length) |
//! | `monitor_heartbeat_age_seconds`, `monitor_heartbeat_sequence` | gauge | the newest monitor heartbeat |
//! | `monitor_heartbeat_authenticated` | gauge | 1 when its tag verified, 0 when the bridge has no key |
//! | `monitor_health` | stateset | `ok`, `unarmed`, `degraded`, `stopping`, `unknown` |
//! | `monitor_alarms_raised{kind,severity}` | counter | alarms raised since the bridge started |
//! | `monitor_last_alarm` | info | the newest alarm publication (`id`, `kind`, `state`, `severity`, `cause`) |
//! | `monitor_last_alarm_tick` | gauge | its tick |
//! | `bridge_refused{reason}` | counter | samples refused: `forged_alarm`, `forged_heartbeat`, `bad_header` |
//!
//! Families the bridge has no sample for yet (no status, no heartbeat, no alarm) are left out,
//! never filled with made-up values.

use std::fmt::Write as _;

use sabir_protocol::{AlarmKind, Severity};

use crate::view::{Authenticity, RigView, cause_name, health_name, kind_name, severity_name};

/// The content type of the text [`render`] makes.
pub const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// Every alarm kind, in raw-value order.
const KINDS: [AlarmKind; 7] = [
    AlarmKind::Detection,
    AlarmKind::Prediction,
    AlarmKind::StaleInput,
    AlarmKind::InvalidSample,
    AlarmKind::ModelMismatch,
    AlarmKind::MonitorOverload,
    AlarmKind::OutsideEnvelope,
];

/// Every severity.
const SEVERITIES: [Severity; 3] = [Severity::Info, Severity::Warning, Severity::Critical];

/// The states of `monitor_health`.
const HEALTH_STATES: [&str; 5] = ["ok", "unarmed", "degraded", "stopping", "unknown"];

/// A number as OpenMetrics writes it: `NaN`, `+Inf`, `-Inf`, a whole number without a
/// fraction (counters, ticks, flags), else the shortest decimal that reads back exactly.
fn number(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v == f64::INFINITY {
        "+Inf".into()
    } else if v == f64::NEG_INFINITY {
        "-Inf".into()
    } else if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

/// A label value, escaped (`\\`, `\"`, `\n`).
fn escaped(value: &str) -> String {
    value
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// Writes families into a string.
struct Exposition {
    text: String,
    rig: String,
}

impl Exposition {
    fn family(&mut self, name: &str, kind: &str, unit: Option<&str>, help: &str) {
        let _ = writeln!(self.text, "# TYPE {name} {kind}");
        if let Some(unit) = unit {
            let _ = writeln!(self.text, "# UNIT {name} {unit}");
        }
        let _ = writeln!(self.text, "# HELP {name} {help}");
    }

    fn sample(&mut self, name: &str, labels: &[(&str, &str)], value: f64) {
        let _ = write!(self.text, "{name}{{rig=\"{}\"", self.rig);
        for (k, v) in labels {
            let _ = write!(self.text, ",{k}=\"{}\"", escaped(v));
        }
        let _ = writeln!(self.text, "}} {}", number(value));
    }

    fn gauge(&mut self, name: &str, unit: Option<&str>, help: &str, value: f64) {
        self.family(name, "gauge", unit, help);
        self.sample(name, &[], value);
    }

    fn counter(&mut self, name: &str, help: &str, value: u64) {
        self.family(name, "counter", None, help);
        self.sample(&format!("{name}_total"), &[], value as f64);
    }
}

/// The exposition of `view` for rig `rig` at monotonic time `now_ns`.
pub fn render(view: &RigView, rig: &str, now_ns: u64) -> String {
    let mut e = Exposition {
        text: String::with_capacity(8 * 1024),
        rig: escaped(rig),
    };
    let seconds = |ns: u64| ns as f64 / 1e9;
    e.gauge(
        "sabir_monitor_up",
        None,
        "1 while the monitor vouches for the robot: a fresh, healthy, armed and authenticated heartbeat and a fresh status",
        f64::from(u8::from(view.monitor_vouches(now_ns))),
    );
    if let Some((s, at)) = &view.status {
        e.gauge(
            "sabir_monitor_status_age_seconds",
            Some("seconds"),
            "Time since the newest monitor status arrived",
            seconds(now_ns.saturating_sub(*at)),
        );
        e.counter(
            "sabir_monitor_samples_scored",
            "State vectors the monitor scored since it started",
            s.samples_seen,
        );
        e.counter(
            "sabir_monitor_samples_lost",
            "Ticks that never reached the monitor since it started",
            s.samples_lost,
        );
        e.counter(
            "sabir_monitor_samples_invalid",
            "Samples the monitor refused as invalid since it started",
            s.invalid_samples,
        );
        e.gauge(
            "sabir_monitor_score_nats",
            None,
            "Smoothed NLL of the newest transitions",
            s.score,
        );
        e.gauge(
            "sabir_monitor_threshold_nats",
            None,
            "Detection threshold the smoothed NLL is held against",
            s.threshold,
        );
        e.gauge(
            "sabir_monitor_prediction_score_nats",
            None,
            "Score of the newest rollout (NaN without prediction)",
            s.prediction_score,
        );
        e.gauge(
            "sabir_monitor_prediction_threshold_nats",
            None,
            "Prediction alarm threshold (NaN when prediction alarms are off)",
            s.prediction_threshold,
        );
        e.family(
            "sabir_monitor_processing_seconds",
            "gauge",
            Some("seconds"),
            "Per-tick processing time of the monitor: median, 99th and 99.9th percentile, largest (quantile 1)",
        );
        for (q, ns) in [
            ("0.5", s.proc_p50_ns),
            ("0.99", s.proc_p99_ns),
            ("0.999", s.proc_p999_ns),
            ("1", s.proc_max_ns),
        ] {
            e.sample(
                "sabir_monitor_processing_seconds",
                &[("quantile", q)],
                seconds(u64::from(ns)),
            );
        }
        e.gauge(
            "sabir_monitor_tick",
            None,
            "Newest tick the monitor scored",
            s.header.tick as f64,
        );
        e.gauge(
            "sabir_monitor_ticks_behind",
            None,
            "How late the newest sample was scored after its publication, ticks",
            s.ticks_behind as f64,
        );
        e.gauge(
            "sabir_monitor_uptime_seconds",
            Some("seconds"),
            "Time since the monitor started",
            s.uptime_ms as f64 / 1e3,
        );
        e.family(
            "sabir_monitor_alarm_active",
            "gauge",
            None,
            "1 for each alarm kind the monitor has latched now",
        );
        for k in KINDS {
            let on = s.active_alarms & (1 << k as u32) != 0;
            e.sample(
                "sabir_monitor_alarm_active",
                &[("kind", kind_name(k as u32))],
                f64::from(u8::from(on)),
            );
        }
        e.family(
            "sabir_monitor_model",
            "info",
            None,
            "The model file the monitor scores with: CRC-32 and length in bytes",
        );
        let hash = format!(
            "crc32:{:08x},bytes:{}",
            s.model_hash >> 32,
            s.model_hash & 0xFFFF_FFFF
        );
        e.sample("sabir_monitor_model_info", &[("hash", &hash)], 1.0);
    }
    if let Some(h) = &view.heartbeat {
        e.gauge(
            "sabir_monitor_heartbeat_age_seconds",
            Some("seconds"),
            "Time since the newest monitor heartbeat arrived",
            seconds(now_ns.saturating_sub(h.received_ns)),
        );
        e.gauge(
            "sabir_monitor_heartbeat_sequence",
            None,
            "Sequence number of the newest monitor heartbeat",
            h.heartbeat.sequence as f64,
        );
        e.gauge(
            "sabir_monitor_heartbeat_authenticated",
            None,
            "1 when the newest heartbeat's tag verified with the services' key, 0 when the bridge has no key",
            f64::from(u8::from(h.authenticity == Authenticity::Verified)),
        );
        e.family(
            "sabir_monitor_health",
            "stateset",
            None,
            "The health the newest monitor heartbeat states",
        );
        let now = health_name(h.heartbeat.health, h.heartbeat.armed);
        for state in HEALTH_STATES {
            e.sample(
                "sabir_monitor_health",
                &[("sabir_monitor_health", state)],
                f64::from(u8::from(state == now)),
            );
        }
    }
    e.family(
        "sabir_monitor_alarms_raised",
        "counter",
        None,
        "Alarms the monitor raised since the bridge started, by kind and severity",
    );
    let mut combos: Vec<(u32, u32)> = KINDS
        .iter()
        .flat_map(|&k| SEVERITIES.iter().map(move |&s| (k as u32, s as u32)))
        .collect();
    combos.extend(view.raised.keys().copied().filter(|c| !combos_known(c)));
    for (kind, severity) in combos {
        let n = view.raised.get(&(kind, severity)).copied().unwrap_or(0);
        e.sample(
            "sabir_monitor_alarms_raised_total",
            &[
                ("kind", kind_name(kind)),
                ("severity", severity_name(severity)),
            ],
            n as f64,
        );
    }
    if let Some((a, _)) = &view.last_alarm {
        e.family(
            "sabir_monitor_last_alarm",
            "info",
            None,
            "The newest alarm publication the bridge received",
        );
        let id = a.alarm_id.to_string();
        let cause = cause_name(a.cause);
        e.sample(
            "sabir_monitor_last_alarm_info",
            &[
                ("id", &id),
                ("kind", kind_name(a.kind)),
                ("state", crate::view::state_name(a.state)),
                ("severity", severity_name(a.severity)),
                ("cause", &cause),
            ],
            1.0,
        );
        e.gauge(
            "sabir_monitor_last_alarm_tick",
            None,
            "Tick of the newest alarm publication",
            a.header.tick as f64,
        );
    }
    e.family(
        "sabir_bridge_refused",
        "counter",
        None,
        "Samples the bridge refused: alarms and heartbeats whose tag did not verify, heartbeats replayed or from a publisher that is not the live monitor, headers of another protocol",
    );
    for (reason, n) in [
        ("forged_alarm", view.refused.forged_alarms),
        ("forged_heartbeat", view.refused.forged_heartbeats),
        ("replayed_heartbeat", view.refused.replayed_heartbeats),
        ("bad_header", view.refused.bad_headers),
    ] {
        e.sample(
            "sabir_bridge_refused_total",
            &[("reason", reason)],
            n as f64,
        );
    }
    e.text.push_str("# EOF\n");
    e.text
}

/// Whether a (kind, severity) pair is one of the known ones every exposition lists.
fn combos_known(&(kind, severity): &(u32, u32)) -> bool {
    AlarmKind::from_raw(kind).is_some() && Severity::from_raw(severity).is_some()
}
