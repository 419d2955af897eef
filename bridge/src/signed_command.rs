//! Signed operator commands: a commander signs each command with its certificate's private key,
//! for one rig, at one time, to be taken once; the bridge checks the signature, the
//! certificate's chain to the lab's CA and its common name before the command reaches the
//! delegator.
//!
//! Zenoh's access control ([`crate::acl`]) judges the peer a query arrives from, and behind a
//! router that peer is the router: the bridge would take any command the router passes on,
//! and could not say who sent it. The signature is end to end: a router, or anyone who holds
//! its key, can pass a command on or drop it, but cannot make one, change its rig or command,
//! or send it again; and the bridge logs and answers with the name of the person who signed.
//!
//! On the wire the command query's JSON payload carries, beside `command`, an object `signed`:
//!
//! | field | what |
//! |---|---|
//! | `rig` | the rig it is for |
//! | `issued-ms` | when it was signed, milliseconds since the Unix epoch; the bridge takes [`FRESHNESS`] either way of its own clock |
//! | `nonce` | 16 random bytes in hex; the bridge takes each once |
//! | `scheme` | the TLS 1.3 signature scheme's code point (RFC 8446 §4.2.3), e.g. 1027 for ECDSA P-256 with SHA-256 |
//! | `certificates` | the signer's certificate chain, DER in standard base64, its own first |
//! | `signature` | standard base64 |
//!
//! The bytes signed are `sabir-command-v1`, the rig, the command, `issued-ms` in decimal and
//! the nonce, each on its own line (no trailing newline).
//!
//! The nonces taken are remembered in memory, from the bridge's start. A command signed before
//! that is refused ([`Refusal::SignedBeforeStart`]): the bridge has no record of whether it took
//! it before its restart, so it could be a replay, and the commander signs it anew.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use base64::Engine;
use base64::engine::general_purpose::STANDARD as BASE64;
use ring::rand::SecureRandom;
use rustls::SignatureScheme;
use rustls::crypto::ring::sign::any_supported_type;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{
    CertificateDer, PrivateKeyDer, SignatureVerificationAlgorithm, TrustAnchor, UnixTime,
};
use rustls::sign::SigningKey;
use serde_json::{Value, json};

use crate::network_command::NetworkCommand;

/// How far a command's signing time may be from the bridge's clock, either way. Long enough for
/// lab clocks kept by NTP and a slow network, short enough that the nonces to remember stay few.
pub const FRESHNESS: Duration = Duration::from_secs(30);

/// The first line of the signed bytes: what they are, and the format's version.
const DOMAIN: &str = "sabir-command-v1";

/// Bytes of a nonce.
const NONCE_LEN: usize = 16;

/// The signature schemes a command may be signed with: TLS 1.3's, no SHA-1 and no PKCS #1 v1.5.
const SCHEMES: [SignatureScheme; 6] = [
    SignatureScheme::ECDSA_NISTP256_SHA256,
    SignatureScheme::ECDSA_NISTP384_SHA384,
    SignatureScheme::ED25519,
    SignatureScheme::RSA_PSS_SHA256,
    SignatureScheme::RSA_PSS_SHA384,
    SignatureScheme::RSA_PSS_SHA512,
];

/// The algorithm that checks a signature of `scheme` (one of [`SCHEMES`]).
fn algorithm(scheme: SignatureScheme) -> Option<&'static dyn SignatureVerificationAlgorithm> {
    Some(match scheme {
        SignatureScheme::ECDSA_NISTP256_SHA256 => webpki::ring::ECDSA_P256_SHA256,
        SignatureScheme::ECDSA_NISTP384_SHA384 => webpki::ring::ECDSA_P384_SHA384,
        SignatureScheme::ED25519 => webpki::ring::ED25519,
        SignatureScheme::RSA_PSS_SHA256 => webpki::ring::RSA_PSS_2048_8192_SHA256_LEGACY_KEY,
        SignatureScheme::RSA_PSS_SHA384 => webpki::ring::RSA_PSS_2048_8192_SHA384_LEGACY_KEY,
        SignatureScheme::RSA_PSS_SHA512 => webpki::ring::RSA_PSS_2048_8192_SHA512_LEGACY_KEY,
        _ => return None,
    })
}

