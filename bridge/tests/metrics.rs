//! The bridge's view and its OpenMetrics text, without IPC: the exposition parses with an
//! independent OpenMetrics parser and says what the samples said; stale and forged inputs never
//! make a silent monitor look alive; the HTTP endpoint answers scrapes and refuses the rest.

use std::io::{Read, Write};
use std::net::TcpStream;

use openmetrics_parser::openmetrics::parse_openmetrics;
use openmetrics_parser::{MetricsExposition, OpenMetricsType, OpenMetricsValue};
use sabir_bridge::http::MetricsServer;
use sabir_bridge::openmetrics::{CONTENT_TYPE, render};
use sabir_bridge::view::{Authenticity, Freshness, RigView};
use sabir_protocol::auth::MAC_LEN;
use sabir_protocol::{
    ALARM_CONTRIBUTORS, Alarm, AlarmKind, AlarmState, Cause, Component, Health, Heartbeat,
    MessageHeader, MonitorStatus, PayloadKind, Severity,
};

const MS: u64 = 1_000_000;

fn freshness() -> Freshness {
    Freshness {
        status_ns: 200 * MS,
        heartbeat_ns: 100 * MS,
    }
}

fn status(tick: u64, active: u32) -> MonitorStatus {
    MonitorStatus {
        header: MessageHeader::new(PayloadKind::Status, tick, tick * 500_000, 0),
        samples_seen: 12_345,
        samples_lost: 2,
        invalid_samples: 1,
        model_hash: (0xDEAD_BEEF_u64 << 32) | 31_744,
        score: -41.5,
        threshold: 12.25,
        prediction_score: f64::NAN,
        prediction_threshold: f64::INFINITY,
        prediction_lead_s: f64::NAN,
        prediction_refresh_s: 0.1,
        proc_p50_ns: 2_000,
        proc_p99_ns: 11_000,
        proc_p999_ns: 16_000,
        proc_max_ns: 90_000,
        active_alarms: active,
        reserved: 0,
        ticks_behind: 1,
        uptime_ms: 61_500,
    }
}

fn heartbeat(sequence: u64, health: Health, armed: u32) -> Heartbeat {
    Heartbeat {
        header: MessageHeader::new(PayloadKind::Heartbeat, 0, 0, 0),
        sequence,
        component: Component::Monitor as u32,
        health: health as u32,
        pid: 42,
        armed,
        boot_nonce: 7,
        mac: [0; MAC_LEN],
    }
}

fn alarm(id: u64, kind: AlarmKind, state: AlarmState, published_ns: u64) -> Alarm {
    Alarm {
        header: MessageHeader::new(PayloadKind::Alarm, 5_000 + id, 0, published_ns),
        alarm_id: id,
        onset_tick: 5_000,
        kind: kind as u32,
        severity: Severity::Critical as u32,
        state: state as u32,
        horizon_ticks: 0,
        score: 20.0,
        threshold: 12.25,
        lead_time_s: f64::NAN,
        contributor_index: [0; ALARM_CONTRIBUTORS],
        contributor_count: 0,
        predicted_deviation_mm: f32::NAN,
        contributor_nll: [0.0; ALARM_CONTRIBUTORS],
        cause: Cause::MotorRear1 as u32,
        reserved: 0,
        sequence: id,
        boot_nonce: 7,
        mac: [0; MAC_LEN],
    }
}

type Exposition = MetricsExposition<OpenMetricsType, OpenMetricsValue>;

/// The value of the sample of `family` whose labels include every pair of `labels`.
fn value(e: &Exposition, family: &str, labels: &[(&str, &str)]) -> Option<f64> {
    let f = e.families.get(family)?;
    f.iter_samples().find_map(|s| {
        let set = s.get_labelset().ok()?;
        labels
            .iter()
            .all(|(k, v)| set.get_label_value(k) == Some(*v))
            .then(|| match &s.value {
                OpenMetricsValue::Gauge(n)
                | OpenMetricsValue::StateSet(n)
                | OpenMetricsValue::Unknown(n) => n.as_f64(),
                OpenMetricsValue::Counter(c) => c.value.as_f64(),
                OpenMetricsValue::Info => 1.0,
                other => panic!("{family}: unexpected value {other:?}"),
            })
    })
}

