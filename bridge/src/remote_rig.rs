//! One rig from the network, for a remote view (`sabir-console --zenoh`): its alarms, status,
//! heartbeats, needle and delegator state read back into the payloads the rig's processes
//! exchange ([`crate::decode`]), whether its bridge is on the network (its liveliness token),
//! and its operator commands sent through its bridge ([`crate::commands`]).
//!
//! A Zenoh client session like `sabir-bridge watch`'s: it subscribes and queries, and publishes
//! nothing. What it receives waits in Zenoh's channels until [`RemoteRig::drain`] takes it;
//! nothing here blocks but a command, which waits for its answer up to the timeout given.

use std::time::{Duration, SystemTime};

use sabir_config::TlsFiles;
use sabir_protocol::{Alarm, Heartbeat, MonitorStatus};
use serde_json::Value;
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};

use crate::decode::{self, Malformed, NeedleState, RobotSeen};
use crate::error::BridgeError;
use crate::network_command::NetworkCommand;
use crate::session::open_client;
use crate::signed_command::CommandSigner;
use crate::wire;

/// Something that arrived from the rig.
#[derive(Debug, Clone, PartialEq)]
pub enum RemoteEvent {
    /// An alarm publication (one its bridge verified, or passed on unchecked without a key).
    Alarm(Box<Alarm>),
    /// A monitor status.
    Status(Box<MonitorStatus>),
    /// A monitor heartbeat (one in ten of the monitor's).
    Heartbeat(Heartbeat),
    /// The needle from the controller's decimated state stream.
    Needle(NeedleState),
    /// The delegator's state, or why the bridge could not get it.
    Robot(RobotSeen),
    /// The rig's bridge is on the network.
    BridgeUp,
    /// The rig's bridge left the network (stopped, killed, or its host unreachable).
    BridgeGone,
    /// An object no bridge would publish (a newer bridge's, or not a bridge's at all).
    Malformed(Malformed),
}

/// The delegator's answer to a command sent over the network.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandAnswer {
    /// Whether the delegator accepted it.
    pub accepted: bool,
    /// The delegator's words.
    pub message: String,
    /// Its state line after the command.
    pub state_line: String,
    /// Its state after the command, when the reply carried it.
    pub robot: Option<RobotSeen>,
    /// Whose signature the bridge took (the common name of the certificate that signed).
    pub signer: String,
}

/// Checks that `rig` names one rig exactly (no wildcard or separator).
pub fn check_rig_name(rig: &str) -> Result<(), BridgeError> {
    if rig.is_empty() || rig.contains(['/', '*', '?', '#', '$']) {
        return Err(BridgeError::BadRig(rig.to_owned()));
    }
    Ok(())
}

/// What signs a client's commands: the identity in its TLS files (none over plain TCP, whose
/// commands a bridge that takes commands refuses).
pub fn signer_of(tls: Option<&TlsFiles>) -> Result<Option<CommandSigner>, BridgeError> {
    Ok(tls
        .map(|t| CommandSigner::from_files(&t.cert, &t.key))
        .transpose()?)
}

/// Sends `command` to rig `rig` on `session`, signed by `signer` (unsigned without one, which a
/// bridge that takes commands refuses), and waits up to `timeout` for the delegator's answer.
/// A refusal is an answer (`accepted` false); no answer at all (no bridge of that rig takes
/// commands, this certificate may not send them, the signature was not taken, the controller is
/// down) is [`BridgeError::NoAnswer`].
pub fn ask(
    session: &zenoh::Session,
    signer: Option<&CommandSigner>,
    rig: &str,
    command: NetworkCommand,
    timeout: Duration,
) -> Result<CommandAnswer, BridgeError> {
    check_rig_name(rig)?;
    let key = wire::key(rig, "command");
    let payload = match signer {
        Some(s) => s.sign(rig, command, SystemTime::now())?,
        None => command.payload(),
    };
    let replies = session
        .get(&key)
        .payload(payload)
        .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
        .target(zenoh::query::QueryTarget::All)
        .timeout(timeout)
        .wait()
        .map_err(|e| BridgeError::Zenoh(format!("querying {key}: {e}")))?;
    let reply = replies.recv().map_err(|_| {
        BridgeError::NoAnswer(format!(
            "no answer to {} on {key} within {} ms: rig {rig} takes no network commands, this certificate may not send them, or the rig is not on this network",
            command.name(),
            timeout.as_millis()
        ))
    })?;
    let text = |v: &Value, field: &str| v[field].as_str().unwrap_or("").to_owned();
    match reply.result() {
        Ok(sample) => {
            let body = sample.payload().try_to_string().unwrap_or_default();
            let v: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
            Ok(CommandAnswer {
                accepted: v["accepted"] == Value::Bool(true),
                message: text(&v, "message"),
                state_line: text(&v, "state"),
                signer: text(&v, "signer"),
                robot: decode::robot(&v["robot"]).ok(),
            })
        }
        Err(e) => {
            let body = e.payload().try_to_string().unwrap_or_default();
            let v: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
            Err(BridgeError::NoAnswer(format!(
                "rig {rig} did not pass {} on: {}",
                command.name(),
                if v["error"].is_string() {
                    text(&v, "error")
                } else {
                    body.into_owned()
                }
            )))
        }
    }
}