/// Why a commander's certificate and key, or a CA file, cannot sign or check commands.
#[derive(Debug, thiserror::Error)]
pub enum SignerError {
    /// A PEM file that could not be read, holds nothing of the kind, or holds it malformed.
    #[error("{what} `{}`: {problem}", path.display())]
    File {
        /// "certificate", "private key" or "CA certificate".
        what: &'static str,
        /// Its path.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// The key is of a kind no supported scheme signs with.
    #[error("private key `{}`: no signature scheme of {SCHEMES:?} signs with it", path.display())]
    NoScheme {
        /// The key's path.
        path: PathBuf,
    },
    /// The system's random source failed (no nonce).
    #[error("the system's random source failed: no nonce for the command")]
    Random,
    /// Signing failed.
    #[error("signing the command failed: {0}")]
    Sign(String),
}

/// Why the bridge did not take a command's signature. Each says what to fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// No `signed` object.
    #[error(
        "the command is not signed: this bridge takes commands signed by {0} (sabir-bridge command and the remote console sign with their --tls-cert and --tls-key)"
    )]
    Unsigned(String),
    /// A field missing or not what it should be.
    #[error("the signature's `{field}` {problem}")]
    Malformed {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// Signed for another rig.
    #[error("signed for rig {signed:?}, not this rig ({this:?})")]
    OtherRig {
        /// The rig the signature names.
        signed: String,
        /// This bridge's rig.
        this: String,
    },
    /// Signed too long before (or after) the bridge's clock.
    #[error(
        "signed {skew_ms} ms from this bridge's clock, more than {} s: a replay, or the clocks differ (keep them by NTP)",
        FRESHNESS.as_secs()
    )]
    Stale {
        /// The bridge's time minus the signing time, ms.
        skew_ms: i64,
    },
    /// Taken before: the same signed command again.
    #[error("this signed command was taken before: a replay")]
    Replayed,
    /// Signed before this bridge started, when it kept no record of the commands it took.
    #[error(
        "signed {before_ms} ms before this bridge started: it keeps no record of what it took before, so this may be a replay; send the command again"
    )]
    SignedBeforeStart {
        /// The bridge's start minus the signing time, ms.
        before_ms: u64,
    },
    /// The certificate is not one the lab's CA signed for a client, or not valid now.
    #[error("the signer's certificate is not one this bridge's CA signed for a client: {0}")]
    Untrusted(String),
    /// The signature does not match the command, the rig, the time, the nonce and the key.
    #[error("the signature does not match the command and the signer's certificate")]
    BadSignature,
    /// A certificate the CA signed, but its name is not among the signers.
    #[error("signed by {name:?}, who is not among the command signers ({signers})")]
    NotASigner {
        /// The certificate's common name.
        name: String,
        /// Who may sign.
        signers: String,
    },
}

/// A commander's signing identity: its certificate chain and private key.
pub struct CommandSigner {
    chain: Vec<CertificateDer<'static>>,
    key: Arc<dyn SigningKey>,
    key_path: PathBuf,
}

impl std::fmt::Debug for CommandSigner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CommandSigner")
            .field("certificates", &self.chain.len())
            .field("key", &self.key_path)
            .finish()
    }
}

impl CommandSigner {
    /// The identity in a PEM certificate file (the chain, its own certificate first) and its
    /// PEM private key: the same files as the TLS session's.
    pub fn from_files(cert: &Path, key: &Path) -> Result<Self, SignerError> {
        let chain = read_certificates("certificate", cert)?;
        let bad_key = |problem: String| SignerError::File {
            what: "private key",
            path: key.to_path_buf(),
            problem,
        };
        let der = PrivateKeyDer::from_pem_file(key).map_err(|e| bad_key(e.to_string()))?;
        let signing = any_supported_type(&der).map_err(|e| bad_key(e.to_string()))?;
        if signing.choose_scheme(&SCHEMES).is_none() {
            return Err(SignerError::NoScheme {
                path: key.to_path_buf(),
            });
        }
        Ok(Self {
            chain,
            key: signing,
            key_path: key.to_path_buf(),
        })
    }

