//! The operator commands the network may send (stop, resume, retract, abort): their names on the
//! wire, the query payload that asks for each, and the delegator request each becomes. Both ends
//! use it: the rig's bridge ([`crate::commands`]) to read a query, and the remote clients
//! ([`crate::remote_rig`], the console) to ask.

use sabir_protocol::{AckDecision, ControlCommand};
use serde_json::{Value, json};

/// An operator command the network may send.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetworkCommand {
    /// Halt motion now (latched until acknowledged).
    Stop,
    /// After a halt: carry on with the task.
    Resume,
    /// After a halt: retract to the ready point and stop.
    Retract,
    /// After a halt: drop the task and hold.
    Abort,
}

impl NetworkCommand {
    /// Every command, as its name on the wire.
    pub const ALL: [(&'static str, Self); 4] = [
        ("stop", Self::Stop),
        ("resume", Self::Resume),
        ("retract", Self::Retract),
        ("abort", Self::Abort),
    ];

    /// The command named `name`, `None` for any other name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, c)| c)
    }

    /// Its name on the wire.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, c)| *c == self)
            .map_or("?", |(n, _)| n)
    }

    /// The delegator request it becomes: a command and, for acknowledgements, the decision.
    pub fn request(self) -> (ControlCommand, u32) {
        match self {
            Self::Stop => (ControlCommand::Stop, 0),
            Self::Resume => (ControlCommand::Acknowledge, AckDecision::Resume as u32),
            Self::Retract => (ControlCommand::Acknowledge, AckDecision::Retract as u32),
            Self::Abort => (ControlCommand::Acknowledge, AckDecision::Abort as u32),
        }
    }

    /// The query payload that asks for it, unsigned (a bridge that takes commands refuses it:
    /// [`crate::signed_command::CommandSigner::sign`] makes the payload it takes).
    pub fn payload(self) -> String {
        json!({ "command": self.name() }).to_string()
    }
}

/// Reads the command a query's payload asks for, or says what is wrong with it.
pub fn parse_payload(payload: Option<&str>) -> Result<NetworkCommand, String> {
    read_payload(payload).map(|(command, _)| command)
}

/// The command a query's payload asks for and the payload as JSON (for its signature), or
/// what is wrong with it.
pub fn read_payload(payload: Option<&str>) -> Result<(NetworkCommand, Value), String> {
    let names = || {
        NetworkCommand::ALL
            .iter()
            .map(|(n, _)| *n)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let text =
        payload.ok_or_else(|| format!("no payload: send {{\"command\": one of {}}}", names()))?;
    let v: Value = serde_json::from_str(text).map_err(|e| format!("payload is not JSON: {e}"))?;
    let name = v["command"]
        .as_str()
        .ok_or_else(|| format!("payload has no \"command\" string: {text}"))?;
    let command = NetworkCommand::from_name(name)
        .ok_or_else(|| format!("unknown command {name:?}: the network may send {}", names()))?;
    Ok((command, v))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_four_commands_parse_and_each_maps_to_its_delegator_request() {
        for (name, c) in NetworkCommand::ALL {
            assert_eq!(parse_payload(Some(&c.payload())), Ok(c));
            assert_eq!(c.name(), name);
        }
        assert_eq!(NetworkCommand::Stop.request(), (ControlCommand::Stop, 0));
        assert_eq!(
            NetworkCommand::Retract.request(),
            (ControlCommand::Acknowledge, AckDecision::Retract as u32)
        );
        for bad in [
            None,
            Some("stop"),
            Some("{}"),
            Some(r#"{"command": "insert"}"#),
            Some(r#"{"command": "accept-monitor"}"#),
        ] {
            let err = parse_payload(bad).unwrap_err();
            assert!(
                err.contains("stop, resume, retract, abort")
                    || err.contains("JSON")
                    || err.contains("\"command\""),
                "{err}"
            );
        }
    }
}
