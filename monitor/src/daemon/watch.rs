//! `monitor watch`: prints alarms as they arrive (with the variables that explain them) and a live
//! status line. It keeps working while the monitor starts, stops and restarts.

use std::io::Write;
use std::time::Duration;

use sabir_config::SabirConfig;
use sabir_protocol::ipc;
use sabir_protocol::runtime::StopFlag;
use sabir_protocol::schema::state_schema;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{
    Alarm, AlarmKind, AlarmState, Cause, MonitorStatus, PayloadKind, Severity, Topic,
};

use super::{DaemonError, runtime};

/// One line describing an alarm, for operators.
pub fn describe_alarm(a: &Alarm) -> String {
    let kind = AlarmKind::from_raw(a.kind).map_or("unknown".into(), |k| format!("{k:?}"));
    let sev = Severity::from_raw(a.severity).map_or("?".into(), |s| format!("{s:?}"));
    let state = AlarmState::from_raw(a.state).map_or("?".into(), |s| format!("{s:?}"));
    let schema = state_schema();
    let names: Vec<String> = (0..(a.contributor_count as usize).min(a.contributor_index.len()))
        .map(|k| {
            let i = a.contributor_index[k] as usize;
            let name = schema.get(i).map_or("?", |v| v.name.as_str());
            format!("{name} ({:.1})", a.contributor_nll[k])
        })
        .collect();
    let mut line = format!(
        "ALARM #{} {state} {sev} {kind} at tick {} (onset {}): score {:.2} vs threshold {:.2}",
        a.alarm_id, a.header.tick, a.onset_tick, a.score, a.threshold
    );
    if a.kind == AlarmKind::Prediction as u32 && a.horizon_ticks > 0 {
        line.push_str(&format!("; horizon {} ticks", a.horizon_ticks));
        if a.lead_time_s.is_finite() {
            line.push_str(&format!(", predicted within {:.2} s", a.lead_time_s));
        }
        if a.predicted_deviation_mm.is_finite() {
            line.push_str(&format!(
                ", the tip predicted {:.2} mm off its plan",
                a.predicted_deviation_mm
            ));
        }
    }
    if a.kind == AlarmKind::OutsideEnvelope as u32 && a.contributor_count > 0 {
        let i = a.contributor_index[0] as usize;
        let v = schema.get(i);
        return format!(
            "ALARM #{} {state} {sev} {kind} at tick {} (onset {}): task parameter {} = {:.3} {} is outside the model's training envelope (bound {:.3})",
            a.alarm_id,
            a.header.tick,
            a.onset_tick,
            v.map_or("?", |v| v.name.as_str()),
            a.score,
            v.map_or("", |v| v.unit),
            a.threshold
        );
    }
    if a.kind == AlarmKind::Detection as u32
        && a.state == AlarmState::Raised as u32
        && a.score < a.threshold
    {
        line.push_str("; raised by a per-group CUSUM, a rate check, a drive check or the contact check (the smoothed NLL is below its threshold)");
    }
    if let Some(cause) = Cause::from_raw(a.cause).filter(|&c| c != Cause::Unexplained) {
        line.push_str(&format!("; points at {}", cause.describe()));
    }
    if !names.is_empty() {
        line.push_str(&format!("; top variables: {}", names.join(", ")));
    }
    line
}

/// Follows alarms and status until `stop` is set or `max_seconds` pass.
pub fn watch(
    config: &SabirConfig,
    stop: &StopFlag,
    max_seconds: Option<f64>,
) -> Result<(), DaemonError> {
    let node = ipc::create_node_with("monitor-watch", &config.ipc)?;
    let alarms = ipc::open_topic::<Alarm>(&node, &config.prefix, Topic::Alarm, &config.ipc)?
        .subscriber_builder()
        .create()
        .map_err(runtime("subscribing to alarms"))?;
    let status =
        ipc::open_topic::<MonitorStatus>(&node, &config.prefix, Topic::Status, &config.ipc)?
            .subscriber_builder()
            .create()
            .map_err(runtime("subscribing to status"))?;
    let started = monotonic_ns();
    let mut next_line = 0u64;
    let mut last_status: Option<MonitorStatus> = None;
    let mut last_status_ns = 0u64;
    // A reader that closed the pipe ends the watch cleanly (the node is dropped, exit 0).
    let mut out = std::io::stdout();
    macro_rules! line {
        ($($arg:tt)*) => {
            if writeln!(out, $($arg)*).and_then(|()| out.flush()).is_err() {
                return Ok(());
            }
        };
    }
    line!(
        "watching {} and {}",
        config.prefix.name(Topic::Alarm),
        config.prefix.name(Topic::Status)
    );
    while !stop.is_set() {
        if max_seconds.is_some_and(|s| (monotonic_ns() - started) as f64 * 1e-9 > s) {
            break;
        }
        while let Some(a) = alarms.receive().map_err(runtime("receiving alarms"))? {
            if a.header.check(PayloadKind::Alarm).is_ok() {
                line!("{}", describe_alarm(&a));
            }
        }
        while let Some(s) = status.receive().map_err(runtime("receiving status"))? {
            last_status = Some(*s);
            last_status_ns = monotonic_ns();
        }
        let now = monotonic_ns();
        if now >= next_line {
            next_line = now + 500_000_000;
            match &last_status {
                Some(s) if now - last_status_ns < 1_000_000_000 => line!(
                    "status: tick {} score {:.2} / threshold {:.2} | prediction {:.1} (lead {:.2} s, every {:.0} ms) | seen {} lost {} invalid {} | p99 {} us | alarms active {:#b}",
                    s.header.tick,
                    s.score,
                    s.threshold,
                    s.prediction_score,
                    s.prediction_lead_s,
                    s.prediction_refresh_s * 1e3,
                    s.samples_seen,
                    s.samples_lost,
                    s.invalid_samples,
                    s.proc_p99_ns / 1000,
                    s.active_alarms
                ),
                _ => line!("status: no monitor is publishing"),
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}
