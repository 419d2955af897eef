//! What the console shows, as plain data: the delegator's newest answer, the needle from the
//! controller's software sample, the monitor's status and heartbeat, the alarms, and the
//! operator's last action with its answer. The live feed fills it; the view draws it; tests build
//! it by hand. Nothing here talks to a process.

use std::collections::VecDeque;

use sabir_protocol::schema::{SW_FORCE, SW_TIP_POSE};
use sabir_protocol::{Alarm, AlarmState, ControlReply, Health, Heartbeat, MonitorStatus};

use crate::form::TaskForm;

/// Seconds of score history the chart shows.
pub const SCORE_HISTORY_S: f64 = 10.0;

/// Alarms kept in the list (the oldest are dropped).
pub const MAX_ALARMS: usize = 64;

/// A heartbeat older than this means the monitor is silent, ms (the controller's dead-man
/// default is 100 ms; the console's own view is only informative).
pub const SILENT_AFTER_MS: f64 = 200.0;

/// The same for a remote rig, ms: its bridge passes one heartbeat in ten (10 Hz by default)
/// over a network that may hold one up.
pub const REMOTE_SILENT_AFTER_MS: f64 = 500.0;

/// The needle as the controller's newest software sample has it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Needle {
    /// Tick of the sample.
    pub tick: u64,
    /// Tip position from the encoders' forward kinematics, mm.
    pub tip: [f64; 3],
    /// Estimated force on the needle, N.
    pub force: [f64; 3],
}

impl Needle {
    /// The needle part of a software sample's values.
    pub fn from_software(tick: u64, values: &[f64]) -> Self {
        let mut tip = [0.0; 3];
        let mut force = [0.0; 3];
        tip.copy_from_slice(&values[SW_TIP_POSE..SW_TIP_POSE + 3]);
        force.copy_from_slice(&values[SW_FORCE..SW_FORCE + 3]);
        Self { tick, tip, force }
    }

    /// Magnitude of the estimated force, N.
    pub fn force_norm(&self) -> f64 {
        self.force.iter().map(|f| f * f).sum::<f64>().sqrt()
    }
}

/// How the monitor looks from here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MonitorLiveness {
    /// Fresh heartbeats, healthy and armed.
    Alive,
    /// Fresh heartbeats that say degraded, stopping or not armed: it cannot vouch.
    Degraded,
    /// No heartbeat for [`ConsoleState::silent_after_ms`], or none ever.
    Silent,
}

/// One alarm in the list: its newest publication.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmEntry {
    /// The newest publication of the alarm (raised, updated or cleared).
    pub alarm: Alarm,
    /// The tick at which it was first seen raised (or first seen at all).
    pub first_tick: u64,
}

/// The line an insert task enters along: its entry point and needle axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EntryLine {
    /// Entry point on the tissue surface, mm.
    pub entry: [f64; 3],
    /// Needle axis yaw, rad.
    pub yaw: f64,
    /// Needle axis pitch, rad.
    pub pitch: f64,
}

/// What the operator is doing.
#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    /// Watching; single keys act.
    Watch,
    /// Filling in a task (insert or move).
    Form(TaskForm),
    /// Asked to confirm an action with y.
    Confirm(crate::action::Action),
}

/// The delegator's answer to the operator's last action.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// What was asked, in words.
    pub action: String,
    /// Whether the delegator accepted it (`None`: it did not answer).
    pub accepted: Option<bool>,
    /// The delegator's message, or why there was no answer.
    pub message: String,
}

