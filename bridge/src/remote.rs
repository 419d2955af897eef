//! The network's end of the bridge, for an operator's laptop or a safety officer's desk:
//!
//! - `sabir-bridge watch --zenoh ENDPOINT [--rig R]`: alarms as they arrive, with the motor or
//!   subsystem they point at and their top variables, and a status line per rig (what
//!   `monitor watch` shows on the rig's own host).
//! - `sabir-bridge fleet --zenoh ENDPOINT [--follow]`: every rig whose bridge is on the
//!   network (its liveliness token), with its delegator's state (idle, running, HALTED), its
//!   monitor's state, counters and newest alarm; with
//!   `--follow` the table is redrawn every 0.2 s or so and a rig whose bridge vanished stays
//!   listed as `gone`.
//!
//! - `sabir-bridge command --zenoh ENDPOINT --rig R stop|resume|retract|abort`: one operator
//!   command to a rig whose bridge takes them ([`crate::commands`]), and the delegator's
//!   answer.
//!
//! All are Zenoh clients of the endpoint given (a bridge in peer mode, or a router); a `tls/`
//! endpoint takes this end's certificate, key and the CA the far end's is checked against.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::{Duration, Instant};

use sabir_config::TlsFiles;
use sabir_protocol::runtime::StopFlag;
use serde_json::Value;
use zenoh::Wait;
use zenoh::sample::SampleKind;

use crate::error::BridgeError;
use crate::session::open_client;
use crate::wire::ROOT;

/// The rig of a key `sabir/<rig>/...`.
fn rig_of(key: &str) -> &str {
    key.split('/').nth(1).unwrap_or("?")
}

fn text(v: &Value, field: &str) -> String {
    match &v[field] {
        Value::String(s) => s.clone(),
        Value::Null => "-".into(),
        other => other.to_string(),
    }
}

