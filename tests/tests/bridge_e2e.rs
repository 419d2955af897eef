//! The bridge as a separate process beside the three daemons: its metrics endpoint parses as
//! OpenMetrics, shows the monitor up with its authenticated heartbeat and counters, counts the
//! detection an encoder fault raises, and shows the monitor down within a second of its death.

mod common;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use common::*;
use openmetrics_parser::openmetrics::parse_openmetrics;
use openmetrics_parser::{MetricsExposition, OpenMetricsType, OpenMetricsValue};
use sabir_e2e::ControlProbe;
use sabir_e2e::bridge::Bridge;
use sabir_protocol::MotionKind;

type Exposition = MetricsExposition<OpenMetricsType, OpenMetricsValue>;

/// One scrape, parsed (panics if it fails or is not OpenMetrics).
fn scrape(addr: SocketAddr) -> Exposition {
    let body = sabir_e2e::bridge::scrape(addr).unwrap_or_else(|e| panic!("scrape: {e}"));
    parse_openmetrics(&body).unwrap_or_else(|e| panic!("not OpenMetrics: {e:?}\n{body}"))
}

/// The sum of the samples of `family` whose labels include every pair of `labels`.
fn sum(e: &Exposition, family: &str, labels: &[(&str, &str)]) -> Option<f64> {
    let f = e.families.get(family)?;
    let mut total = None;
    for s in f.iter_samples() {
        let set = s.get_labelset().unwrap();
        if labels
            .iter()
            .all(|(k, v)| set.get_label_value(k) == Some(*v))
        {
            let v = match &s.value {
                OpenMetricsValue::Gauge(n) | OpenMetricsValue::StateSet(n) => n.as_f64(),
                OpenMetricsValue::Counter(c) => c.value.as_f64(),
                OpenMetricsValue::Info => 1.0,
                other => panic!("{family}: {other:?}"),
            };
            *total.get_or_insert(0.0) += v;
        }
    }
    total
}

/// Scrapes until `holds` or `timeout`; the last scrape and when it held.
fn scrape_until(
    addr: SocketAddr,
    timeout: Duration,
    holds: impl Fn(&Exposition) -> bool,
) -> (Exposition, Option<Duration>) {
    let started = Instant::now();
    loop {
        let e = scrape(addr);
        if holds(&e) {
            return (e, Some(started.elapsed()));
        }
        if started.elapsed() > timeout {
            return (e, None);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_bridge_serves_the_monitors_health_counters_and_alarms_as_openmetrics() {
    let rig = start("bridge");
    let bridge = Bridge::start(&rig.config, &["--rig", "bench-a"]);
    let addr = bridge.addr;
    let up = |e: &Exposition| sum(e, "sabir_monitor_up", &[("rig", "bench-a")]) == Some(1.0);
    let (e, held) = scrape_until(addr, Duration::from_secs(20), up);
    assert!(held.is_some(), "the monitor never showed up");
    assert!(sum(&e, "sabir_monitor_samples_scored", &[]).unwrap() > 0.0);
    assert_eq!(
        sum(&e, "sabir_monitor_heartbeat_authenticated", &[]),
        Some(1.0),
        "the rig has a key: the heartbeat verifies"
    );
    assert_eq!(sum(&e, "sabir_monitor_model", &[]), Some(1.0));
    assert_eq!(sum(&e, "sabir_monitor_alarms_raised", &[]), Some(0.0));

    // An encoder fault during the insertion: the detection shows in the counters.
    insert(&rig);
    let probe = ControlProbe::connect(&rig.prefix);
    reach_phase(&probe, MotionKind::Insert, "insertion reached");
    inject(&rig, &["--kind", "encoder", "--motor", "4"]);
    let detected = |e: &Exposition| {
        sum(e, "sabir_monitor_alarms_raised", &[("kind", "detection")]).unwrap_or(0.0) >= 1.0
    };
    let (e, held) = scrape_until(addr, Duration::from_secs(30), detected);
    assert!(held.is_some(), "no detection counted");
    assert!(sum(&e, "sabir_monitor_last_alarm", &[("kind", "detection")]).is_some());

    // The monitor killed: down within a second, the last figures still there.
    rig.monitor.as_ref().unwrap().signal(libc::SIGKILL);
    let down = |e: &Exposition| sum(e, "sabir_monitor_up", &[]) == Some(0.0);
    let (e, held) = scrape_until(addr, Duration::from_secs(5), down);
    let after = held.expect("the dead monitor still shows up");
    eprintln!("the metrics showed the monitor down {after:?} after its SIGKILL");
    assert!(after < Duration::from_secs(1), "down after {after:?}");
    assert!(sum(&e, "sabir_monitor_status_age_seconds", &[]).unwrap() > 0.1);
}
