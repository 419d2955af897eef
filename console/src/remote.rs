//! The console's link to a rig on another host, through its bridge on Zenoh
//! ([`sabir_bridge::remote_rig`]): the monitor's alarms, status and heartbeat, the needle from
//! the decimated state stream and the delegator's state (asked for by the bridge at 10 Hz),
//! read into the same [`ConsoleState`] a local console fills; stop, resume, retract and abort
//! sent as network commands, which the rig's bridge passes to its delegator (when it takes
//! them: `bridge.zenoh-commands`, and this console's certificate allowed to command).

use std::time::Duration;

use sabir_bridge::decode::RobotSeen;
use sabir_bridge::remote_rig::{RemoteEvent, RemoteRig};
use sabir_config::TlsFiles;
use sabir_protocol::time::monotonic_ns;

use crate::action::{Action, NOT_OVER_THE_NETWORK};
use crate::error::ConsoleError;
use crate::state::{Answer, ConsoleState, Needle};

/// A delegator state older than this counts as none, ns (the bridge sends one every 100 ms).
pub const ROBOT_STALE_NS: u64 = 1_000_000_000;

/// How long a network command may take to be answered (the bridge gives the controller 2 s).
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(2500);

/// What the console has seen of a remote rig, and when: pure bookkeeping over the events
/// [`RemoteRig::drain`] gives, so its rules (staleness, a bridge gone, an unreadable object)
/// are tested without a network.
#[derive(Debug, Clone, Default)]
pub struct RemoteView {
    started_ns: u64,
    status_ns: Option<u64>,
    heartbeat_ns: Option<u64>,
    robot_ns: Option<u64>,
    bridge_gone_ns: Option<u64>,
    malformed: u64,
    last_malformed: Option<String>,
}

impl RemoteView {
    /// A view whose clock starts at `started_ns` (monotonic).
    pub fn new(started_ns: u64) -> Self {
        Self {
            started_ns,
            ..Self::default()
        }
    }

    /// Takes `events`, which arrived by `now` (monotonic ns), into `state`, and ages what did
    /// not come.
    pub fn apply(&mut self, events: Vec<RemoteEvent>, now: u64, state: &mut ConsoleState) {
        let now_s = now.saturating_sub(self.started_ns) as f64 * 1e-9;
        state.now_s = now_s;
        for event in events {
            match event {
                RemoteEvent::Alarm(a) => state.take_alarm(*a),
                RemoteEvent::Status(s) => {
                    state.take_status(*s, now_s);
                    self.status_ns = Some(now);
                }
                RemoteEvent::Heartbeat(h) => {
                    state.heartbeat = Some(h);
                    self.heartbeat_ns = Some(now);
                }
                RemoteEvent::Needle(n) => {
                    state.needle = Some(Needle {
                        tick: n.tick,
                        tip: n.tip_mm,
                        force: n.force_n,
                    });
                }
                RemoteEvent::Robot(RobotSeen::Answer(r)) => {
                    state.take_robot(*r);
                    self.robot_ns = Some(now);
                }
                RemoteEvent::Robot(RobotSeen::Unreachable(why)) => {
                    state.robot = None;
                    state.controller_error =
                        Some(format!("the rig's bridge gets no answer: {why}"));
                    self.robot_ns = Some(now);
                }
                RemoteEvent::BridgeUp => self.bridge_gone_ns = None,
                RemoteEvent::BridgeGone => self.bridge_gone_ns = Some(now),
                RemoteEvent::Malformed(m) => {
                    self.malformed += 1;
                    self.last_malformed = Some(m.to_string());
                }
            }
        }
        let age = |t: Option<u64>| t.map_or(f64::INFINITY, |t| now.saturating_sub(t) as f64 * 1e-6);
        state.status_age_ms = age(self.status_ns);
        state.heartbeat_age_ms = age(self.heartbeat_ns);
        if self
            .robot_ns
            .is_none_or(|t| now.saturating_sub(t) > ROBOT_STALE_NS)
        {
            state.robot = None;
            state.controller_error = Some(match self.robot_ns {
                Some(t) => format!(
                    "no state of the delegator from the rig's bridge for {:.1} s",
                    now.saturating_sub(t) as f64 * 1e-9
                ),
                None => "no state of the delegator from the rig's bridge yet".to_owned(),
            });
        }
        // The bridge gone first; otherwise the newest object that could not be read.
        state.link_problem = match (self.bridge_gone_ns, &self.last_malformed) {
            (Some(t), _) => Some(format!(
                "the rig's bridge left the network {:.1} s ago",
                now.saturating_sub(t) as f64 * 1e-9
            )),
            (None, Some(m)) => Some(format!("{m} ({} so far)", self.malformed)),
            (None, None) => None,
        };
    }

    /// Notes a delegator state that came with a command's answer at `now`.
    pub fn robot_seen(&mut self, now: u64) {
        self.robot_ns = Some(now);
    }
}

/// The subscriptions to the remote rig and what the console has seen of it.
pub struct RemoteFeed {
    rig: RemoteRig,
    view: RemoteView,
}