fn parsed(view: &RigView, now: u64) -> Exposition {
    let text = render(view, "rig-a", now);
    assert!(text.ends_with("# EOF\n"), "{text}");
    parse_openmetrics(&text).unwrap_or_else(|e| panic!("not OpenMetrics: {e:?}\n{text}"))
}

#[test]
fn the_exposition_parses_as_openmetrics_and_says_what_the_samples_said() {
    let start = 1_000 * MS;
    let mut v = RigView::new(start, freshness());
    // Nothing received yet: the monitor is not up, and nothing is made up for it.
    let e = parsed(&v, start);
    assert_eq!(
        value(&e, "sabir_monitor_up", &[("rig", "rig-a")]),
        Some(0.0)
    );
    assert!(!e.families.contains_key("sabir_monitor_samples_scored"));
    assert!(!e.families.contains_key("sabir_monitor_health"));

    let now = start + 50 * MS;
    v.note_status(status(9_000, 1 << AlarmKind::Detection as u32), now);
    v.note_heartbeat(heartbeat(77, Health::Ok, 1), Authenticity::Verified, now);
    // An alarm from before the bridge started (the topic's history) is the newest alarm but
    // not counted as raised; one after it is.
    v.note_alarm(
        alarm(1, AlarmKind::StaleInput, AlarmState::Raised, start - MS),
        Authenticity::Verified,
        now,
    );
    v.note_alarm(
        alarm(2, AlarmKind::Detection, AlarmState::Raised, start + MS),
        Authenticity::Verified,
        now,
    );
    v.note_alarm(
        alarm(2, AlarmKind::Detection, AlarmState::Updated, start + 2 * MS),
        Authenticity::Verified,
        now,
    );
    let e = parsed(&v, now + 10 * MS);
    let rig = ("rig", "rig-a");
    assert_eq!(value(&e, "sabir_monitor_up", &[rig]), Some(1.0));
    assert_eq!(
        value(&e, "sabir_monitor_samples_scored", &[rig]),
        Some(12_345.0)
    );
    assert_eq!(value(&e, "sabir_monitor_samples_lost", &[rig]), Some(2.0));
    assert_eq!(
        value(&e, "sabir_monitor_samples_invalid", &[rig]),
        Some(1.0)
    );
    assert_eq!(
        value(&e, "sabir_monitor_threshold_nats", &[rig]),
        Some(12.25)
    );
    assert_eq!(value(&e, "sabir_monitor_score_nats", &[rig]), Some(-41.5));
    assert!(
        value(&e, "sabir_monitor_prediction_score_nats", &[rig])
            .unwrap()
            .is_nan()
    );
    assert_eq!(
        value(&e, "sabir_monitor_prediction_threshold_nats", &[rig]),
        Some(f64::INFINITY)
    );
    assert_eq!(
        value(
            &e,
            "sabir_monitor_processing_seconds",
            &[("quantile", "0.99")]
        ),
        Some(11e-6)
    );
    assert_eq!(
        value(&e, "sabir_monitor_processing_seconds", &[("quantile", "1")]),
        Some(90e-6)
    );
    let status_age = value(&e, "sabir_monitor_status_age_seconds", &[rig]).unwrap();
    assert!((status_age - 0.010).abs() < 1e-9, "{status_age}");
    assert_eq!(
        value(&e, "sabir_monitor_uptime_seconds", &[rig]),
        Some(61.5)
    );
    assert_eq!(
        value(&e, "sabir_monitor_alarm_active", &[("kind", "detection")]),
        Some(1.0)
    );
    assert_eq!(
        value(&e, "sabir_monitor_alarm_active", &[("kind", "stale_input")]),
        Some(0.0)
    );
    assert_eq!(
        value(
            &e,
            "sabir_monitor_model",
            &[("hash", "crc32:deadbeef,bytes:31744")]
        ),
        Some(1.0)
    );
    assert_eq!(
        value(&e, "sabir_monitor_heartbeat_sequence", &[rig]),
        Some(77.0)
    );
    assert_eq!(
        value(&e, "sabir_monitor_heartbeat_authenticated", &[rig]),
        Some(1.0)
    );
    assert_eq!(
        value(
            &e,
            "sabir_monitor_health",
            &[("sabir_monitor_health", "ok")]
        ),
        Some(1.0)
    );
    assert_eq!(
        value(
            &e,
            "sabir_monitor_health",
            &[("sabir_monitor_health", "degraded")]
        ),
        Some(0.0)
    );
    let raised = |kind: &str| {
        value(
            &e,
            "sabir_monitor_alarms_raised",
            &[("kind", kind), ("severity", "critical")],
        )
    };
    assert_eq!(
        raised("detection"),
        Some(1.0),
        "one raise, its update not counted"
    );
    assert_eq!(raised("stale_input"), Some(0.0), "history is not counted");
    assert_eq!(
        value(
            &e,
            "sabir_monitor_last_alarm",
            &[
                ("id", "2"),
                ("kind", "detection"),
                ("state", "updated"),
                ("cause", "motor_rear1")
            ]
        ),
        Some(1.0)
    );
    assert_eq!(
        value(&e, "sabir_monitor_last_alarm_tick", &[rig]),
        Some(5_002.0)
    );
}

