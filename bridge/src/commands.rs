//! Operator commands from the network (`bridge.zenoh-commands`, off by default): the bridge
//! answers queries on `sabir/<rig>/command` by passing each to the controller's operator
//! socket, where the delegator validates it exactly as it does `controller stop` or
//! `controller ack` typed on the rig's host, and replies with the delegator's answer.
//!
//! Who may send one is decided twice. Zenoh's access control on the certificate the peer
//! showed ([`crate::acl`]), at this bridge and at any router in between, keeps every other
//! peer from asking; and each command must carry its commander's signature
//! ([`crate::signed_command`]), checked here against the lab's CA and the signers' names
//! (`bridge.zenoh-command-signers`), so that behind a router the bridge still knows who sent
//! it and takes nothing the router made up or sent again.
//!
//! The commands are the ones an operator needs to make a running task safe or carry on after
//! a halt; none starts motion from rest, vouches for a new monitor, or injects a fault:
//!
//! | query payload (JSON, beside `signed`) | delegator request |
//! |---|---|
//! | `{"command": "stop"}` | stop: halt now, latched until acknowledged |
//! | `{"command": "resume"}` | acknowledge the halt: resume the task |
//! | `{"command": "retract"}` | acknowledge the halt: retract to the ready point |
//! | `{"command": "abort"}` | acknowledge the halt: drop the task and hold |
//!
//! The reply (`application/json`): `rig`, `command`, `signer` (the signature's common name),
//! `accepted` (the delegator's verdict),
//! `message` (its words), `state` (its state line) and `robot` (its state as
//! [`crate::wire::robot`] writes it). A query that names no single rig (a
//! wildcard), carries no known command or no good signature, or finds the controller
//! unreachable gets an error reply saying so. Every command and its outcome is logged with its
//! signer.
//!
//! The commands are served on a thread of their own: a controller slow to answer holds up
//! neither the bridge's loop nor Zenoh's.

use std::sync::atomic::Ordering;
use std::time::{Duration, SystemTime};

use controller::daemon::client::{ControlClient, describe};
use serde_json::json;
use tracing::{info, warn};
use zenoh::Wait;
use zenoh::bytes::Encoding;

use crate::error::BridgeError;
use crate::network_command::read_payload;
use crate::signed_command::SignatureCheck;
use crate::wire;
use crate::worker::Worker;

/// How long the controller has to answer one command.
const CONTROLLER_TIMEOUT: Duration = Duration::from_secs(2);

/// How often the serving thread looks at its stop flag while no query arrives.
const POLL: Duration = Duration::from_millis(100);

/// The serving thread; dropping it undeclares the queryable.
pub struct CommandDesk {
    _worker: Worker,
}

impl CommandDesk {
    /// Declares `sabir/<rig>/command` on `session` and serves it on a thread of its own,
    /// passing each command whose signature `signatures` takes to `controller`.
    pub fn start(
        session: &zenoh::Session,
        rig: &str,
        controller: ControlClient,
        signatures: SignatureCheck,
    ) -> Result<Self, BridgeError> {
        let key = wire::key(rig, "command");
        let queryable = session
            .declare_queryable(&key)
            .wait()
            .map_err(|e| BridgeError::Zenoh(format!("declaring the command queryable: {e}")))?;
        let rig_name = rig.to_owned();
        let signers = signatures.signers().to_vec();
        let worker = Worker::spawn("zenoh-commands", move |stopping| {
            while !stopping.load(Ordering::Acquire) {
                match queryable.recv_timeout(POLL) {
                    Ok(Some(query)) => answer(&query, &rig_name, &key, &controller, &signatures),
                    Ok(None) => {}
                    Err(_) => break, // the session is gone
                }
            }
            let _ = queryable.undeclare().wait();
        })
        .map_err(|e| BridgeError::Zenoh(format!("starting the command thread: {e}")))?;
        info!(
            "taking operator commands from zenoh on sabir/{rig}/command, signed by {}",
            signers.join(", ")
        );
        Ok(Self { _worker: worker })
    }
}

/// Answers one command query: refused unless it names this rig alone and a known command, and
/// carries a signature `signatures` takes; otherwise the delegator's answer.
fn answer(
    query: &zenoh::query::Query,
    rig: &str,
    key: &str,
    controller: &ControlClient,
    signatures: &SignatureCheck,
) {
    let asked = query.key_expr().as_str().to_owned();
    let refuse = |why: String| {
        warn!("zenoh command on {asked} refused: {why}");
        let v = json!({ "rig": rig, "error": why });
        if let Err(e) = query
            .reply_err(v.to_string())
            .encoding(Encoding::APPLICATION_JSON)
            .wait()
        {
            warn!("zenoh command reply: {e}");
        }
    };
    if asked != key {
        refuse(format!("a command names one rig: ask {key}, not {asked}"));
        return;
    }
    let payload = query.payload().and_then(|p| p.try_to_string().ok());
    let (command, parsed) = match read_payload(payload.as_deref()) {
        Ok(read) => read,
        Err(why) => return refuse(why),
    };
    let signer = match signatures.verify(&parsed, command, rig, SystemTime::now()) {
        Ok(name) => name,
        Err(why) => return refuse(format!("{} not taken: {why}", command.name())),
    };
    let (request, decision) = command.request();
    let reply = match controller.request(request, decision, [0.0; 8], CONTROLLER_TIMEOUT) {
        Ok(r) => r,
        Err(e) => {
            return refuse(format!(
                "{} signed by {signer} not passed on: {e}",
                command.name()
            ));
        }
    };
    let accepted = reply.accepted == 1;
    info!(
        command = command.name(),
        signer,
        accepted,
        "zenoh command for rig {rig}: {}",
        reply.message()
    );
    let v = json!({
        "rig": rig,
        "command": command.name(),
        "signer": signer,
        "accepted": accepted,
        "message": reply.message(),
        "state": describe(&reply),
        "robot": wire::robot(rig, &reply),
    });
    if let Err(e) = query
        .reply(key, v.to_string())
        .encoding(Encoding::APPLICATION_JSON)
        .wait()
    {
        warn!("zenoh command reply: {e}");
    }
}
