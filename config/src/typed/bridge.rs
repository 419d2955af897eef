//! `[bridge]`: the rig's name and where the bridge serves its metrics, validated.

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::error::Problems;
use crate::raw::RawBridge;

/// `[bridge]`, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeConfig {
    /// This rig's name in what the bridge serves (its metrics' `rig` label, its Zenoh key
    /// expressions `sabir/<rig>/...`): `bridge.rig`, or the service prefix when that is empty.
    pub rig: String,
    /// Where the bridge serves OpenMetrics text (`bridge.metrics-listen`), `None` for nowhere.
    pub metrics_listen: Option<SocketAddr>,
    /// How the bridge joins a Zenoh network, `None` when it does not (`bridge.zenoh-mode`).
    pub zenoh: Option<ZenohConfig>,
    /// Rate of the state stream on Zenoh and Foxglove, Hz (`bridge.state-hz`, 1 to 2000).
    pub state_hz: u32,
    /// Where the bridge serves the Foxglove WebSocket protocol (`bridge.foxglove-listen`),
    /// `None` for nowhere; a loopback address unless `bridge.foxglove-allow-remote` is set.
    pub foxglove_listen: Option<SocketAddr>,
}

/// Whether the bridge's Zenoh session is a peer or a client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohMode {
    /// A peer: other peers and clients may connect to it (its `zenoh-listen` endpoints).
    Peer,
    /// A client of a router (its `zenoh-connect` endpoints).
    Client,
}

/// `bridge.zenoh-*`, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohConfig {
    /// Peer or client.
    pub mode: ZenohMode,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// The certificates of `tls/` endpoints, `None` when every endpoint is `tcp/`.
    pub tls: Option<TlsFiles>,
    /// Who may read and who may command, by certificate (`bridge.zenoh-allow-*`); `None`
    /// when no name is given: then every certificate the CA signed may read.
    pub access: Option<ZenohAccess>,
    /// Whether operator commands from Zenoh are taken (`bridge.zenoh-commands`); only with
    /// TLS and `access` naming who may send them.
    pub commands: bool,
    /// Certificate common names whose signature a command must carry
    /// (`bridge.zenoh-command-signers`, or the `zenoh-allow-command` names when it is empty);
    /// empty when commands are off. The signature is checked at the bridge, end to end: a
    /// router between passes a command on but cannot make or replay one.
    pub command_signers: Vec<String>,
}

/// Certificate common names allowed on the bridge's Zenoh session (`bridge.zenoh-allow-read`
/// and `bridge.zenoh-allow-command`). Once any name is given, a peer whose certificate names
/// none of them gets nothing: it may connect, but reads nothing and sends nothing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohAccess {
    /// May read: subscribe to the rig's topics, query its summary and incident files.
    pub read: Vec<String>,
    /// May read and send operator commands (stop, resume, retract, abort).
    pub command: Vec<String>,
}

/// The files of a Zenoh TLS session with mutual authentication: both ends show a certificate
/// and both check the other's against the same authority (`bridge.zenoh-tls-*`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The certificate authority a peer's certificate must be signed by (PEM).
    pub ca: PathBuf,
    /// This end's certificate (PEM), signed by an authority the other end trusts.
    pub cert: PathBuf,
    /// This end's private key (PEM).
    pub key: PathBuf,
}

impl TlsFiles {
    /// The three files when all three are named, which of them is missing otherwise, `None`
    /// when none is (`[ca, cert, key]` in that order, each "" for not named).
    pub fn from_names(names: [&str; 3]) -> Result<Option<Self>, &'static str> {
        match names {
            ["", "", ""] => Ok(None),
            ["", _, _] => Err("ca"),
            [_, "", _] => Err("cert"),
            [_, _, ""] => Err("key"),
            [ca, cert, key] => Ok(Some(Self {
                ca: ca.into(),
                cert: cert.into(),
                key: key.into(),
            })),
        }
    }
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
    let metrics_listen = listen_address("bridge.metrics-listen", &raw.metrics_listen, 9464, p);
    let foxglove_listen = listen_address("bridge.foxglove-listen", &raw.foxglove_listen, 8765, p);
    if let Some(addr) = foxglove_listen
        && !addr.ip().is_loopback()
        && !raw.foxglove_allow_remote
    {
        p.add(
            "bridge.foxglove-listen",
            format!(
                "\"{addr}\" is not a loopback address, and the Foxglove server has no authentication or TLS: anyone who reaches the port would read the rig. Listen on 127.0.0.1 and reach it through an SSH tunnel (or Zenoh), or set bridge.foxglove-allow-remote = true on a network you trust"
            ),
        );
    }
    let mode = match raw.zenoh_mode.as_str() {
        "off" => None,
        "peer" => Some(ZenohMode::Peer),
        "client" => Some(ZenohMode::Client),
        other => {
            p.add(
                "bridge.zenoh-mode",
                format!("must be \"off\", \"peer\" or \"client\", got \"{other}\""),
            );
            None
        }
    };
    for (key, endpoints) in [
        ("bridge.zenoh-listen", &raw.zenoh_listen),
        ("bridge.zenoh-connect", &raw.zenoh_connect),
    ] {
        for e in endpoints {
            if let Err(why) = check_endpoint(e) {
                p.add(key, format!("endpoint \"{e}\": {why}"));
            }
        }
    }
    if mode == Some(ZenohMode::Client) && raw.zenoh_connect.is_empty() {
        p.add(
            "bridge.zenoh-connect",
            "a client needs a router to connect to (e.g. [\"tcp/10.0.0.1:7447\"])".to_owned(),
        );
    }
    let state_hz = p.int_in("bridge.state-hz", raw.state_hz, 1, 2000) as u32;
    let named = TlsFiles::from_names([
        raw.zenoh_tls_ca.as_str(),
        &raw.zenoh_tls_cert,
        &raw.zenoh_tls_key,
    ]);
    if let Err(missing) = named {
        p.add(
            format!("bridge.zenoh-tls-{missing}"),
            "the TLS files go together: a CA, a certificate and its key".to_owned(),
        );
    }
    let uses_tls = raw
        .zenoh_listen
        .iter()
        .chain(&raw.zenoh_connect)
        .any(|e| e.starts_with("tls/"));
    let named_partly = named.is_err();
    let tls = named.unwrap_or(None);
    if uses_tls && tls.is_none() && !named_partly {
        p.add(
            "bridge.zenoh-tls-ca",
            "a tls/ endpoint needs bridge.zenoh-tls-ca, -cert and -key".to_owned(),
        );
    }
    let access = validate_access(raw, mode.is_some(), tls.is_some() || named_partly, p);
    BridgeConfig {
        rig,
        metrics_listen,
        zenoh: mode.map(|mode| ZenohConfig {
            mode,
            listen: raw.zenoh_listen.clone(),
            connect: raw.zenoh_connect.clone(),
            tls,
            access,
            commands: raw.zenoh_commands,
            command_signers: if !raw.zenoh_commands {
                Vec::new()
            } else if raw.zenoh_command_signers.is_empty() {
                raw.zenoh_allow_command.clone()
            } else {
                raw.zenoh_command_signers.clone()
            },
        }),
        state_hz,
        foxglove_listen,
    }
}

