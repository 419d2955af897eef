//! The console's link to the running processes: subscriptions to the controller's software
//! sample and the monitor's alarms, status and heartbeat (iceoryx2, like any other client: safe
//! overflow, so a slow console loses its own oldest samples and never holds a publisher back),
//! and the delegator's operator socket for its state and the operator's actions.

use std::time::Duration;

use controller::daemon::client::ControlClient;
use iceoryx2::port::subscriber::Subscriber;
use sabir_config::SabirConfig;
use sabir_daemon_kit::runtime;
use sabir_protocol::ipc::{self, IpcNode, IpcService};
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{Alarm, Heartbeat, MonitorStatus, PayloadKind, SoftwareSample, Topic};

use crate::action::Action;
use crate::error::ConsoleError;
use crate::state::{Answer, ConsoleState, EntryLine, Needle};

/// How often the delegator's state is asked for, ns.
pub const ROBOT_POLL_NS: u64 = 100_000_000;

/// How long a request to the delegator may take before it counts as unanswered.
pub const REQUEST_TIMEOUT: Duration = Duration::from_millis(300);

/// The open subscriptions and the operator socket.
pub struct LiveFeed {
    _node: IpcNode,
    software: Subscriber<IpcService, SoftwareSample, ()>,
    alarms: Subscriber<IpcService, Alarm, ()>,
    status: Subscriber<IpcService, MonitorStatus, ()>,
    heartbeat: Subscriber<IpcService, Heartbeat, ()>,
    client: ControlClient,
    started_ns: u64,
    next_robot_poll_ns: u64,
    status_ns: Option<u64>,
    heartbeat_ns: Option<u64>,
}

impl LiveFeed {
    /// Opens the topics of `config`'s prefix (creating them if no process has yet: the console
    /// may start first) and the operator socket it names.
    pub fn open(config: &SabirConfig) -> Result<Self, ConsoleError> {
        let node = ipc::create_node_with("console", &config.ipc)?;
        macro_rules! subscribe {
            ($t:ty, $topic:expr, $what:literal) => {
                ipc::open_topic::<$t>(&node, &config.prefix, $topic, &config.ipc)?
                    .subscriber_builder()
                    .create()
                    .map_err(runtime(concat!("subscribing to ", $what)))?
            };
        }
        let software = subscribe!(SoftwareSample, Topic::Software, "software samples");
        let alarms = subscribe!(Alarm, Topic::Alarm, "alarms");
        let status = subscribe!(MonitorStatus, Topic::Status, "the monitor's status");
        let heartbeat = subscribe!(
            Heartbeat,
            Topic::MonitorHeartbeat,
            "the monitor's heartbeat"
        );
        Ok(Self {
            _node: node,
            software,
            alarms,
            status,
            heartbeat,
            client: ControlClient::connect(config).map_err(|e| {
                ConsoleError::Common(sabir_daemon_kit::Failure::Runtime(e.to_string()))
            })?,
            started_ns: monotonic_ns(),
            next_robot_poll_ns: 0,
            status_ns: None,
            heartbeat_ns: None,
        })
    }

    /// Takes everything that arrived into `state`, and asks the delegator for its state when due.
    pub fn poll(&mut self, state: &mut ConsoleState) -> Result<(), ConsoleError> {
        let now = monotonic_ns();
        let now_s = (now - self.started_ns) as f64 * 1e-9;
        state.now_s = now_s;
        // Only the newest software sample matters; the rest are dropped unread.
        let mut newest = None;
        while let Some(s) = self
            .software
            .receive()
            .map_err(runtime("receiving software samples"))?
        {
            if s.header.check(PayloadKind::Software).is_ok() {
                newest = Some(Needle::from_software(s.header.tick, &s.values));
            }
        }
        if newest.is_some() {
            state.needle = newest;
        }
        while let Some(a) = self.alarms.receive().map_err(runtime("receiving alarms"))? {
            if a.header.check(PayloadKind::Alarm).is_ok() {
                state.take_alarm(*a);
            }
        }
        while let Some(s) = self
            .status
            .receive()
            .map_err(runtime("receiving the monitor's status"))?
        {
            if s.header.check(PayloadKind::Status).is_ok() {
                state.take_status(*s, now_s);
                self.status_ns = Some(now);
            }
        }
        while let Some(h) = self
            .heartbeat
            .receive()
            .map_err(runtime("receiving the monitor's heartbeat"))?
        {
            if h.header.check(PayloadKind::Heartbeat).is_ok() {
                state.heartbeat = Some(*h);
                self.heartbeat_ns = Some(now);
            }
        }
        let age = |t: Option<u64>| t.map_or(f64::INFINITY, |t| (now - t) as f64 * 1e-6);
        state.status_age_ms = age(self.status_ns);
        state.heartbeat_age_ms = age(self.heartbeat_ns);
        if now >= self.next_robot_poll_ns {
            self.next_robot_poll_ns = now + ROBOT_POLL_NS;
            match self.client.request(
                sabir_protocol::ControlCommand::Status,
                0,
                [0.0; 8],
                REQUEST_TIMEOUT,
            ) {
                Ok(r) => state.take_robot(r),
                Err(e) => {
                    state.robot = None;
                    state.controller_error = Some(e.to_string());
                }
            }
        }
        Ok(())
    }

    /// Sends `action` and records the delegator's answer (and, for an accepted insert, the
    /// entry line the depth is measured along).
    pub fn send(&mut self, action: Action, state: &mut ConsoleState) {
        let (command, decision, params) = action.request();
        let answer = match self
            .client
            .request(command, decision, params, REQUEST_TIMEOUT)
        {
            Ok(r) => {
                let accepted = r.accepted == 1;
                if accepted
                    && let Action::Insert {
                        entry, yaw, pitch, ..
                    } = action
                {
                    state.entry = Some(EntryLine { entry, yaw, pitch });
                }
                state.take_robot(r);
                Answer {
                    action: action.describe(),
                    accepted: Some(accepted),
                    message: r.message().to_owned(),
                }
            }
            Err(e) => Answer {
                action: action.describe(),
                accepted: None,
                message: e.to_string(),
            },
        };
        state.take_answer(answer);
        // The state after the action, at once.
        self.next_robot_poll_ns = 0;
    }
}