impl RemoteFeed {
    /// Connects to `endpoint` (with `tls` for a `tls/` one) and subscribes to rig `rig`.
    pub fn open(endpoint: &str, tls: Option<&TlsFiles>, rig: &str) -> Result<Self, ConsoleError> {
        Ok(Self {
            rig: RemoteRig::open(endpoint, tls, rig)?,
            view: RemoteView::new(monotonic_ns()),
        })
    }

    /// The console state this feed fills: remote, named after the rig and the endpoint.
    pub fn new_state(&self) -> ConsoleState {
        ConsoleState::remote(self.rig.rig(), self.rig.endpoint())
    }

    /// Takes everything that arrived into `state`.
    pub fn poll(&mut self, state: &mut ConsoleState) {
        let events = self.rig.drain();
        self.view.apply(events, monotonic_ns(), state);
    }

    /// Sends `action` through the rig's bridge and records the delegator's answer; what the
    /// network does not take is refused here.
    pub fn send(&mut self, action: Action, state: &mut ConsoleState) {
        let Some(command) = action.over_network() else {
            state.take_answer(Answer {
                action: action.describe(),
                accepted: Some(false),
                message: NOT_OVER_THE_NETWORK.to_owned(),
            });
            return;
        };
        let answer = match self.rig.command(command, COMMAND_TIMEOUT) {
            Ok(a) => {
                if let Some(RobotSeen::Answer(r)) = a.robot {
                    state.take_robot(*r);
                    self.view.robot_seen(monotonic_ns());
                }
                Answer {
                    action: action.describe(),
                    accepted: Some(a.accepted),
                    message: a.message,
                }
            }
            Err(e) => Answer {
                action: action.describe(),
                accepted: None,
                message: e.to_string(),
            },
        };
        state.take_answer(answer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures;
    use crate::state::MonitorLiveness;
    use sabir_bridge::decode::Malformed;
    use sabir_protocol::{AlarmState, MotionKind};

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_remote_rig_fills_the_same_state_and_ages_what_stops_coming() {
        let mut view = RemoteView::new(0);
        let mut state = ConsoleState::remote("rig-a", "tls/lab:7447");
        view.apply(
            vec![
                RemoteEvent::BridgeUp,
                RemoteEvent::Robot(RobotSeen::Answer(Box::new(fixtures::reply(
                    1,
                    MotionKind::Insert,
                    0.5,
                )))),
                RemoteEvent::Heartbeat(fixtures::heartbeat(true)),
                RemoteEvent::Status(Box::new(fixtures::status(-650.0))),
                RemoteEvent::Alarm(Box::new(fixtures::alarm(1, AlarmState::Raised, 100))),
            ],
            S,
            &mut state,
        );
        assert_eq!(state.robot.map(|r| r.state), Some(1));
        assert_eq!(state.liveness(), MonitorLiveness::Alive);
        assert_eq!(state.alarms.len(), 1);
        assert_eq!(state.link_problem, None);
        // 400 ms later, nothing new: the monitor still counts as alive remotely (500 ms).
        view.apply(Vec::new(), S + 400_000_000, &mut state);
        assert_eq!(state.liveness(), MonitorLiveness::Alive);
        // 1.2 s later: silent, and the delegator's state is none, with why.
        view.apply(Vec::new(), S + 1_200_000_000, &mut state);
        assert_eq!(state.liveness(), MonitorLiveness::Silent);
        assert_eq!(state.robot, None);
        assert!(
            state
                .controller_error
                .as_deref()
                .is_some_and(|e| e.contains("for 1.2 s")),
            "{:?}",
            state.controller_error
        );
    }

    #[test]
    fn a_bridge_gone_and_an_unreadable_object_are_named_and_a_return_clears_them() {
        let mut view = RemoteView::new(0);
        let mut state = ConsoleState::remote("rig-a", "tcp/lab:7447");
        let bad = Malformed {
            topic: "alarm",
            field: "kind".into(),
            problem: "names no known value (\"tremor\")".into(),
        };
        view.apply(vec![RemoteEvent::Malformed(bad)], S, &mut state);
        let problem = state.link_problem.clone().unwrap();
        assert!(
            problem.contains("field `kind`") && problem.contains("(1 so far)"),
            "{problem}"
        );
        view.apply(vec![RemoteEvent::BridgeGone], 2 * S, &mut state);
        view.apply(Vec::new(), 3 * S, &mut state);
        assert_eq!(
            state.link_problem.as_deref(),
            Some("the rig's bridge left the network 1.0 s ago")
        );
        // Back on the network: the gone line goes, the unreadable object's stays.
        view.apply(vec![RemoteEvent::BridgeUp], 4 * S, &mut state);
        assert_eq!(state.link_problem, Some(problem));
    }

    #[test]
    fn a_bridge_that_cannot_reach_the_delegator_says_so() {
        let mut view = RemoteView::new(0);
        let mut state = ConsoleState::remote("rig-a", "tcp/lab:7447");
        view.apply(
            vec![RemoteEvent::Robot(RobotSeen::Unreachable(
                "no reply within 300 ms".into(),
            ))],
            S,
            &mut state,
        );
        assert_eq!(state.robot, None);
        assert_eq!(
            state.controller_error.as_deref(),
            Some("the rig's bridge gets no answer: no reply within 300 ms")
        );
    }
}
