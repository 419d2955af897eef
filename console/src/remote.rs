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

/// The subscriptions to the remote rig and what the console has seen of it.
pub struct RemoteFeed {
    rig: RemoteRig,
    started_ns: u64,
    status_ns: Option<u64>,
    heartbeat_ns: Option<u64>,
    robot_ns: Option<u64>,
    bridge_gone_ns: Option<u64>,
    malformed: u64,
}

impl RemoteFeed {
    /// Connects to `endpoint` (with `tls` for a `tls/` one) and subscribes to rig `rig`.
    pub fn open(endpoint: &str, tls: Option<&TlsFiles>, rig: &str) -> Result<Self, ConsoleError> {
        Ok(Self {
            rig: RemoteRig::open(endpoint, tls, rig)?,
            started_ns: monotonic_ns(),
            status_ns: None,
            heartbeat_ns: None,
            robot_ns: None,
            bridge_gone_ns: None,
            malformed: 0,
        })
    }

    /// The console state this feed fills: remote, named after the rig and the endpoint.
    pub fn new_state(&self) -> ConsoleState {
        ConsoleState::remote(self.rig.rig(), self.rig.endpoint())
    }

    /// Takes everything that arrived into `state`.
    pub fn poll(&mut self, state: &mut ConsoleState) {
        let now = monotonic_ns();
        let now_s = (now - self.started_ns) as f64 * 1e-9;
        state.now_s = now_s;
        let mut malformed = None;
        for event in self.rig.drain() {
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
                    malformed = Some(m);
                }
            }
        }
        let age = |t: Option<u64>| t.map_or(f64::INFINITY, |t| (now - t) as f64 * 1e-6);
        state.status_age_ms = age(self.status_ns);
        state.heartbeat_age_ms = age(self.heartbeat_ns);
        if self.robot_ns.is_none_or(|t| now - t > ROBOT_STALE_NS) {
            state.robot = None;
            state.controller_error = Some(match self.robot_ns {
                Some(t) => format!(
                    "no state of the delegator from the rig's bridge for {:.1} s",
                    (now - t) as f64 * 1e-9
                ),
                None => "no state of the delegator from the rig's bridge yet".to_owned(),
            });
        }
        state.link_problem = match (self.bridge_gone_ns, malformed) {
            (Some(t), _) => Some(format!(
                "the rig's bridge left the network {:.1} s ago",
                (now - t) as f64 * 1e-9
            )),
            (None, Some(m)) => Some(format!("{m} ({} so far)", self.malformed)),
            (None, None) => state.link_problem.take().filter(|_| self.malformed > 0),
        };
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
                    self.robot_ns = Some(monotonic_ns());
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
