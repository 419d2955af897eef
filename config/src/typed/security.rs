//! `[security]`: who may vouch and who may command, validated.

use super::absolute_path_or_none;
use crate::error::Problems;
use crate::raw::RawSecurity;

/// `[security]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SecurityConfig {
    /// The key file that authenticates the monitor's heartbeat and alarms (`security.key-file`),
    /// if configured. The monitor and controller refuse to start without one.
    pub key_file: Option<std::path::PathBuf>,
    /// The Unix socket on which the controller takes operator requests
    /// (`security.operator-socket`, resolved: never empty).
    pub operator_socket: std::path::PathBuf,
    /// The group whose members may command the delegator (`security.operator-group`); other
    /// users who reach the socket may only read its status.
    pub operator_group: Option<String>,
}

/// Longest path a Unix socket address holds (`sun_path` is 108 bytes, one for the NUL).
pub(super) const MAX_SOCKET_PATH: usize = 107;

pub(super) fn validate_security(
    raw: &RawSecurity,
    prefix: &str,
    p: &mut Problems,
) -> SecurityConfig {
    let operator_socket =
        absolute_path_or_none(p, "security.operator-socket", &raw.operator_socket)
            .unwrap_or_else(|| std::env::temp_dir().join(format!("sabir-{prefix}.sock")));
    let length = operator_socket.as_os_str().len();
    if length > MAX_SOCKET_PATH {
        p.add(
            "security.operator-socket",
            format!(
                "a Unix socket path holds at most {MAX_SOCKET_PATH} bytes, `{}` has {length}",
                operator_socket.display()
            ),
        );
    }
    let operator_group = (!raw.operator_group.is_empty()).then(|| raw.operator_group.clone());
    if let Some(group) = &operator_group
        && !group
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
    {
        p.add(
            "security.operator-group",
            format!("must be a group name (letters, digits, `_`, `-`, `.`), got \"{group}\""),
        );
    }
    SecurityConfig {
        key_file: (!raw.key_file.is_empty()).then(|| std::path::PathBuf::from(&raw.key_file)),
        operator_socket,
        operator_group,
    }
}
