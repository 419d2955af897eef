//! Authentication of the monitor's heartbeat and alarm streams: every heartbeat and alarm carries
//! the monitor's boot nonce (random, new at every start), a sequence number, and an HMAC-SHA256
//! over every byte before the tag, keyed with a 32-byte secret from a key file that only the
//! services' user can read. The delegator accepts the dead-man input and alarms only from the
//! authenticated, unbroken stream (see the controller's monitor link). Another process of
//! another user cannot read the key and so cannot forge either stream; a process of the
//! services' own user can (see docs/deployment.md, threat model).
//!
//! Cost: one HMAC-SHA256 over about 100 or 200 bytes per heartbeat or alarm (a few
//! microseconds), at the heartbeat rate, never per 2 kHz tick. Signing and verifying allocate
//! nothing: the keyed state is computed once and copied per message.

use std::io::Write;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use hmac::{Hmac, KeyInit, Mac};
use sha2::Sha256;

use crate::{Alarm, Heartbeat};

/// Bytes of the secret key.
pub const KEY_LEN: usize = 32;
/// Bytes of the authentication tag each signed payload ends with.
pub const MAC_LEN: usize = 32;

/// Why a key file could not be used or written.
#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    /// No key file is configured.
    #[error(
        "security.key-file is not set: the monitor signs its heartbeat and alarms with that key and the controller accepts only what verifies (make one with `monitor keygen --out FILE`)"
    )]
    NotConfigured,
    /// The file could not be read.
    #[error("cannot read the key file {}: {source}", path.display())]
    Read {
        /// The key file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// Another user or a group may read or write the file.
    #[error(
        "the key file {} is open to others (mode {mode:04o}): `chmod 600` it (only its owner, the services' user, may read it)",
        path.display()
    )]
    Permissions {
        /// The key file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// The file belongs to another user than the one this process runs as.
    #[error(
        "the key file {} belongs to uid {owner}, not to this process's user (uid {user}): `chown` it to the services' user",
        path.display()
    )]
    Owner {
        /// The key file.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// The user this process runs as.
        user: u32,
    },
    /// The content is not 64 hexadecimal digits.
    #[error(
        "the key file {} does not hold a key: expected 64 hexadecimal digits (make one with `monitor keygen --out FILE`)",
        path.display()
    )]
    Format {
        /// The key file.
        path: PathBuf,
    },
    /// A new key would overwrite an existing file.
    #[error("{} exists: a new key never replaces one (remove it first)", path.display())]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// The file could not be written.
    #[error("cannot write the key file {}: {source}", path.display())]
    Write {
        /// The key file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The operating system gave no random bytes.
    #[error("no random bytes from the operating system: {0}")]
    Random(std::io::Error),
}

/// Fills `buf` from the kernel's random source (`getrandom(2)`).
fn random_bytes(buf: &mut [u8]) -> Result<(), KeyError> {
    let mut filled = 0;
    while filled < buf.len() {
        // SAFETY: getrandom writes at most `len` bytes into the valid buffer it is given.
        let n =
            unsafe { libc::getrandom(buf[filled..].as_mut_ptr().cast(), buf.len() - filled, 0) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(KeyError::Random(e));
        }
        filled += n as usize;
    }
    Ok(())
}

/// A fresh random boot nonce: the monitor draws one at start, so that heartbeats of an earlier
/// run (or another monitor) can never pass for the current one's.
pub fn boot_nonce() -> Result<u64, KeyError> {
    let mut b = [0u8; 8];
    random_bytes(&mut b)?;
    Ok(u64::from_le_bytes(b))
}

/// The secret that authenticates the monitor's streams, keyed once.
#[derive(Clone)]
pub struct StreamKey {
    keyed: Hmac<Sha256>,
}

impl std::fmt::Debug for StreamKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StreamKey(..)")
    }
}

impl StreamKey {
    /// A key from its bytes.
    pub fn from_bytes(bytes: &[u8; KEY_LEN]) -> Self {
        Self {
            keyed: Hmac::<Sha256>::new_from_slice(bytes).expect("HMAC takes a key of any length"),
        }
    }

    /// Reads the configured key file (`security.key-file`); none configured is an error.
    pub fn from_config(key_file: Option<&Path>) -> Result<Self, KeyError> {
        Self::load(key_file.ok_or(KeyError::NotConfigured)?)
    }