    /// The query payload of `command` for rig `rig`, signed at `now` with a fresh nonce.
    pub fn sign(
        &self,
        rig: &str,
        command: NetworkCommand,
        now: SystemTime,
    ) -> Result<String, SignerError> {
        let mut nonce = [0u8; NONCE_LEN];
        ring::rand::SystemRandom::new()
            .fill(&mut nonce)
            .map_err(|_| SignerError::Random)?;
        let nonce = sabir_protocol::hex::encode(&nonce);
        let issued_ms = unix_ms(now);
        let signer = self
            .key
            .choose_scheme(&SCHEMES)
            .ok_or_else(|| SignerError::NoScheme {
                path: self.key_path.clone(),
            })?;
        let signature = signer
            .sign(&signed_bytes(rig, command.name(), issued_ms, &nonce))
            .map_err(|e| SignerError::Sign(e.to_string()))?;
        let certificates: Vec<String> = self.chain.iter().map(|c| BASE64.encode(c)).collect();
        Ok(json!({
            "command": command.name(),
            "signed": {
                "rig": rig,
                "issued-ms": issued_ms,
                "nonce": nonce,
                "scheme": u16::from(signer.scheme()),
                "certificates": certificates,
                "signature": BASE64.encode(signature),
            }
        })
        .to_string())
    }
}

/// What the bridge checks a command's signature against: the lab's CA, who may sign, and the
/// nonces taken within [`FRESHNESS`].
pub struct SignatureCheck {
    anchors: Vec<TrustAnchor<'static>>,
    signers: Vec<String>,
    /// Nonce → signing time (ms) of every command taken in the last two freshness spans.
    taken: Mutex<HashMap<[u8; NONCE_LEN], u64>>,
    /// When `taken` began (ms since the Unix epoch): a command signed before it is refused.
    remembers_since_ms: u64,
}

impl SignatureCheck {
    /// Checks against the CA certificates in the PEM file `ca` (the session's `zenoh-tls-ca`),
    /// taking signatures of certificates whose common name is one of `signers`.
    pub fn from_ca_file(ca: &Path, signers: Vec<String>) -> Result<Self, SignerError> {
        let certificates = read_certificates("CA certificate", ca)?;
        let anchors = certificates
            .iter()
            .map(|c| {
                webpki::anchor_from_trusted_cert(c)
                    .map(|a| a.to_owned())
                    .map_err(|e| SignerError::File {
                        what: "CA certificate",
                        path: ca.to_path_buf(),
                        problem: format!("not a CA certificate webpki can use: {e}"),
                    })
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            anchors,
            signers,
            taken: Mutex::new(HashMap::new()),
            remembers_since_ms: unix_ms(SystemTime::now()),
        })
    }

    /// Who may sign.
    pub fn signers(&self) -> &[String] {
        &self.signers
    }