type Channel = Subscriber<FifoChannelHandler<Sample>>;

/// The subscriptions to one rig.
pub struct RemoteRig {
    rig: String,
    endpoint: String,
    session: zenoh::Session,
    /// What signs this client's commands: its TLS identity (none over plain TCP).
    signer: Option<CommandSigner>,
    alarm: Channel,
    status: Channel,
    heartbeat: Channel,
    state: Channel,
    robot: Channel,
    bridge: Channel,
}

impl RemoteRig {
    /// Connects to `endpoint` (a bridge in peer mode or a router; `tls` for a `tls/` one) and
    /// subscribes to rig `rig`'s topics and its bridge's liveliness.
    pub fn open(endpoint: &str, tls: Option<&TlsFiles>, rig: &str) -> Result<Self, BridgeError> {
        check_rig_name(rig)?;
        let signer = signer_of(tls)?;
        let session = open_client(endpoint, tls)?;
        let subscribe = |topic: &str| {
            session
                .declare_subscriber(wire::key(rig, topic))
                .wait()
                .map_err(|e| BridgeError::Zenoh(format!("subscribing to {topic}: {e}")))
        };
        let bridge = session
            .liveliness()
            .declare_subscriber(wire::key(rig, "bridge"))
            .history(true)
            .wait()
            .map_err(|e| BridgeError::Zenoh(format!("following the bridge's liveliness: {e}")))?;
        Ok(Self {
            rig: rig.to_owned(),
            endpoint: endpoint.to_owned(),
            alarm: subscribe("alarm")?,
            status: subscribe("status")?,
            heartbeat: subscribe("heartbeat")?,
            state: subscribe("state")?,
            robot: subscribe("robot")?,
            bridge,
            session,
            signer,
        })
    }

    /// The rig's name.
    pub fn rig(&self) -> &str {
        &self.rig
    }

    /// The endpoint connected to.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Everything that arrived since the last call, oldest first within each topic: the
    /// bridge's comings and goings, then alarms, status, heartbeats, needle and robot.
    pub fn drain(&self) -> Vec<RemoteEvent> {
        let mut out = Vec::new();
        while let Ok(Some(s)) = self.bridge.try_recv() {
            out.push(match s.kind() {
                SampleKind::Put => RemoteEvent::BridgeUp,
                SampleKind::Delete => RemoteEvent::BridgeGone,
            });
        }
        let mut take =
            |channel: &Channel, read: &dyn Fn(&Value) -> Result<RemoteEvent, Malformed>| {
                while let Ok(Some(s)) = channel.try_recv() {
                    let parsed = s
                        .payload()
                        .try_to_string()
                        .ok()
                        .and_then(|t| serde_json::from_str::<Value>(&t).ok());
                    out.push(match parsed {
                        Some(v) => read(&v).unwrap_or_else(RemoteEvent::Malformed),
                        None => RemoteEvent::Malformed(Malformed {
                            topic: "sample",
                            field: s.key_expr().as_str().to_owned(),
                            problem: "is not JSON".into(),
                        }),
                    });
                }
            };
        take(&self.alarm, &|v| {
            decode::alarm(v).map(|a| RemoteEvent::Alarm(Box::new(a)))
        });
        take(&self.status, &|v| {
            decode::status(v).map(|s| RemoteEvent::Status(Box::new(s)))
        });
        take(&self.heartbeat, &|v| {
            decode::heartbeat(v).map(RemoteEvent::Heartbeat)
        });
        take(&self.state, &|v| decode::state(v).map(RemoteEvent::Needle));
        take(&self.robot, &|v| decode::robot(v).map(RemoteEvent::Robot));
        out
    }

    /// Sends `command` through the rig's bridge, signed with this client's certificate
    /// ([`ask`]).
    pub fn command(
        &self,
        command: NetworkCommand,
        timeout: Duration,
    ) -> Result<CommandAnswer, BridgeError> {
        ask(
            &self.session,
            self.signer.as_ref(),
            &self.rig,
            command,
            timeout,
        )
    }

    /// Closes the session.
    pub fn close(self) {
        let _ = self.session.close().wait();
    }
}
