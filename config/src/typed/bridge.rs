//! `[bridge]`: the rig's name and where the bridge serves its metrics, validated.

use std::net::SocketAddr;

use crate::error::Problems;
use crate::raw::RawBridge;

/// `[bridge]`, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeConfig {
    /// This rig's name in what the bridge serves (its metrics' `rig` label): `bridge.rig`, or
    /// the service prefix when that is empty.
    pub rig: String,
    /// Where the bridge serves OpenMetrics text (`bridge.metrics-listen`), `None` for nowhere.
    pub metrics_listen: Option<SocketAddr>,
}

/// Longest rig name (a label value and, later, a key-expression chunk).
const MAX_RIG_NAME: usize = 64;

pub(super) fn validate_bridge(raw: &RawBridge, prefix: &str, p: &mut Problems) -> BridgeConfig {
    let rig = if raw.rig.is_empty() {
        prefix.to_owned()
    } else {
        raw.rig.clone()
    };
    if raw.rig.len() > MAX_RIG_NAME
        || !raw
            .rig
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-'))
    {
        p.add(
            "bridge.rig",
            format!(
                "must be at most {MAX_RIG_NAME} ASCII letters, digits, `_` and `-`, got \"{}\"",
                raw.rig
            ),
        );
    }
    let metrics_listen = if raw.metrics_listen.is_empty() {
        None
    } else {
        match raw.metrics_listen.parse::<SocketAddr>() {
            Ok(addr) => Some(addr),
            Err(_) => {
                p.add(
                    "bridge.metrics-listen",
                    format!(
                        "must be an address and port such as \"127.0.0.1:9464\" or \"[::1]:9464\", got \"{}\"",
                        raw.metrics_listen
                    ),
                );
                None
            }
        }
    };
    BridgeConfig {
        rig,
        metrics_listen,
    }
}