    /// Checks the signature of the command payload `payload` (asking for `command`) for rig
    /// `rig` at `now`: the common name of its signer when it holds, the first thing wrong
    /// otherwise. A command is taken once: a second check of the same payload is a replay.
    pub fn verify(
        &self,
        payload: &Value,
        command: NetworkCommand,
        rig: &str,
        now: SystemTime,
    ) -> Result<String, Refusal> {
        let Some(signed) = payload.get("signed") else {
            return Err(Refusal::Unsigned(self.signers.join(", ")));
        };
        let text = |field: &'static str| {
            signed[field].as_str().ok_or(Refusal::Malformed {
                field,
                problem: "is missing or not a string".into(),
            })
        };
        let signed_rig = text("rig")?;
        if signed_rig != rig {
            return Err(Refusal::OtherRig {
                signed: signed_rig.to_owned(),
                this: rig.to_owned(),
            });
        }
        let issued_ms = signed["issued-ms"].as_u64().ok_or(Refusal::Malformed {
            field: "issued-ms",
            problem: "is missing or not a whole number of milliseconds".into(),
        })?;
        let now_ms = unix_ms(now);
        let skew_ms = now_ms as i64 - issued_ms as i64;
        if skew_ms.unsigned_abs() > FRESHNESS.as_millis() as u64 {
            return Err(Refusal::Stale { skew_ms });
        }
        let nonce_text = text("nonce")?;
        let mut nonce = [0u8; NONCE_LEN];
        sabir_protocol::hex::decode_into(nonce_text, &mut nonce).ok_or(Refusal::Malformed {
            field: "nonce",
            problem: format!("must be {NONCE_LEN} bytes in hex"),
        })?;
        let algorithm = signed["scheme"]
            .as_u64()
            .and_then(|s| u16::try_from(s).ok())
            .map(SignatureScheme::from)
            .and_then(algorithm)
            .ok_or(Refusal::Malformed {
                field: "scheme",
                problem: format!("must be the code point of one of {SCHEMES:?}"),
            })?;
        let certificates: Vec<CertificateDer<'static>> = signed["certificates"]
            .as_array()
            .filter(|a| !a.is_empty())
            .ok_or(Refusal::Malformed {
                field: "certificates",
                problem: "must be a non-empty array".into(),
            })?
            .iter()
            .map(|c| {
                c.as_str()
                    .and_then(|c| BASE64.decode(c).ok())
                    .map(CertificateDer::from)
                    .ok_or(Refusal::Malformed {
                        field: "certificates",
                        problem: "holds an entry that is not base64".into(),
                    })
            })
            .collect::<Result<_, _>>()?;
        let signature = BASE64
            .decode(text("signature")?)
            .map_err(|_| Refusal::Malformed {
                field: "signature",
                problem: "is not base64".into(),
            })?;
        let own = webpki::EndEntityCert::try_from(&certificates[0])
            .map_err(|e| Refusal::Untrusted(format!("{e:?}")))?;
        own.verify_for_usage(
            webpki::ALL_VERIFICATION_ALGS,
            &self.anchors,
            &certificates[1..],
            UnixTime::since_unix_epoch(Duration::from_millis(now_ms)),
            webpki::KeyUsage::client_auth(),
            None,
            None,
        )
        .map_err(|e| Refusal::Untrusted(format!("{e:?}")))?;
        own.verify_signature(
            algorithm,
            &signed_bytes(rig, command.name(), issued_ms, nonce_text),
            &signature,
        )
        .map_err(|_| Refusal::BadSignature)?;
        let name = common_name(&certificates[0])
            .ok_or_else(|| Refusal::Untrusted("its subject has no common name".into()))?;
        if !self.signers.contains(&name) {
            return Err(Refusal::NotASigner {
                name,
                signers: self.signers.join(", "),
            });
        }
        // Last, so only signers' commands fill the table; what is older than two freshness
        // spans could not be taken again anyway, and what is older than the table cannot be
        // told from a replay.
        if issued_ms < self.remembers_since_ms {
            return Err(Refusal::SignedBeforeStart {
                before_ms: self.remembers_since_ms - issued_ms,
            });
        }
        let mut taken = self.taken.lock().unwrap_or_else(|p| p.into_inner());
        let span = 2 * FRESHNESS.as_millis() as u64;
        taken.retain(|_, at| now_ms.abs_diff(*at) <= span);
        if taken.insert(nonce, issued_ms).is_some() {
            return Err(Refusal::Replayed);
        }
        Ok(name)
    }
}

/// The bytes a command's signature covers.
fn signed_bytes(rig: &str, command: &str, issued_ms: u64, nonce: &str) -> Vec<u8> {
    format!("{DOMAIN}\n{rig}\n{command}\n{issued_ms}\n{nonce}").into_bytes()
}

/// Milliseconds since the Unix epoch (0 before it).
fn unix_ms(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// Every certificate in a PEM file, or what is wrong with it.
fn read_certificates(
    what: &'static str,
    path: &Path,
) -> Result<Vec<CertificateDer<'static>>, SignerError> {
    let bad = |problem: String| SignerError::File {
        what,
        path: path.to_path_buf(),
        problem,
    };
    let certificates = CertificateDer::pem_file_iter(path)
        .map_err(|e| bad(e.to_string()))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| bad(e.to_string()))?;
    if certificates.is_empty() {
        return Err(bad("holds no PEM certificate".into()));
    }
    Ok(certificates)
}

/// The subject's first common name.
fn common_name(der: &[u8]) -> Option<String> {
    let (_, certificate) = x509_parser::parse_x509_certificate(der).ok()?;
    let name = certificate.subject().iter_common_name().next()?;
    name.as_str().ok().map(str::to_owned)
}