#[test]
fn a_silent_unhealthy_or_impersonated_monitor_is_never_up() {
    let start = 1_000 * MS;
    let mut v = RigView::new(start, freshness());
    v.note_status(status(1, 0), start);
    v.note_heartbeat(heartbeat(1, Health::Ok, 1), Authenticity::Verified, start);
    assert!(v.monitor_vouches(start + 50 * MS));
    // The heartbeat older than the dead-man's timeout: not up, whatever the status says.
    v.note_status(status(2, 0), start + 150 * MS);
    assert!(!v.monitor_vouches(start + 150 * MS));
    assert!(
        v.summary("rig-a", start + 150 * MS)
            .contains("no monitor heartbeat")
    );
    // A forged heartbeat is counted and changes nothing.
    v.note_heartbeat(
        heartbeat(2, Health::Ok, 1),
        Authenticity::Forged,
        start + 150 * MS,
    );
    assert!(!v.monitor_vouches(start + 150 * MS));
    assert_eq!(v.refused.forged_heartbeats, 1);
    // So is a forged alarm.
    v.note_alarm(
        alarm(
            9,
            AlarmKind::Detection,
            AlarmState::Raised,
            start + 150 * MS,
        ),
        Authenticity::Forged,
        start + 150 * MS,
    );
    assert!(v.raised.is_empty() && v.last_alarm.is_none());
    let e = parsed(&v, start + 150 * MS);
    assert_eq!(
        value(
            &e,
            "sabir_bridge_refused",
            &[("reason", "forged_heartbeat")]
        ),
        Some(1.0)
    );
    assert_eq!(
        value(&e, "sabir_bridge_refused", &[("reason", "forged_alarm")]),
        Some(1.0)
    );
    // Alive but degraded, or healthy but unarmed: not up either.
    let now = start + 200 * MS;
    v.note_heartbeat(
        heartbeat(3, Health::Degraded, 1),
        Authenticity::Verified,
        now,
    );
    assert!(!v.monitor_vouches(now));
    assert!(v.summary("rig-a", now).contains("monitor degraded"));
    v.note_heartbeat(heartbeat(4, Health::Ok, 0), Authenticity::Verified, now);
    assert!(!v.monitor_vouches(now));
    let e = parsed(&v, now);
    assert_eq!(
        value(
            &e,
            "sabir_monitor_health",
            &[("sabir_monitor_health", "unarmed")]
        ),
        Some(1.0)
    );
    // Healthy, armed and fresh again, but the status is stale: not up.
    v.note_heartbeat(
        heartbeat(5, Health::Ok, 1),
        Authenticity::Verified,
        now + 300 * MS,
    );
    assert!(!v.monitor_vouches(now + 300 * MS));
    assert!(v.summary("rig-a", now + 300 * MS).contains("no status"));
    // Without a key nothing can be verified: passed on, and the metrics say so.
    v.note_status(status(3, 0), now + 300 * MS);
    v.note_heartbeat(
        heartbeat(6, Health::Ok, 1),
        Authenticity::Unchecked,
        now + 300 * MS,
    );
    assert!(v.monitor_vouches(now + 300 * MS));
    let e = parsed(&v, now + 300 * MS);
    assert_eq!(
        value(
            &e,
            "sabir_monitor_heartbeat_authenticated",
            &[("rig", "rig-a")]
        ),
        Some(0.0)
    );
    assert!(
        v.summary("rig-a", now + 300 * MS)
            .starts_with("rig rig-a: monitor ok: tick 3")
    );
}