fn number(v: &Value, field: &str, digits: usize) -> String {
    v[field]
        .as_f64()
        .map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// One line for an alarm object of [`crate::wire::alarm`].
pub fn describe_alarm(a: &Value) -> String {
    let mut line = format!(
        "rig {}: ALARM #{} {} {} {} at tick {} (onset {}): score {} vs threshold {}",
        text(a, "rig"),
        text(a, "alarm_id"),
        text(a, "state"),
        text(a, "severity"),
        text(a, "kind"),
        text(a, "tick"),
        text(a, "onset_tick"),
        number(a, "score", 2),
        number(a, "threshold", 2),
    );
    let cause = text(a, "cause");
    if cause != "unexplained" && cause != "-" {
        line.push_str(&format!("; points at {}", cause.replace('_', " ")));
    }
    if let Some(c) = a["contributors"].as_array().filter(|c| !c.is_empty()) {
        let names: Vec<String> = c
            .iter()
            .map(|x| format!("{} ({})", text(x, "variable"), number(x, "nats", 1)))
            .collect();
        line.push_str(&format!("; top variables: {}", names.join(", ")));
    }
    if a["authenticated"] == Value::Bool(false) {
        line.push_str(" [NOT AUTHENTICATED]");
    }
    line
}

/// One line for a status object of [`crate::wire::status`].
pub fn describe_status(s: &Value) -> String {
    let active = s["active_alarms"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(Value::as_str)
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_default();
    format!(
        "rig {}: status: tick {} score {} / threshold {} | seen {} lost {} invalid {} | p99 {} us | alarms active: {}",
        text(s, "rig"),
        text(s, "tick"),
        number(s, "score", 2),
        number(s, "threshold", 2),
        text(s, "samples_seen"),
        text(s, "samples_lost"),
        text(s, "invalid_samples"),
        s["proc_p99_ns"]
            .as_u64()
            .map_or("-".into(), |n| (n / 1000).to_string()),
        if active.is_empty() { "none" } else { &active }
    )
}

/// Writes a line to standard output; `false` once the reader has gone.
fn say(line: &str) -> bool {
    let mut out = std::io::stdout();
    writeln!(out, "{line}").and_then(|()| out.flush()).is_ok()
}

fn parse(sample: &zenoh::sample::Sample) -> Option<Value> {
    let text = sample.payload().try_to_string().ok()?;
    serde_json::from_str(&text).ok()
}

/// `sabir-bridge watch --zenoh ENDPOINT`: until `stop` or `max_seconds`.
pub fn watch(
    endpoint: &str,
    tls: Option<&TlsFiles>,
    rig: Option<&str>,
    stop: &StopFlag,
    max_seconds: Option<f64>,
) -> Result<(), BridgeError> {
    let session = open_client(endpoint, tls)?;
    let rig = rig.unwrap_or("*");
    let subscribe = |topic: &str| {
        session
            .declare_subscriber(format!("{ROOT}/{rig}/{topic}"))
            .wait()
            .map_err(|e| BridgeError::Zenoh(format!("subscribing to {topic}: {e}")))
    };
    let alarms = subscribe("alarm")?;
    let status = subscribe("status")?;
    if !say(&format!(
        "watching {ROOT}/{rig}/alarm and {ROOT}/{rig}/status on {endpoint}"
    )) {
        return Ok(());
    }
    let started = Instant::now();
    let mut latest: BTreeMap<String, (Value, Instant)> = BTreeMap::new();
    let mut next_line = Instant::now();
    while !stop.is_set() && max_seconds.is_none_or(|s| started.elapsed().as_secs_f64() < s) {
        while let Ok(Some(sample)) = alarms.recv_timeout(Duration::from_millis(5)) {
            if let Some(a) = parse(&sample)
                && !say(&describe_alarm(&a))
            {
                return Ok(());
            }
        }
        while let Ok(Some(sample)) = status.try_recv() {
            if let Some(s) = parse(&sample) {
                latest.insert(
                    rig_of(sample.key_expr().as_str()).to_owned(),
                    (s, Instant::now()),
                );
            }
        }
        if Instant::now() >= next_line {
            next_line = Instant::now() + Duration::from_millis(500);
            if latest.is_empty() && !say("status: no rig is publishing") {
                return Ok(());
            }
            for (name, (s, at)) in &latest {
                let line = if at.elapsed() < Duration::from_secs(1) {
                    describe_status(s)
                } else {
                    format!(
                        "rig {name}: status: none for {:.1} s",
                        at.elapsed().as_secs_f64()
                    )
                };
                if !say(&line) {
                    return Ok(());
                }
            }
        }
    }
    let _ = session.close().wait();
    Ok(())
}

/// What the fleet listing knows of one rig.
#[derive(Debug, Clone, PartialEq)]
struct RigRow {
    /// The summary its bridge gave, if it answered.
    summary: Option<Value>,
    /// When its bridge's liveliness token went away, if it did.
    gone_since: Option<Instant>,
    /// The delegator's newest state its bridge published, and when it arrived.
    robot: Option<(Value, Instant)>,
}

/// The delegator's state in a word or two: `idle`, `running`, `HALTED`, `unreachable` (the
/// bridge gets no answer from it) or `-` (nothing for a second).
fn robot_word(robot: Option<&(Value, Instant)>) -> String {
    match robot {
        Some((v, at)) if at.elapsed() < Duration::from_secs(1) => {
            if v["reachable"] == Value::Bool(false) {
                "unreachable".into()
            } else {
                match text(v, "state").as_str() {
                    "halted" => "HALTED".into(),
                    other => other.to_owned(),
                }
            }
        }
        _ => "-".into(),
    }
}

/// One row of the fleet table.
fn row(rig: &str, r: &RigRow) -> String {
    if let Some(t) = r.gone_since {
        return format!(
            "{rig:<16} gone: its bridge left the network {:.1} s ago",
            t.elapsed().as_secs_f64()
        );
    }
    let Some(s) = &r.summary else {
        return format!("{rig:<16} bridge alive, no summary answered");
    };
    let monitor = if s["monitor_up"] == Value::Bool(true) {
        "up".to_owned()
    } else {
        format!("DOWN ({})", text(s, "health"))
    };
    let last = match &s["last_alarm"] {
        Value::Null => "none".to_owned(),
        a => format!(
            "#{} {} {} {} ({}) at tick {}",
            text(a, "alarm_id"),
            text(a, "severity"),
            text(a, "kind"),
            text(a, "state"),
            text(a, "cause"),
            text(a, "tick")
        ),
    };
    format!(
        "{rig:<16} robot {:<11} monitor {monitor:<14} tick {:<10} seen {:<10} lost {:<6} p99 {:>4} us | {} raised | last alarm {last}",
        robot_word(r.robot.as_ref()),
        text(s, "tick"),
        text(s, "samples_seen"),
        text(s, "samples_lost"),
        s["proc_p99_ns"]
            .as_u64()
            .map_or("-".into(), |n| (n / 1000).to_string()),
        text(s, "alarms_raised"),
    )
}

/// The summaries the bridges answer within `timeout`, by rig.
fn summaries(session: &zenoh::Session, timeout: Duration) -> BTreeMap<String, Value> {
    let mut out = BTreeMap::new();
    if let Ok(replies) = session
        .get(format!("{ROOT}/*/summary"))
        .timeout(timeout)
        .wait()
    {
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result()
                && let Some(v) = parse(sample)
            {
                out.insert(rig_of(sample.key_expr().as_str()).to_owned(), v);
            }
        }
    }
    out
}

/// `sabir-bridge fleet --zenoh ENDPOINT`: the table once, or with `follow` redrawn every 0.2 s
/// or so until `stop` or `max_seconds`.
pub fn fleet(
    endpoint: &str,
    tls: Option<&TlsFiles>,
    timeout: Duration,
    follow: bool,
    stop: &StopFlag,
    max_seconds: Option<f64>,
) -> Result<(), BridgeError> {
    let session = open_client(endpoint, tls)?;
    let tokens = session
        .liveliness()
        .declare_subscriber(format!("{ROOT}/*/bridge"))
        .history(true)
        .wait()
        .map_err(|e| BridgeError::Zenoh(format!("following the rigs' liveliness: {e}")))?;
    // The delegators' states, published at 10 Hz: one arrives while the summaries are asked.
    let robots = session
        .declare_subscriber(format!("{ROOT}/*/robot"))
        .wait()
        .map_err(|e| BridgeError::Zenoh(format!("subscribing to the robots' state: {e}")))?;
    let mut rigs: BTreeMap<String, RigRow> = BTreeMap::new();
    let started = Instant::now();
    loop {
        // Which bridges came and went.
        while let Ok(Some(sample)) = tokens.recv_timeout(if rigs.is_empty() {
            timeout
        } else {
            Duration::from_millis(1)
        }) {
            let rig = rig_of(sample.key_expr().as_str()).to_owned();
            let entry = rigs.entry(rig).or_insert(RigRow {
                summary: None,
                gone_since: None,
                robot: None,
            });
            entry.gone_since = match sample.kind() {
                SampleKind::Put => None,
                SampleKind::Delete => entry.gone_since.or(Some(Instant::now())),
            };
        }
        let answers = summaries(&session, timeout);
        // Every live rig's delegator state, waiting up to three of its periods for one not
        // seen yet (a listing made once has just subscribed).
        let deadline = Instant::now() + 3 * crate::robot_report::ROBOT_REPORT_PERIOD;
        loop {
            while let Ok(Some(sample)) = robots.try_recv() {
                if let (Some(r), Some(v)) = (
                    rigs.get_mut(rig_of(sample.key_expr().as_str())),
                    parse(&sample),
                ) {
                    r.robot = Some((v, Instant::now()));
                }
            }
            let waiting = rigs
                .values()
                .any(|r| r.gone_since.is_none() && r.robot.is_none());
            let left = deadline.saturating_duration_since(Instant::now());
            if !waiting || left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(Duration::from_millis(10)));
        }
        for (rig, r) in rigs.iter_mut() {
            if r.gone_since.is_none() {
                r.summary = answers.get(rig).cloned();
            }
        }
        let mut lines = vec![format!(
            "fleet on {endpoint}: {} rig(s), {} gone",
            rigs.len(),
            rigs.values().filter(|r| r.gone_since.is_some()).count()
        )];
        lines.extend(rigs.iter().map(|(rig, r)| row(rig, r)));
        for line in &lines {
            if !say(line) {
                return Ok(());
            }
        }
        if !follow
            || stop.is_set()
            || max_seconds.is_some_and(|s| started.elapsed().as_secs_f64() >= s)
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    let _ = session.close().wait();
    Ok(())
}

/// Sends `command` to rig `rig` through `endpoint` and prints the delegator's answer. Accepted:
/// `Ok`; refused by the delegator: [`BridgeError::Refused`]; no answer within `timeout` (no
/// bridge of that rig takes commands, this certificate may not send them, the controller is
/// down): [`BridgeError::NoAnswer`].
pub fn command(
    endpoint: &str,
    tls: Option<&TlsFiles>,
    rig: &str,
    command: crate::network_command::NetworkCommand,
    timeout: Duration,
) -> Result<(), BridgeError> {
    crate::remote_rig::check_rig_name(rig)?;
    let signer = crate::remote_rig::signer_of(tls)?;
    let session = open_client(endpoint, tls)?;
    let answer = crate::remote_rig::ask(&session, signer.as_ref(), rig, command, timeout);
    let _ = session.close().wait();
    let answer = answer?;
    if !answer.accepted {
        return Err(BridgeError::Refused(format!(
            "rig {rig} refused {}: {}",
            command.name(),
            answer.message
        )));
    }
    sabir_protocol::outln!(
        "rig {rig}: {} (signed by {}): {}",
        command.name(),
        answer.signer,
        answer.message
    );
    sabir_protocol::outln!("rig {rig}: {}", answer.state_line);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn a_fleet_row_says_what_the_delegator_is_doing() {
        let summary = json!({
            "monitor_up": true, "health": "ok", "tick": 100, "samples_seen": 100,
            "samples_lost": 0, "proc_p99_ns": 9000, "alarms_raised": 1, "last_alarm": null,
        });
        let with = |robot: Option<Value>| RigRow {
            summary: Some(summary.clone()),
            gone_since: None,
            robot: robot.map(|v| (v, Instant::now())),
        };
        let halted = with(Some(json!({"reachable": true, "state": "halted"})));
        assert!(
            row("rig-a", &halted).contains("robot HALTED "),
            "{}",
            row("rig-a", &halted)
        );
        let down = with(Some(json!({"reachable": false, "error": "no reply"})));
        assert!(row("rig-a", &down).contains("robot unreachable "));
        assert!(row("rig-a", &with(None)).contains("robot -  "));
        let stale = RigRow {
            robot: Some((
                json!({"reachable": true, "state": "idle"}),
                Instant::now() - Duration::from_secs(2),
            )),
            ..with(None)
        };
        assert!(
            row("rig-a", &stale).contains("robot -  "),
            "a stale state is none"
        );
        assert!(row("rig-a", &halted).contains("monitor up"));
    }
}