#[cfg(test)]
mod tests {
    use super::*;
    use sabir_e2e::tls::{TestCa, TlsTriple};

    struct Lab {
        dir: PathBuf,
        alice: TlsTriple,
        bob: TlsTriple,
        stranger: TlsTriple,
    }

    impl Lab {
        fn new(name: &str) -> Self {
            let dir = std::env::temp_dir().join(format!(
                "sabir-signed-command-{name}-{}",
                std::process::id()
            ));
            let lab = TestCa::new(&dir, "lab");
            let other = TestCa::new(&dir, "other");
            Self {
                alice: lab.leaf("alice"),
                bob: lab.leaf("bob"),
                stranger: other.leaf("alice"),
                dir,
            }
        }

        fn check(&self, signers: &[&str]) -> SignatureCheck {
            SignatureCheck::from_ca_file(
                &self.alice.ca,
                signers.iter().map(|s| (*s).to_owned()).collect(),
            )
            .unwrap()
        }
    }

    impl Drop for Lab {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }

    fn signer(t: &TlsTriple) -> CommandSigner {
        CommandSigner::from_files(&t.cert, &t.key).unwrap()
    }

    fn payload(text: &str) -> Value {
        serde_json::from_str(text).unwrap()
    }

    /// What `check` makes of `p` as a stop for `bench-a` at `at`.
    fn take_stop(check: &SignatureCheck, p: &Value, at: SystemTime) -> Result<String, Refusal> {
        check.verify(p, NetworkCommand::Stop, "bench-a", at)
    }

    /// A stop for `bench-a`, signed with `t`'s key at `now`, as the bridge receives it.
    fn signed_stop(t: &TlsTriple, now: SystemTime) -> Value {
        payload(
            &signer(t)
                .sign("bench-a", NetworkCommand::Stop, now)
                .unwrap(),
        )
    }

    #[test]
    fn a_signed_command_is_taken_once_and_names_its_signer() {
        let lab = Lab::new("once");
        let check = lab.check(&["alice"]);
        let now = SystemTime::now();
        let p = signed_stop(&lab.alice, now);
        assert_eq!(
            crate::network_command::parse_payload(Some(&p.to_string())),
            Ok(NetworkCommand::Stop),
            "a signed payload still names its command"
        );
        assert_eq!(take_stop(&check, &p, now), Ok("alice".to_owned()));
        assert_eq!(take_stop(&check, &p, now), Err(Refusal::Replayed));
        // A second command, signed anew, is taken.
        let again = signed_stop(&lab.alice, now);
        assert!(take_stop(&check, &again, now).is_ok());
    }

    #[test]
    fn a_command_changed_on_the_way_or_for_another_rig_or_time_is_refused() {
        let lab = Lab::new("changed");
        let check = lab.check(&["alice", "bob"]);
        let now = SystemTime::now();
        let p = signed_stop(&lab.alice, now);
        // The same signature on another command (a router that turns a stop into a resume).
        assert_eq!(
            check.verify(&p, NetworkCommand::Resume, "bench-a", now),
            Err(Refusal::BadSignature)
        );
        // Another rig's bridge.
        assert!(matches!(
            check.verify(&p, NetworkCommand::Stop, "bench-b", now),
            Err(Refusal::OtherRig { .. })
        ));
        // Too late, or from a clock far ahead.
        let skew = FRESHNESS + Duration::from_secs(1);
        assert!(matches!(
            take_stop(&check, &p, now + skew),
            Err(Refusal::Stale { skew_ms }) if skew_ms > 30_000
        ));
        assert!(matches!(
            take_stop(&check, &p, now - skew),
            Err(Refusal::Stale { skew_ms }) if skew_ms < -30_000
        ));
        // A changed time or nonce breaks the signature.
        let mut later = p.clone();
        later["signed"]["issued-ms"] = json!(p["signed"]["issued-ms"].as_u64().unwrap() + 1);
        assert_eq!(take_stop(&check, &later, now), Err(Refusal::BadSignature));
        // Bob's certificate with Alice's signature.
        let mut swapped = p.clone();
        let bob = signed_stop(&lab.bob, now);
        swapped["signed"]["certificates"] = bob["signed"]["certificates"].clone();
        assert_eq!(take_stop(&check, &swapped, now), Err(Refusal::BadSignature));
        // The untouched payload is still good.
        assert_eq!(take_stop(&check, &p, now), Ok("alice".to_owned()));
    }