/// Sends `request` to `server` and returns the whole answer.
fn ask(server: &MetricsServer, request: &str) -> String {
    let mut s = TcpStream::connect(server.local_addr()).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut answer = String::new();
    s.read_to_string(&mut answer).unwrap();
    answer
}

#[test]
fn the_endpoint_serves_metrics_on_get_and_refuses_other_paths_and_methods() {
    let server = MetricsServer::start("127.0.0.1:0".parse().unwrap(), || {
        ("# EOF\n".to_owned(), CONTENT_TYPE)
    })
    .unwrap();
    let ok = ask(&server, "GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(ok.starts_with("HTTP/1.1 200 OK\r\n"), "{ok}");
    assert!(
        ok.contains("Content-Type: application/openmetrics-text; version=1.0.0; charset=utf-8"),
        "{ok}"
    );
    assert!(ok.ends_with("\r\n\r\n# EOF\n"), "{ok}");
    let head = ask(&server, "HEAD /metrics HTTP/1.1\r\n\r\n");
    assert!(
        head.starts_with("HTTP/1.1 200 OK") && head.ends_with("\r\n\r\n"),
        "{head}"
    );
    assert!(ask(&server, "GET / HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 404"));
    assert!(ask(&server, "POST /metrics HTTP/1.1\r\n\r\n").starts_with("HTTP/1.1 405"));
    // A client that connects and sends nothing does not stop the next one being served
    // (the endpoint gives up on it after its timeout).
    let _idle = TcpStream::connect(server.local_addr()).unwrap();
    drop(_idle);
    assert!(ask(&server, "GET /metrics HTTP/1.0\r\n\r\n").starts_with("HTTP/1.1 200"));
    // A client that trickles its request a byte at a time, each byte well within any per-read
    // timeout, is cut off at the connection's deadline (2 s), and the next client is served.
    let mut slow = TcpStream::connect(server.local_addr()).unwrap();
    let trickled = std::thread::spawn(move || {
        let started = std::time::Instant::now();
        for b in b"GET /metrics HTTP/1.1\r\nX-Padding: "
            .iter()
            .chain([b'a'; 64].iter())
        {
            if slow.write_all(&[*b]).is_err() {
                return started.elapsed();
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        started.elapsed()
    });
    std::thread::sleep(std::time::Duration::from_millis(50));
    let asked = std::time::Instant::now();
    assert!(ask(&server, "GET /metrics HTTP/1.0\r\n\r\n").starts_with("HTTP/1.1 200"));
    let waited = asked.elapsed();
    let _ = trickled.join();
    assert!(
        waited < std::time::Duration::from_secs(5),
        "served after the trickler's deadline, not after its 9 s of bytes: {waited:?}"
    );
    // A port in use is an error naming it, not a silent bridge.
    let taken = server.local_addr();
    let err = MetricsServer::start(taken, || (String::new(), CONTENT_TYPE))
        .err()
        .expect("the port is taken");
    assert_eq!(err.kind(), std::io::ErrorKind::AddrInUse);
}
