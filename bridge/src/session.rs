//! How every Zenoh session of this binary is configured: the bridge's own (peer or client), the
//! remote clients' (`watch`, `fleet`) and the router's (`sabir-bridge router`).
//!
//! - Peers are named, never discovered: multicast scouting is off (a lab network is no place
//!   for a rig to announce itself to whoever listens).
//! - `tls/` endpoints authenticate both ways: each end shows its certificate and checks the
//!   other's against the one CA it is given (`enable_mtls`), and a client checks that the
//!   far end's certificate names the host it dialled. A peer without a certificate from that
//!   CA cannot open a session: it reads nothing and publishes nothing.
//! - The TLS files are checked before Zenoh sees them, so a missing file, a file that is not
//!   PEM, or a private key that others may read is refused with its path and what is wrong
//!   (Zenoh's own messages name neither).

use std::os::unix::fs::PermissionsExt;
use std::path::Path;

use sabir_config::{TlsFiles, ZenohMode};
use zenoh::Wait;

use crate::error::BridgeError;

/// What a session is on the Zenoh network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A peer: others connect to its listen endpoints (a bridge in `peer` mode).
    Peer,
    /// A client of a router or peer (a bridge in `client` mode, `watch`, `fleet`).
    Client,
    /// A router that peers and clients of several hosts connect to (`sabir-bridge router`).
    Router,
}

impl From<ZenohMode> for Role {
    fn from(mode: ZenohMode) -> Self {
        match mode {
            ZenohMode::Peer => Role::Peer,
            ZenohMode::Client => Role::Client,
        }
    }
}

/// A Zenoh configuration for `role` with `listen` and `connect` endpoints, and the certificates
/// of its `tls/` endpoints. Every endpoint is checked ([`sabir_config::check_endpoint`]); a
/// `tls/` endpoint without `tls` is refused, and so are TLS files that are missing, not PEM,
/// or (the key) readable by others.
pub fn session_config(
    role: Role,
    listen: &[String],
    connect: &[String],
    tls: Option<&TlsFiles>,
) -> Result<zenoh::Config, BridgeError> {
    for e in listen.iter().chain(connect) {
        sabir_config::check_endpoint(e)
            .map_err(|why| BridgeError::Zenoh(format!("endpoint \"{e}\": {why}")))?;
        if e.starts_with("tls/") && tls.is_none() {
            return Err(BridgeError::Zenoh(format!(
                "endpoint \"{e}\" is TLS: give the CA, certificate and key (bridge.zenoh-tls-* or --tls-ca, --tls-cert, --tls-key)"
            )));
        }
    }
    let mut c = zenoh::Config::default();
    let mode = match role {
        Role::Peer => "\"peer\"",
        Role::Client => "\"client\"",
        Role::Router => "\"router\"",
    };
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    let mut settings = vec![
        ("mode", mode.to_owned()),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("scouting/multicast/enabled", "false".to_owned()),
    ];
    if let Some(files) = tls {
        check_tls_files(files)?;
        let path = |p: &Path| serde_json::to_string(&p.display().to_string()).unwrap_or_default();
        let (ca, cert, key) = (path(&files.ca), path(&files.cert), path(&files.key));
        settings.extend([
            ("transport/link/tls/root_ca_certificate", ca),
            ("transport/link/tls/listen_certificate", cert.clone()),
            ("transport/link/tls/listen_private_key", key.clone()),
            ("transport/link/tls/connect_certificate", cert),
            ("transport/link/tls/connect_private_key", key),
            ("transport/link/tls/enable_mtls", "true".to_owned()),
            (
                "transport/link/tls/verify_name_on_connect",
                "true".to_owned(),
            ),
        ]);
    }
    for (key, value) in settings {
        c.insert_json5(key, &value)
            .map_err(|e| BridgeError::Zenoh(format!("zenoh setting {key} = {value}: {e}")))?;
    }
    Ok(c)
}