    #[test]
    fn only_named_signers_of_the_labs_ca_are_taken() {
        let lab = Lab::new("who");
        let check = lab.check(&["alice"]);
        let now = SystemTime::now();
        // Bob's certificate is the lab's, but Bob is not a signer.
        let bob = signed_stop(&lab.bob, now);
        let err = take_stop(&check, &bob, now).unwrap_err();
        assert!(
            matches!(&err, Refusal::NotASigner { name, .. } if name == "bob"),
            "{err}"
        );
        // A certificate named "alice" from a CA this bridge does not trust.
        let stranger = signed_stop(&lab.stranger, now);
        assert!(matches!(
            take_stop(&check, &stranger, now),
            Err(Refusal::Untrusted(_))
        ));
        // Unsigned: the refusal says who may sign and how.
        let err = take_stop(&check, &payload(&NetworkCommand::Stop.payload()), now).unwrap_err();
        assert_eq!(err, Refusal::Unsigned("alice".into()));
        assert!(err.to_string().contains("--tls-key"), "{err}");
    }

    #[test]
    fn a_command_signed_before_the_bridge_restarted_is_refused_as_a_possible_replay() {
        let lab = Lab::new("restart");
        let now = SystemTime::now();
        let second = Duration::from_secs(1);
        let p = signed_stop(&lab.alice, now);
        // The bridge, up for a minute, takes it.
        let mut before = lab.check(&["alice"]);
        before.remembers_since_ms = unix_ms(now - 60 * second);
        assert_eq!(take_stop(&before, &p, now), Ok("alice".to_owned()));
        // Restarted a second later, it has no record of that and refuses the same payload,
        // though it is still fresh.
        let mut after = lab.check(&["alice"]);
        after.remembers_since_ms = unix_ms(now + second);
        let err = take_stop(&after, &p, now + 2 * second).unwrap_err();
        assert_eq!(err, Refusal::SignedBeforeStart { before_ms: 1000 });
        assert!(err.to_string().contains("send the command again"), "{err}");
        // The command signed anew after the restart is taken.
        let anew = signed_stop(&lab.alice, now + 2 * second);
        assert_eq!(
            take_stop(&after, &anew, now + 2 * second),
            Ok("alice".to_owned())
        );
    }

    #[test]
    fn malformed_signatures_name_the_field() {
        let lab = Lab::new("malformed");
        let check = lab.check(&["alice"]);
        let now = SystemTime::now();
        let good = signed_stop(&lab.alice, now);
        for (field, bad) in [
            ("nonce", json!("abc")),
            ("nonce", json!(7)),
            ("scheme", json!(0x0201)), // RSA PKCS #1 with SHA-1
            ("certificates", json!([])),
            ("certificates", json!(["not base64!"])),
            ("signature", json!("***")),
            ("issued-ms", json!("yesterday")),
            ("rig", json!(null)),
        ] {
            let mut p = good.clone();
            p["signed"][field] = bad.clone();
            let err = take_stop(&check, &p, now).unwrap_err();
            assert!(
                matches!(&err, Refusal::Malformed { field: f, .. } if *f == field),
                "{field} = {bad}: {err}"
            );
            assert!(err.to_string().contains(field), "{err}");
        }
    }

    #[test]
    fn files_that_cannot_sign_are_refused_with_their_path() {
        let lab = Lab::new("files");
        let err = CommandSigner::from_files(&lab.alice.cert, &lab.alice.cert).unwrap_err();
        assert!(
            err.to_string().contains("private key") && err.to_string().contains("alice.pem"),
            "{err}"
        );
        let err = CommandSigner::from_files(&lab.alice.key, &lab.alice.key).unwrap_err();
        assert!(
            err.to_string().contains("holds no PEM certificate"),
            "{err}"
        );
        let err = SignatureCheck::from_ca_file(&lab.dir.join("nowhere.pem"), vec![])
            .err()
            .unwrap();
        assert!(err.to_string().contains("nowhere.pem"), "{err}");
    }
}
