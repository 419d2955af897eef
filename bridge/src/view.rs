//! What the bridge knows of its rig: the newest monitor status and heartbeat and when they
//! arrived, the alarms raised since the bridge started (by kind and severity), the newest
//! alarm, and what it refused. Pure: every update says what time it is, so the freshness rules
//! are tested without a clock.

use std::collections::BTreeMap;

use sabir_protocol::{
    Alarm, AlarmKind, AlarmState, Cause, Health, Heartbeat, MonitorStatus, Severity,
};

/// How the bridge judged a signed sample (an alarm or a heartbeat).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Authenticity {
    /// Its tag verifies with the services' key.
    Verified,
    /// Its tag does not verify: not the monitor's (or not this rig's key).
    Forged,
    /// The bridge has no key (`security.key-file` unset): nothing can be verified.
    Unchecked,
}

/// The newest heartbeat and what the bridge made of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeartbeatSeen {
    /// The heartbeat.
    pub heartbeat: Heartbeat,
    /// When it arrived, monotonic ns.
    pub received_ns: u64,
    /// Its tag.
    pub authenticity: Authenticity,
}

/// Samples the bridge refused, by why.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Refused {
    /// Alarms whose tag did not verify.
    pub forged_alarms: u64,
    /// Heartbeats whose tag did not verify.
    pub forged_heartbeats: u64,
    /// Heartbeats with a good tag that were still not believed: replayed (not newer than the
    /// newest of their monitor run), from a retired monitor run, or from a publisher other than
    /// the live monitor's (see [`crate::heartbeat_latch`]).
    pub replayed_heartbeats: u64,
    /// Samples of another protocol version or payload kind.
    pub bad_headers: u64,
}

/// How long without a status or an authenticated heartbeat before the monitor counts as
/// silent. A heartbeat older than the dead-man's timeout would not let the delegator allow
/// motion either; a status is late after a few of its periods.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Freshness {
    /// A status older than this is stale, ns.
    pub status_ns: u64,
    /// A heartbeat older than this is stale, ns.
    pub heartbeat_ns: u64,
}

impl Freshness {
    /// From the configuration: a status is stale after four of its periods (at least 200 ms),
    /// a heartbeat after the controller's dead-man timeout.
    pub fn from_config(config: &sabir_config::SabirConfig) -> Self {
        Self {
            status_ns: (4 * config.monitor.status_period_ns).max(200_000_000),
            heartbeat_ns: config.controller.safety.heartbeat_timeout_ns,
        }
    }
}

/// The rig as the bridge sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct RigView {
    /// When the bridge started, monotonic ns: alarms published before it are history, not
    /// counted.
    pub started_ns: u64,
    /// The freshness rules.
    pub freshness: Freshness,
    /// The newest status and when it arrived (monotonic ns).
    pub status: Option<(MonitorStatus, u64)>,
    /// The newest monitor heartbeat.
    pub heartbeat: Option<HeartbeatSeen>,
    /// Alarms raised since the bridge started, by kind and severity (raw values, so an unknown
    /// kind from a newer monitor is still counted).
    pub raised: BTreeMap<(u32, u32), u64>,
    /// The newest alarm publication (raised, updated or cleared) and when it arrived.
    pub last_alarm: Option<(Alarm, u64)>,
    /// What was refused.
    pub refused: Refused,
}

impl RigView {
    /// A view of nothing yet, the bridge started at `started_ns`.
    pub fn new(started_ns: u64, freshness: Freshness) -> Self {
        Self {
            started_ns,
            freshness,
            status: None,
            heartbeat: None,
            raised: BTreeMap::new(),
            last_alarm: None,
            refused: Refused::default(),
        }
    }

    /// Takes a status sample that arrived at `now_ns`.
    pub fn note_status(&mut self, status: MonitorStatus, now_ns: u64) {
        self.status = Some((status, now_ns));
    }

    /// Takes a heartbeat that arrived at `now_ns`; a forged one is counted and otherwise
    /// ignored (it must not make a dead monitor look alive).
    pub fn note_heartbeat(
        &mut self,
        heartbeat: Heartbeat,
        authenticity: Authenticity,
        now_ns: u64,
    ) {
        if authenticity == Authenticity::Forged {
            self.refused.forged_heartbeats += 1;
            return;
        }
        self.heartbeat = Some(HeartbeatSeen {
            heartbeat,
            received_ns: now_ns,
            authenticity,
        });
    }

    /// Counts a heartbeat with a good tag that the latch refused (a replay or an impostor).
    pub fn note_replayed_heartbeat(&mut self) {
        self.refused.replayed_heartbeats += 1;
    }

    /// Takes an alarm publication that arrived at `now_ns`; a forged one is counted and
    /// otherwise ignored. A raise published after the bridge started counts.
    pub fn note_alarm(&mut self, alarm: Alarm, authenticity: Authenticity, now_ns: u64) {
        if authenticity == Authenticity::Forged {
            self.refused.forged_alarms += 1;
            return;
        }
        if alarm.state == AlarmState::Raised as u32 && alarm.header.mono_ns >= self.started_ns {
            *self.raised.entry((alarm.kind, alarm.severity)).or_default() += 1;
        }
        self.last_alarm = Some((alarm, now_ns));
    }