    /// Reads a key file: 64 hexadecimal digits (surrounding white space ignored), not readable
    /// or writable by other users.
    pub fn load(path: &Path) -> Result<Self, KeyError> {
        let read = |source| KeyError::Read {
            path: path.to_owned(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read)?;
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o077 != 0 {
            return Err(KeyError::Permissions {
                path: path.to_owned(),
                mode,
            });
        }
        // SAFETY: geteuid(2) has no preconditions and cannot fail.
        let user = unsafe { libc::geteuid() };
        if meta.uid() != user {
            return Err(KeyError::Owner {
                path: path.to_owned(),
                owner: meta.uid(),
                user,
            });
        }
        let text = std::fs::read_to_string(path).map_err(read)?;
        let hex = text.trim();
        let format = || KeyError::Format {
            path: path.to_owned(),
        };
        let mut bytes = [0u8; KEY_LEN];
        crate::hex::decode_into(hex, &mut bytes).ok_or_else(format)?;
        Ok(Self::from_bytes(&bytes))
    }

    /// Writes a new random key to `path` (mode 0600, never over an existing file).
    pub fn generate(path: &Path) -> Result<(), KeyError> {
        let mut bytes = [0u8; KEY_LEN];
        random_bytes(&mut bytes)?;
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)
            .map_err(|source| match source.kind() {
                std::io::ErrorKind::AlreadyExists => KeyError::Exists {
                    path: path.to_owned(),
                },
                _ => KeyError::Write {
                    path: path.to_owned(),
                    source,
                },
            })?;
        let hex = crate::hex::encode(&bytes);
        // The umask cannot widen 0600, but an existing ACL default could: set it explicitly.
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .and_then(|()| writeln!(file, "{hex}"))
            .and_then(|()| file.sync_all())
            .map_err(|source| KeyError::Write {
                path: path.to_owned(),
                source,
            })
    }

    /// Writes the tag of `payload` into it.
    pub fn sign<T: Signed>(&self, payload: &mut T) {
        let mut mac = self.keyed.clone();
        mac.update(payload.signed_bytes());
        let tag: [u8; MAC_LEN] = mac.finalize().into_bytes().into();
        *payload.mac_mut() = tag;
    }

    /// Whether `payload` carries the tag this key gives it (compared in constant time).
    pub fn verify<T: Signed>(&self, payload: &T) -> bool {
        let mut mac = self.keyed.clone();
        mac.update(payload.signed_bytes());
        mac.verify_slice(payload.mac()).is_ok()
    }
}

/// A payload that ends with an authentication tag over every byte before it.
pub trait Signed {
    /// The bytes the tag covers: the whole payload before the tag.
    fn signed_bytes(&self) -> &[u8];
    /// The tag.
    fn mac(&self) -> &[u8; MAC_LEN];
    /// The tag, to write it.
    fn mac_mut(&mut self) -> &mut [u8; MAC_LEN];
}

/// The first `len` bytes of `value`.
///
/// # Safety
/// `T` must have no padding in its first `len` bytes (every byte initialized), and
/// `len <= size_of::<T>()`.
unsafe fn prefix_bytes<T>(value: &T, len: usize) -> &[u8] {
    // SAFETY: the caller guarantees the bytes exist and are initialized; the slice borrows
    // `value`, so it cannot outlive it.
    unsafe { std::slice::from_raw_parts((value as *const T).cast::<u8>(), len) }
}

// The signed payloads have no padding: their size is the sum of their fields' sizes (the layout
// tables in their docs; `tests/layout.rs` checks every offset).
const _: () = assert!(std::mem::size_of::<crate::MessageHeader>() == 2 + 2 + 4 + 8 + 8 + 8);
const _: () = assert!(
    std::mem::size_of::<Heartbeat>() == 32 + 8 + 4 + 4 + 4 + 4 + 8 + MAC_LEN
        && std::mem::offset_of!(Heartbeat, mac) == std::mem::size_of::<Heartbeat>() - MAC_LEN
);
const _: () = assert!(
    std::mem::size_of::<Alarm>()
        == 32 + 8 + 8 + 4 + 4 + 4 + 4 + 8 + 8 + 8 + 2 * 8 + 4 + 4 + 8 * 8 + 4 + 4 + 8 + 8 + MAC_LEN
        && std::mem::offset_of!(Alarm, mac) == std::mem::size_of::<Alarm>() - MAC_LEN
);

