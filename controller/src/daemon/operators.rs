//! Who may command the delegator. Anyone who reaches the operator socket may read its status;
//! submitting tasks, acknowledging halts, accepting a monitor and injecting faults need root, the
//! controller's own user (which could replace the controller anyway), or membership of the
//! configured operator group.

use sabir_protocol::ControlCommand;

use super::peer::{PeerCredentials, group_id, own_uid};

/// Why the operator policy could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum OperatorPolicyError {
    /// `security.operator-group` names no group on this host.
    #[error("security.operator-group: there is no group named `{0}` on this host")]
    UnknownGroup(String),
    /// The group database could not be read.
    #[error("security.operator-group: looking up `{group}` failed: {source}")]
    Lookup {
        /// The configured group.
        group: String,
        /// What the C library said.
        source: std::io::Error,
    },
}

/// The configured operator group, resolved on this host.
#[derive(Debug, Clone, PartialEq, Eq)]
struct OperatorGroup {
    name: String,
    gid: u32,
}

/// Decides, per request, whether its sender may do what it asks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OperatorPolicy {
    service_uid: u32,
    group: Option<OperatorGroup>,
}

impl OperatorPolicy {
    /// The policy for a controller running as this process's user, with operators in the group
    /// named `group` (looked up now: a group that does not exist is a configuration error).
    pub fn for_this_process(group: Option<&str>) -> Result<Self, OperatorPolicyError> {
        let group = match group {
            None => None,
            Some(name) => match group_id(name) {
                Ok(Some(gid)) => Some(OperatorGroup {
                    name: name.to_owned(),
                    gid,
                }),
                Ok(None) => return Err(OperatorPolicyError::UnknownGroup(name.to_owned())),
                Err(source) => {
                    return Err(OperatorPolicyError::Lookup {
                        group: name.to_owned(),
                        source,
                    });
                }
            },
        };
        Ok(Self {
            service_uid: own_uid(),
            group,
        })
    }

    /// A policy with explicit ids (for tests).
    pub fn with_ids(service_uid: u32, group: Option<(&str, u32)>) -> Self {
        Self {
            service_uid,
            group: group.map(|(name, gid)| OperatorGroup {
                name: name.to_owned(),
                gid,
            }),
        }
    }

    /// Whether `peer` may command the delegator at all (root, the controller's own user, the
    /// operator group): the operator socket keeps its connection slots for such peers, so that
    /// other users cannot crowd out a stop.
    pub fn is_operator(&self, peer: &PeerCredentials) -> bool {
        peer.uid == 0
            || peer.uid == self.service_uid
            || self.group.as_ref().is_some_and(|g| peer.in_group(g.gid))
    }

    /// `Ok` if `peer` may send `command` (`None`: a command this controller does not know, judged
    /// as a command); otherwise the refusal, naming who asked and what would allow it.
    pub fn authorize(
        &self,
        peer: &PeerCredentials,
        command: Option<ControlCommand>,
    ) -> Result<(), String> {
        if command == Some(ControlCommand::Status) || self.is_operator(peer) {
            return Ok(());
        }
        Err(match &self.group {
            Some(g) => format!(
                "user {} (pid {}) may only read the status: commands need the operator group `{}`",
                peer.uid, peer.pid, g.name
            ),
            None => format!(
                "user {} (pid {}) may only read the status: no operator group is configured (security.operator-group)",
                peer.uid, peer.pid
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SERVICE: u32 = 990;
    const OPERATORS: u32 = 1200;

    fn peer(uid: u32, gid: u32, groups: &[u32]) -> PeerCredentials {
        PeerCredentials::new(4242, uid, gid, groups)
    }

    #[test]
    fn anyone_reads_the_status_only_operators_command() {
        let policy = OperatorPolicy::with_ids(SERVICE, Some(("sabir-operators", OPERATORS)));
        let stranger = peer(1001, 1001, &[100]);
        assert!(
            policy
                .authorize(&stranger, Some(ControlCommand::Status))
                .is_ok()
        );
        for command in [
            Some(ControlCommand::Insert),
            Some(ControlCommand::Move),
            Some(ControlCommand::Home),
            Some(ControlCommand::Acknowledge),
            Some(ControlCommand::InjectSweep),
            None,
        ] {
            let refusal = policy.authorize(&stranger, command).unwrap_err();
            assert!(refusal.contains("user 1001 (pid 4242)"), "{refusal}");
            assert!(refusal.contains("`sabir-operators`"), "{refusal}");
        }
        let ack = Some(ControlCommand::Acknowledge);
        assert!(
            policy
                .authorize(&peer(1001, 1001, &[100, OPERATORS]), ack)
                .is_ok()
        );
        assert!(policy.authorize(&peer(1001, OPERATORS, &[]), ack).is_ok());
        assert!(policy.authorize(&peer(0, 0, &[]), ack).is_ok(), "root");
        assert!(
            policy.authorize(&peer(SERVICE, SERVICE, &[]), ack).is_ok(),
            "the service's own user"
        );
    }

    #[test]
    fn without_a_group_only_root_and_the_service_user_command() {
        let policy = OperatorPolicy::with_ids(SERVICE, None);
        let refusal = policy
            .authorize(
                &peer(1001, OPERATORS, &[OPERATORS]),
                Some(ControlCommand::Home),
            )
            .unwrap_err();
        assert!(refusal.contains("no operator group"), "{refusal}");
        assert!(
            policy
                .authorize(&peer(SERVICE, 1, &[]), Some(ControlCommand::Home))
                .is_ok()
        );
    }

    #[test]
    fn a_group_that_does_not_exist_is_refused_at_start() {
        let e = OperatorPolicy::for_this_process(Some("no-such-group-here")).unwrap_err();
        assert!(
            e.to_string()
                .contains("no group named `no-such-group-here`")
        );
    }
}