    /// Counts a sample of another protocol version or kind.
    pub fn note_bad_header(&mut self) {
        self.refused.bad_headers += 1;
    }

    /// The newest status if it is fresh at `now_ns`.
    pub fn fresh_status(&self, now_ns: u64) -> Option<&MonitorStatus> {
        self.status
            .as_ref()
            .filter(|(_, at)| now_ns.saturating_sub(*at) <= self.freshness.status_ns)
            .map(|(s, _)| s)
    }

    /// The newest heartbeat if it is fresh at `now_ns`.
    pub fn fresh_heartbeat(&self, now_ns: u64) -> Option<&HeartbeatSeen> {
        self.heartbeat
            .as_ref()
            .filter(|h| now_ns.saturating_sub(h.received_ns) <= self.freshness.heartbeat_ns)
    }

    /// Whether the monitor vouches for the robot at `now_ns` as the delegator's dead-man would
    /// judge it from here: a fresh heartbeat of the monitor, healthy and armed, and (with a key)
    /// authenticated; and a fresh status.
    pub fn monitor_vouches(&self, now_ns: u64) -> bool {
        let heartbeat = self
            .fresh_heartbeat(now_ns)
            .is_some_and(|h| h.heartbeat.vouches() && h.authenticity != Authenticity::Forged);
        heartbeat && self.fresh_status(now_ns).is_some()
    }

    /// One line for systemd's `STATUS=` (what `systemctl status sabir-bridge` shows).
    pub fn summary(&self, rig: &str, now_ns: u64) -> String {
        let monitor = match (self.fresh_heartbeat(now_ns), self.fresh_status(now_ns)) {
            (None, _) => "no monitor heartbeat".to_owned(),
            (Some(h), _) if !h.heartbeat.vouches() => {
                format!(
                    "monitor {}",
                    health_name(h.heartbeat.health, h.heartbeat.armed)
                )
            }
            (Some(_), None) => "monitor alive, no status".to_owned(),
            (Some(_), Some(s)) => {
                let mut line = "monitor ok: ".to_owned();
                let _ = s.write_counters(&mut line);
                line
            }
        };
        let raised: u64 = self.raised.values().sum();
        let last = self.last_alarm.as_ref().map_or(String::new(), |(a, _)| {
            format!(
                "; last alarm #{} {} {}",
                a.alarm_id,
                kind_name(a.kind),
                state_name(a.state)
            )
        });
        format!("rig {rig}: {monitor}; {raised} alarms raised{last}")
    }
}

/// A kind's name for labels and lines (`detection`, `stale_input`, ...; `unknown` otherwise).
pub fn kind_name(raw: u32) -> &'static str {
    match AlarmKind::from_raw(raw) {
        Some(AlarmKind::Detection) => "detection",
        Some(AlarmKind::Prediction) => "prediction",
        Some(AlarmKind::StaleInput) => "stale_input",
        Some(AlarmKind::InvalidSample) => "invalid_sample",
        Some(AlarmKind::ModelMismatch) => "model_mismatch",
        Some(AlarmKind::MonitorOverload) => "monitor_overload",
        Some(AlarmKind::OutsideEnvelope) => "outside_envelope",
        None => "unknown",
    }
}

/// A severity's name for labels (`info`, `warning`, `critical`; `unknown` otherwise).
pub fn severity_name(raw: u32) -> &'static str {
    match Severity::from_raw(raw) {
        Some(Severity::Info) => "info",
        Some(Severity::Warning) => "warning",
        Some(Severity::Critical) => "critical",
        None => "unknown",
    }
}

/// An alarm state's name (`raised`, `updated`, `cleared`; `unknown` otherwise).
pub fn state_name(raw: u32) -> &'static str {
    match AlarmState::from_raw(raw) {
        Some(AlarmState::Raised) => "raised",
        Some(AlarmState::Updated) => "updated",
        Some(AlarmState::Cleared) => "cleared",
        None => "unknown",
    }
}

/// A cause's name for labels (`motor_rear1`, `needle_tissue`, ...).
pub fn cause_name(raw: u32) -> String {
    Cause::from_raw(raw)
        .map_or_else(|| "unknown".to_owned(), |c| c.describe())
        .replace(' ', "_")
        .to_lowercase()
}

/// A heartbeat's health in words: `ok`, `unarmed` (healthy but unable to raise every alarm),
/// `degraded`, `stopping`, `unknown`.
pub fn health_name(health: u32, armed: u32) -> &'static str {
    match health {
        h if h == Health::Ok as u32 && armed == 1 => "ok",
        h if h == Health::Ok as u32 => "unarmed",
        h if h == Health::Degraded as u32 => "degraded",
        h if h == Health::Stopping as u32 => "stopping",
        _ => "unknown",
    }
}