/// Opens a client session to `endpoint`, with the certificates `tls` when it is `tls/`.
pub fn open_client(endpoint: &str, tls: Option<&TlsFiles>) -> Result<zenoh::Session, BridgeError> {
    let c = session_config(Role::Client, &[], &[endpoint.to_owned()], tls)?;
    zenoh::open(c)
        .wait()
        .map_err(|e| BridgeError::Zenoh(format!("connecting to {endpoint}: {e}")))
}

/// Checks that the three files exist and hold PEM, and that the key is its owner's alone.
pub fn check_tls_files(files: &TlsFiles) -> Result<(), BridgeError> {
    for (what, path, label) in [
        ("CA certificate", &files.ca, "CERTIFICATE"),
        ("certificate", &files.cert, "CERTIFICATE"),
        ("private key", &files.key, "PRIVATE KEY"),
    ] {
        let bad = |problem: String| BridgeError::Tls {
            what,
            path: path.clone(),
            problem,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        if !text
            .lines()
            .any(|l| l.starts_with("-----BEGIN") && l.contains(label))
        {
            return Err(bad(format!("holds no PEM `{label}` block")));
        }
        if label == "PRIVATE KEY" {
            let mode = std::fs::metadata(path)
                .map_err(|e| bad(e.to_string()))?
                .permissions()
                .mode();
            if mode & 0o077 != 0 {
                return Err(bad(format!(
                    "is readable by others (mode {:o}): chmod 600 it",
                    mode & 0o777
                )));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(dir: &Path, key_mode: u32, cert_text: &str) -> TlsFiles {
        let ca = dir.join("ca.pem");
        let cert = dir.join("cert.pem");
        let key = dir.join("key.pem");
        std::fs::write(
            &ca,
            "-----BEGIN CERTIFICATE-----\nAA==\n-----END CERTIFICATE-----\n",
        )
        .unwrap();
        std::fs::write(&cert, cert_text).unwrap();
        std::fs::write(
            &key,
            "-----BEGIN PRIVATE KEY-----\nAA==\n-----END PRIVATE KEY-----\n",
        )
        .unwrap();
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(key_mode)).unwrap();
        TlsFiles { ca, cert, key }
    }

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("sabir-bridge-tls-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn tls_files_that_cannot_work_are_refused_with_their_path_and_why() {
        let dir = scratch("refused");
        let pem = "-----BEGIN CERTIFICATE-----\nAA==\n-----END CERTIFICATE-----\n";
        assert!(check_tls_files(&files(&dir, 0o600, pem)).is_ok());
        let err = check_tls_files(&files(&dir, 0o644, pem))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("key.pem") && err.contains("chmod 600"),
            "{err}"
        );
        let err = check_tls_files(&files(&dir, 0o600, "not a certificate"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("cert.pem") && err.contains("no PEM"), "{err}");
        let mut missing = files(&dir, 0o600, pem);
        missing.ca = dir.join("nowhere.pem");
        let err = check_tls_files(&missing).unwrap_err().to_string();
        assert!(err.contains("nowhere.pem"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_tls_endpoint_without_certificates_is_refused_and_with_them_mtls_is_on() {
        let tls = vec!["tls/127.0.0.1:7447".to_owned()];
        let err = session_config(Role::Client, &[], &tls, None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("--tls-ca"), "{err}");
        let dir = scratch("mtls");
        let pem = "-----BEGIN CERTIFICATE-----\nAA==\n-----END CERTIFICATE-----\n";
        let c = session_config(Role::Router, &tls, &[], Some(&files(&dir, 0o600, pem))).unwrap();
        assert_eq!(
            c.get_json("transport/link/tls/enable_mtls").unwrap(),
            "true"
        );
        assert_eq!(c.get_json("mode").unwrap(), "\"router\"");
        let err = session_config(Role::Peer, &["udp/1.2.3.4:5".into()], &[], None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("udp"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
