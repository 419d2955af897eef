//! Who may do what on a Zenoh session, by the common name of the certificate each peer shows
//! over TLS: Zenoh's own access control (`access_control` in its configuration), which drops
//! what a rule does not allow before it reaches this process's code.
//!
//! Three kinds of peer, each a list of certificate names:
//!
//! - **rigs** (at a router only): a rig's bridge publishes its topics, declares its queryables
//!   and liveliness token, and answers queries;
//! - **readers**: subscribe to `sabir/**`, query summaries and incident files, follow
//!   liveliness; they publish nothing, so a reader cannot forge a rig's alarm for others;
//! - **commanders**: readers that may also query `sabir/<rig>/command`.
//!
//! Everything not allowed is denied (`default_permission = "deny"`): a certificate the CA
//! signed but no list names may connect, and then reads and sends nothing. A command query
//! is denied to rigs and readers explicitly (in Zenoh a deny wins over any allow), so the
//! broad read rule never lets one through. What the session sends out (egress) is allowed to
//! every listed peer: what it receives is what is checked.

use serde_json::{Value, json};

use crate::error::BridgeError;

/// Every message kind Zenoh's access control knows.
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// What a reader sends: interest, not data.
const READ_MESSAGES: [&str; 4] = [
    "declare_subscriber",
    "query",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// What a rig's bridge sends besides reading: its data, its queryables, their answers, its
/// token.
const PUBLISH_MESSAGES: [&str; 5] = [
    "put",
    "delete",
    "declare_queryable",
    "reply",
    "liveliness_token",
];

/// Every key the product uses.
const PRODUCT_KEYS: &str = "sabir/**";

/// The operator-command keys of every rig.
pub const COMMAND_KEYS: &str = "sabir/*/command";

/// The certificate names of each kind of peer a session admits.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AccessRules {
    /// Rigs' bridges (publish and answer).
    pub rigs: Vec<String>,
    /// Readers only.
    pub readers: Vec<String>,
    /// Readers that may send operator commands.
    pub commanders: Vec<String>,
}

impl AccessRules {
    /// A rig's bridge's rules (`bridge.zenoh-allow-*`): its peers read, and those allowed to
    /// command may also command (a name in both lists is a commander).
    pub fn for_bridge(access: &sabir_config::ZenohAccess) -> Self {
        Self {
            rigs: Vec::new(),
            readers: access
                .read
                .iter()
                .filter(|n| !access.command.contains(n))
                .cloned()
                .collect(),
            commanders: access.command.clone(),
        }
    }

    /// A router's rules (`sabir-bridge router --allow-rig/--allow-read/--allow-command`),
    /// `None` when no name is given (the router then admits every certificate its CA signed
    /// as a full peer). A name in two lists is refused: which rights it would have would be
    /// a guess.
    pub fn for_router(
        rigs: &[String],
        readers: &[String],
        commanders: &[String],
    ) -> Result<Option<Self>, BridgeError> {
        let lists = [
            ("--allow-rig", rigs),
            ("--allow-read", readers),
            ("--allow-command", commanders),
        ];
        for (i, (flag, names)) in lists.iter().enumerate() {
            if let Some(bad) = names.iter().find(|n| n.is_empty()) {
                return Err(BridgeError::Access(format!(
                    "{flag} {bad:?}: a certificate common name cannot be empty"
                )));
            }
            for (other, others) in &lists[i + 1..] {
                if let Some(twice) = names.iter().find(|n| others.contains(n)) {
                    return Err(BridgeError::Access(format!(
                        "certificate name {twice:?} is in both {flag} and {other}: give each name one list"
                    )));
                }
            }
        }
        if lists.iter().all(|(_, names)| names.is_empty()) {
            return Ok(None);
        }
        Ok(Some(Self {
            rigs: rigs.to_vec(),
            readers: readers.to_vec(),
            commanders: commanders.to_vec(),
        }))
    }

    /// The `access_control` section of a Zenoh configuration for these rules.
    pub fn to_zenoh(&self) -> Value {
        let rules = json!([
            {
                "id": "send",
                "permission": "allow",
                "flows": ["egress"],
                "messages": ALL_MESSAGES,
                "key_exprs": [PRODUCT_KEYS],
            },
            {
                "id": "read",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": READ_MESSAGES,
                "key_exprs": [PRODUCT_KEYS],
            },
            {
                "id": "publish",
                "permission": "allow",
                "flows": ["ingress"],
                "messages": PUBLISH_MESSAGES,
                "key_exprs": [PRODUCT_KEYS],
            },
            {
                "id": "no-command",
                "permission": "deny",
                "flows": ["ingress"],
                "messages": ["query"],
                "key_exprs": [COMMAND_KEYS],
            },
        ]);
        let kinds: [(&str, &[String], &[&str]); 3] = [
            (
                "rigs",
                &self.rigs,
                &["send", "read", "publish", "no-command"],
            ),
            ("readers", &self.readers, &["send", "read", "no-command"]),
            ("commanders", &self.commanders, &["send", "read"]),
        ];
        let listed = kinds.iter().filter(|(_, names, _)| !names.is_empty());
        let subjects: Vec<Value> = listed
            .clone()
            .map(|(id, names, _)| json!({ "id": id, "cert_common_names": names }))
            .collect();
        let policies: Vec<Value> = listed
            .map(|(id, _, rules)| json!({ "id": id, "rules": rules, "subjects": [id] }))
            .collect();
        json!({
            "enabled": true,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        })
    }

    /// Puts these rules into `config`. Certificate names exist only on TLS links, so a
    /// session without TLS is refused rather than left open.
    pub fn apply(&self, config: &mut zenoh::Config, tls: bool) -> Result<(), BridgeError> {
        if !tls {
            return Err(BridgeError::Access(
                "they name certificates, which only TLS sessions have: listen on tls/ endpoints with --tls-ca, --tls-cert and --tls-key"
                    .into(),
            ));
        }
        let value = self.to_zenoh().to_string();
        config
            .insert_json5("access_control", &value)
            .map_err(|e| BridgeError::Zenoh(format!("zenoh access control {value}: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readers_are_denied_commands_and_every_name_has_one_kind() {
        let rules = AccessRules::for_bridge(&sabir_config::ZenohAccess {
            read: vec!["watcher".into(), "alice".into()],
            command: vec!["alice".into()],
        });
        assert_eq!(rules.readers, ["watcher"]);
        assert_eq!(rules.commanders, ["alice"]);
        let v = rules.to_zenoh();
        assert_eq!(v["default_permission"], "deny");
        let policy = |id: &str| {
            v["policies"]
                .as_array()
                .unwrap()
                .iter()
                .find(|p| p["id"] == id)
                .cloned()
        };
        assert!(
            policy("readers").unwrap()["rules"]
                .as_array()
                .unwrap()
                .contains(&json!("no-command"))
        );
        assert!(
            !policy("commanders").unwrap()["rules"]
                .as_array()
                .unwrap()
                .contains(&json!("no-command"))
        );
        assert!(policy("rigs").is_none(), "no rig names, no rig subject");
        // Zenoh takes it.
        let mut c = zenoh::Config::default();
        rules.apply(&mut c, true).unwrap();
        assert!(rules.apply(&mut c, false).is_err());

        let twice = AccessRules::for_router(&["rig-a".into()], &[], &["rig-a".into()])
            .unwrap_err()
            .to_string();
        assert!(
            twice.contains("--allow-rig") && twice.contains("--allow-command"),
            "{twice}"
        );
        assert_eq!(AccessRules::for_router(&[], &[], &[]).unwrap(), None);
    }
}