/// Everything the console shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ConsoleState {
    /// The service prefix the console watches.
    pub prefix: String,
    /// The delegator's newest status answer.
    pub robot: Option<ControlReply>,
    /// Why the last status request failed, if it did.
    pub controller_error: Option<String>,
    /// The newest refusal the delegator gave the operator (kept until the next accepted action).
    pub last_refusal: Option<String>,
    /// The insertion line of the task this console submitted, for the depth.
    pub entry: Option<EntryLine>,
    /// The needle from the newest software sample.
    pub needle: Option<Needle>,
    /// The monitor's newest status.
    pub status: Option<MonitorStatus>,
    /// Age of the newest status, ms.
    pub status_age_ms: f64,
    /// The newest heartbeat.
    pub heartbeat: Option<Heartbeat>,
    /// Age of the newest heartbeat, ms.
    pub heartbeat_age_ms: f64,
    /// (seconds since the console started, smoothed score) of the last [`SCORE_HISTORY_S`].
    pub scores: VecDeque<(f64, f64)>,
    /// Alarms, newest first, one entry per alarm id.
    pub alarms: Vec<AlarmEntry>,
    /// Index of the selected alarm in `alarms`.
    pub selected: usize,
    /// What the operator is doing.
    pub mode: Mode,
    /// The answer to the last action.
    pub answer: Option<Answer>,
    /// Seconds since the console started (the clock of `scores`).
    pub now_s: f64,
    /// Whether the rig is remote (reached through Zenoh): only stop, resume, retract and
    /// abort can be sent.
    pub remote: bool,
    /// A heartbeat older than this means the monitor is silent, ms.
    pub silent_after_ms: f64,
    /// What is wrong with the link to a remote rig (its bridge gone, an object it could not
    /// read), if anything.
    pub link_problem: Option<String>,
}

impl ConsoleState {
    /// An empty console for `prefix`.
    pub fn new(prefix: &str) -> Self {
        Self {
            prefix: prefix.to_owned(),
            robot: None,
            controller_error: None,
            last_refusal: None,
            entry: None,
            needle: None,
            status: None,
            status_age_ms: f64::INFINITY,
            heartbeat: None,
            heartbeat_age_ms: f64::INFINITY,
            scores: VecDeque::new(),
            alarms: Vec::new(),
            selected: 0,
            mode: Mode::Watch,
            answer: None,
            now_s: 0.0,
            remote: false,
            silent_after_ms: SILENT_AFTER_MS,
            link_problem: None,
        }
    }

    /// The console of rig `rig` reached through Zenoh at `endpoint`.
    pub fn remote(rig: &str, endpoint: &str) -> Self {
        Self {
            remote: true,
            silent_after_ms: REMOTE_SILENT_AFTER_MS,
            ..Self::new(&format!("rig {rig} via {endpoint}"))
        }
    }

    /// Takes a monitor status at `now_s`, and its score into the chart's history.
    pub fn take_status(&mut self, status: MonitorStatus, now_s: f64) {
        self.now_s = now_s;
        self.status = Some(status);
        self.status_age_ms = 0.0;
        if status.score.is_finite() {
            self.scores.push_back((now_s, status.score));
        }
        while self
            .scores
            .front()
            .is_some_and(|&(t, _)| t < now_s - SCORE_HISTORY_S)
        {
            self.scores.pop_front();
        }
    }

    /// Takes an alarm publication: a new alarm goes on top, a known one is updated in place.
    pub fn take_alarm(&mut self, alarm: Alarm) {
        if let Some(e) = self
            .alarms
            .iter_mut()
            .find(|e| e.alarm.alarm_id == alarm.alarm_id && e.alarm.boot_nonce == alarm.boot_nonce)
        {
            e.alarm = alarm;
            return;
        }
        self.alarms.insert(
            0,
            AlarmEntry {
                alarm,
                first_tick: alarm.header.tick,
            },
        );
        self.alarms.truncate(MAX_ALARMS);
        // The newest alarm is the one an operator needs: select it.
        self.selected = 0;
    }

    /// Takes the delegator's status answer.
    pub fn take_robot(&mut self, reply: ControlReply) {
        self.robot = Some(reply);
        self.controller_error = None;
    }

    /// Takes the answer to an operator's action.
    pub fn take_answer(&mut self, answer: Answer) {
        match answer.accepted {
            Some(false) => self.last_refusal = Some(answer.message.clone()),
            Some(true) => self.last_refusal = None,
            None => {}
        }
        self.answer = Some(answer);
    }