impl Signed for Heartbeat {
    fn signed_bytes(&self) -> &[u8] {
        // SAFETY: no padding (asserted above); the tag is the last field.
        unsafe { prefix_bytes(self, std::mem::offset_of!(Heartbeat, mac)) }
    }
    fn mac(&self) -> &[u8; MAC_LEN] {
        &self.mac
    }
    fn mac_mut(&mut self) -> &mut [u8; MAC_LEN] {
        &mut self.mac
    }
}

impl Signed for Alarm {
    fn signed_bytes(&self) -> &[u8] {
        // SAFETY: no padding (asserted above); the tag is the last field.
        unsafe { prefix_bytes(self, std::mem::offset_of!(Alarm, mac)) }
    }
    fn mac(&self) -> &[u8; MAC_LEN] {
        &self.mac
    }
    fn mac_mut(&mut self) -> &mut [u8; MAC_LEN] {
        &mut self.mac
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Component, Health, MessageHeader, PayloadKind};

    fn heartbeat() -> Heartbeat {
        Heartbeat {
            header: MessageHeader::new(PayloadKind::Heartbeat, 5, 0, 9),
            sequence: 3,
            component: Component::Monitor as u32,
            health: Health::Ok as u32,
            pid: 1,
            armed: 1,
            boot_nonce: 77,
            mac: [0; MAC_LEN],
        }
    }

    #[test]
    fn a_signed_heartbeat_verifies_and_any_change_breaks_it() {
        let key = StreamKey::from_bytes(&[7; KEY_LEN]);
        let mut hb = heartbeat();
        key.sign(&mut hb);
        assert!(key.verify(&hb));
        for change in [
            |h: &mut Heartbeat| h.sequence += 1,
            |h: &mut Heartbeat| h.armed = 0,
            |h: &mut Heartbeat| h.boot_nonce ^= 1,
            |h: &mut Heartbeat| h.header.mono_ns += 1,
            |h: &mut Heartbeat| h.mac[31] ^= 1,
        ] {
            let mut forged = hb;
            change(&mut forged);
            assert!(!key.verify(&forged));
        }
        assert!(
            !StreamKey::from_bytes(&[8; KEY_LEN]).verify(&hb),
            "another key"
        );
    }

    #[test]
    fn key_files_are_made_private_never_overwritten_and_checked_when_read() {
        let dir = std::env::temp_dir().join(format!("sabir-key-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("monitor.key");
        let _ = std::fs::remove_file(&path);
        StreamKey::generate(&path).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert!(matches!(
            StreamKey::generate(&path),
            Err(KeyError::Exists { .. })
        ));
        let a = StreamKey::load(&path).unwrap();
        let mut hb = heartbeat();
        a.sign(&mut hb);
        assert!(StreamKey::load(&path).unwrap().verify(&hb), "the same key");
        for open in [0o644, 0o640, 0o660, 0o604] {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(open)).unwrap();
            assert!(
                matches!(
                    StreamKey::load(&path),
                    Err(KeyError::Permissions { mode, .. }) if mode == open
                ),
                "mode {open:o} refused"
            );
        }
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o400)).unwrap();
        assert!(
            StreamKey::load(&path).is_ok(),
            "read-only for its owner is fine"
        );
        // Another owner: only root can hand a file to another user, so only root tries it.
        // SAFETY: geteuid(2) has no preconditions.
        if unsafe { libc::geteuid() } == 0 {
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
            std::os::unix::fs::chown(&path, Some(65534), None).unwrap();
            assert!(matches!(
                StreamKey::load(&path),
                Err(KeyError::Owner {
                    owner: 65534,
                    user: 0,
                    ..
                })
            ));
            std::os::unix::fs::chown(&path, Some(0), None).unwrap();
        }
        std::fs::write(&path, "not hex\n").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert!(matches!(
            StreamKey::load(&path),
            Err(KeyError::Format { .. })
        ));
        assert!(matches!(
            StreamKey::load(&dir.join("missing.key")),
            Err(KeyError::Read { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn boot_nonces_differ() {
        assert_ne!(boot_nonce().unwrap(), boot_nonce().unwrap());
    }
}
