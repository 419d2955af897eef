//! What an operator can ask of the delegator from the console, and the request each becomes.

use sabir_bridge::network_command::NetworkCommand;
use sabir_protocol::{AckDecision, ControlCommand};

/// Why a remote console does not send an action the network does not take.
pub const NOT_OVER_THE_NETWORK: &str = "not from a remote console: the network takes stop, resume, retract and abort; tasks, home and a new monitor are decided on the rig's host";

/// An operator's action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Insert the needle.
    Insert {
        /// Entry point, mm.
        entry: [f64; 3],
        /// Needle axis yaw, rad.
        yaw: f64,
        /// Needle axis pitch, rad.
        pitch: f64,
        /// Depth past the entry, mm.
        depth: f64,
    },
    /// Move the tip to a pose (x, y, z mm; yaw, pitch rad).
    Move {
        /// The pose.
        pose: [f64; 5],
    },
    /// Return home.
    Home,
    /// Halt motion now (latched until acknowledged).
    Stop,
    /// After a halt: continue the task.
    Resume,
    /// After a halt: retract to the ready point and stop.
    Retract,
    /// After a halt: drop the task and hold.
    Abort,
    /// Trust the monitor that publishes now (after a monitor restart).
    AcceptMonitor,
}

impl Action {
    /// The request: command, decision and parameters.
    pub fn request(&self) -> (ControlCommand, u32, [f64; 8]) {
        let mut p = [0.0; 8];
        match *self {
            Action::Insert {
                entry,
                yaw,
                pitch,
                depth,
            } => {
                p[..6].copy_from_slice(&[entry[0], entry[1], entry[2], yaw, pitch, depth]);
                (ControlCommand::Insert, 0, p)
            }
            Action::Move { pose } => {
                p[..5].copy_from_slice(&pose);
                (ControlCommand::Move, 0, p)
            }
            Action::Home => (ControlCommand::Home, 0, p),
            Action::Stop => (ControlCommand::Stop, 0, p),
            Action::Resume => (ControlCommand::Acknowledge, AckDecision::Resume as u32, p),
            Action::Retract => (ControlCommand::Acknowledge, AckDecision::Retract as u32, p),
            Action::Abort => (ControlCommand::Acknowledge, AckDecision::Abort as u32, p),
            Action::AcceptMonitor => (
                ControlCommand::Acknowledge,
                AckDecision::AcceptMonitor as u32,
                p,
            ),
        }
    }

    /// The action in a few words, for the confirmation and the answer line.
    pub fn describe(&self) -> String {
        match self {
            Action::Insert {
                entry,
                yaw,
                pitch,
                depth,
            } => format!(
                "insert at ({:.1}, {:.1}, {:.1}) mm, yaw {yaw:.3}, pitch {pitch:.3}, depth {depth:.1} mm",
                entry[0], entry[1], entry[2]
            ),
            Action::Move { pose } => format!(
                "move to ({:.1}, {:.1}, {:.1}) mm, yaw {:.3}, pitch {:.3}",
                pose[0], pose[1], pose[2], pose[3], pose[4]
            ),
            Action::Home => "return home".into(),
            Action::Stop => "STOP".into(),
            Action::Resume => "resume the halted task".into(),
            Action::Retract => "retract to the ready point".into(),
            Action::Abort => "abort the task and hold".into(),
            Action::AcceptMonitor => "accept the monitor that publishes now".into(),
        }
    }

    /// The network command this action is, for a rig reached through its bridge: stop and the
    /// three decisions after a halt; `None` for what only the rig's host may ask (a task,
    /// home, accepting a monitor: nothing that starts motion from rest or changes what
    /// watches it).
    pub fn over_network(&self) -> Option<NetworkCommand> {
        match self {
            Action::Stop => Some(NetworkCommand::Stop),
            Action::Resume => Some(NetworkCommand::Resume),
            Action::Retract => Some(NetworkCommand::Retract),
            Action::Abort => Some(NetworkCommand::Abort),
            Action::Insert { .. } | Action::Move { .. } | Action::Home | Action::AcceptMonitor => {
                None
            }
        }
    }

    /// Whether the action needs a confirmation (y) first: everything that moves the needle or
    /// changes what watches it. A stop never waits.
    pub fn needs_confirmation(&self) -> bool {
        !matches!(self, Action::Stop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_action_becomes_its_request() {
        let insert = Action::Insert {
            entry: [95.0, 1.0, -1.0],
            yaw: 0.02,
            pitch: 0.0,
            depth: 16.0,
        };
        assert_eq!(
            insert.request(),
            (
                ControlCommand::Insert,
                0,
                [95.0, 1.0, -1.0, 0.02, 0.0, 16.0, 0.0, 0.0]
            )
        );
        assert_eq!(Action::Stop.request().0, ControlCommand::Stop);
        let (command, decision, _) = Action::Retract.request();
        assert_eq!(command, ControlCommand::Acknowledge);
        assert_eq!(decision, AckDecision::Retract as u32);
        assert!(!Action::Stop.needs_confirmation());
        assert!(Action::Home.needs_confirmation());
        assert_eq!(Action::Stop.over_network(), Some(NetworkCommand::Stop));
        assert_eq!(Action::Abort.over_network(), Some(NetworkCommand::Abort));
        assert_eq!(insert.over_network(), None);
        assert_eq!(Action::AcceptMonitor.over_network(), None);
    }
}