    /// How the monitor looks from here.
    pub fn liveness(&self) -> MonitorLiveness {
        match &self.heartbeat {
            Some(h) if self.heartbeat_age_ms <= self.silent_after_ms => {
                if h.health == Health::Ok as u32 && h.armed == 1 {
                    MonitorLiveness::Alive
                } else {
                    MonitorLiveness::Degraded
                }
            }
            _ => MonitorLiveness::Silent,
        }
    }

    /// The selected alarm, if any.
    pub fn selected_alarm(&self) -> Option<&AlarmEntry> {
        self.alarms.get(self.selected)
    }

    /// Alarms raised and not cleared.
    pub fn active_alarms(&self) -> usize {
        self.alarms
            .iter()
            .filter(|e| e.alarm.state != AlarmState::Cleared as u32)
            .count()
    }

    /// Moves the selection by `delta` entries, within the list.
    pub fn move_selection(&mut self, delta: isize) {
        if self.alarms.is_empty() {
            self.selected = 0;
            return;
        }
        let last = self.alarms.len() as isize - 1;
        self.selected = (self.selected as isize + delta).clamp(0, last) as usize;
    }

    /// The tip's depth past the entry point of the insert task this console submitted, mm
    /// (negative: short of it), along the task's needle axis; `None` without both.
    pub fn depth_mm(&self) -> Option<f64> {
        let (line, needle) = (self.entry?, self.needle?);
        let axis = sabir_robot::kinematics::axis_of(line.yaw, line.pitch);
        Some(
            (0..3)
                .map(|k| (needle.tip[k] - line.entry[k]) * axis[k])
                .sum(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures;

    #[test]
    fn an_alarm_is_one_entry_from_raised_to_cleared_and_the_newest_is_selected() {
        let mut s = ConsoleState::new("t");
        s.take_alarm(fixtures::alarm(1, AlarmState::Raised, 100));
        s.take_alarm(fixtures::alarm(2, AlarmState::Raised, 200));
        s.move_selection(1);
        assert_eq!(s.selected, 1);
        s.take_alarm(fixtures::alarm(1, AlarmState::Cleared, 300));
        assert_eq!(s.alarms.len(), 2);
        assert_eq!(s.alarms[1].alarm.state, AlarmState::Cleared as u32);
        assert_eq!(s.alarms[1].first_tick, 100);
        assert_eq!(s.active_alarms(), 1);
        s.take_alarm(fixtures::alarm(3, AlarmState::Raised, 400));
        assert_eq!(s.selected, 0);
        assert_eq!(s.alarms[0].alarm.alarm_id, 3);
    }

    #[test]
    fn the_score_history_keeps_the_last_ten_seconds() {
        let mut s = ConsoleState::new("t");
        for i in 0..300 {
            s.take_status(fixtures::status(-700.0 + i as f64), i as f64 * 0.1);
        }
        let (first, _) = *s.scores.front().unwrap();
        assert!((first - 19.9).abs() < 1e-9, "{first}");
        assert_eq!(s.scores.len(), 101);
    }

    #[test]
    fn a_stale_heartbeat_is_silent_and_an_unarmed_one_degraded() {
        let mut s = ConsoleState::new("t");
        assert_eq!(s.liveness(), MonitorLiveness::Silent);
        s.heartbeat = Some(fixtures::heartbeat(true));
        s.heartbeat_age_ms = 10.0;
        assert_eq!(s.liveness(), MonitorLiveness::Alive);
        s.heartbeat = Some(fixtures::heartbeat(false));
        assert_eq!(s.liveness(), MonitorLiveness::Degraded);
        s.heartbeat_age_ms = 500.0;
        assert_eq!(s.liveness(), MonitorLiveness::Silent);
    }

    #[test]
    fn a_refusal_is_kept_until_an_action_is_accepted() {
        let mut s = ConsoleState::new("t");
        let answer = |accepted| Answer {
            action: "insert".into(),
            accepted,
            message: "entry outside the workspace".into(),
        };
        s.take_answer(answer(Some(false)));
        assert_eq!(
            s.last_refusal.as_deref(),
            Some("entry outside the workspace")
        );
        s.take_answer(answer(None));
        assert!(s.last_refusal.is_some());
        s.take_answer(answer(Some(true)));
        assert!(s.last_refusal.is_none());
    }
}