/// An optional `host:port` to listen on ("" for none), or the problem under `key`.
fn listen_address(key: &str, raw: &str, example_port: u16, p: &mut Problems) -> Option<SocketAddr> {
    if raw.is_empty() {
        return None;
    }
    match raw.parse::<SocketAddr>() {
        Ok(addr) => Some(addr),
        Err(_) => {
            p.add(
                key,
                format!(
                    "must be an address and port such as \"127.0.0.1:{example_port}\" or \"[::1]:{example_port}\", got \"{raw}\""
                ),
            );
            None
        }
    }
}

/// Longest certificate common name (X.509's upper bound).
const MAX_COMMON_NAME: usize = 64;

/// `bridge.zenoh-allow-*` and `bridge.zenoh-commands`: names only where certificates are
/// (TLS), commands only with TLS and names that may send them.
fn validate_access(
    raw: &RawBridge,
    on_zenoh: bool,
    with_tls: bool,
    p: &mut Problems,
) -> Option<ZenohAccess> {
    for (key, names) in [
        ("bridge.zenoh-allow-read", &raw.zenoh_allow_read),
        ("bridge.zenoh-allow-command", &raw.zenoh_allow_command),
        ("bridge.zenoh-command-signers", &raw.zenoh_command_signers),
    ] {
        if let Some(bad) = names
            .iter()
            .find(|n| n.is_empty() || n.len() > MAX_COMMON_NAME || n.chars().any(char::is_control))
        {
            p.add(
                key,
                format!(
                    "certificate common names are 1 to {MAX_COMMON_NAME} printable characters, got {bad:?}"
                ),
            );
        }
        if !names.is_empty() && !with_tls {
            p.add(
                key,
                "names certificates, which only a TLS session has: set bridge.zenoh-tls-ca, -cert and -key".to_owned(),
            );
        }
    }
    if raw.zenoh_commands {
        if !on_zenoh {
            p.add(
                "bridge.zenoh-commands",
                "takes commands from Zenoh, but bridge.zenoh-mode is \"off\"".to_owned(),
            );
        } else if !with_tls {
            p.add(
                "bridge.zenoh-commands",
                "network commands need TLS with client certificates: set bridge.zenoh-tls-ca, -cert and -key".to_owned(),
            );
        } else if raw.zenoh_allow_command.is_empty() {
            p.add(
                "bridge.zenoh-commands",
                "network commands need bridge.zenoh-allow-command, the certificate names that may send them".to_owned(),
            );
        }
    } else {
        for (key, names) in [
            ("bridge.zenoh-allow-command", &raw.zenoh_allow_command),
            ("bridge.zenoh-command-signers", &raw.zenoh_command_signers),
        ] {
            if !names.is_empty() {
                p.add(
                    key,
                    "names who may command, but bridge.zenoh-commands is false (set it, or empty this list)".to_owned(),
                );
            }
        }
    }
    (!raw.zenoh_allow_read.is_empty() || !raw.zenoh_allow_command.is_empty()).then(|| ZenohAccess {
        read: raw.zenoh_allow_read.clone(),
        command: raw.zenoh_allow_command.clone(),
    })
}

/// Checks a Zenoh endpoint: `tcp/` or `tls/`, then a host and a port (other protocols are
/// not in this build, and an endpoint that cannot work is refused here rather than at the
/// first connection).
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let Some((protocol, address)) = endpoint.split_once('/') else {
        return Err("must be <protocol>/<host>:<port>, e.g. tls/10.0.0.1:7447".into());
    };
    if protocol != "tcp" && protocol != "tls" {
        return Err(format!(
            "protocol `{protocol}`: this build speaks tcp and tls only"
        ));
    }
    let Some((host, port)) = address.rsplit_once(':') else {
        return Err("no port (host:port)".into());
    };
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err("must be host:port with a port of 0 to 65535".into());
    }
    Ok(())
}
