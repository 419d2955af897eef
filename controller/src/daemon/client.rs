//! The operator side of the delegator: one request per connection to its operator socket, one
//! reply. The controller learns who asks from the kernel, so this needs no iceoryx2 node and
//! works for any user who can reach the socket (what that user may do is the controller's
//! decision: see `operators`).

use std::io::{ErrorKind, Read, Write};
use std::path::PathBuf;
use std::time::Duration;

use sabir_config::SabirConfig;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{
    CONTROL_REPLY_BYTES, ControlCommand, ControlReply, ControlRequest, MessageHeader, MotionKind,
    PayloadKind,
};

use super::DaemonError;
use super::connect::connect_within;

/// The operator socket of one controller.
pub struct ControlClient {
    socket: PathBuf,
}

impl ControlClient {
    /// A client of the controller whose operator socket `config` names
    /// (`security.operator-socket`). Nothing is opened until a request is sent.
    pub fn connect(config: &SabirConfig) -> Result<Self, DaemonError> {
        Ok(Self {
            socket: config.security.operator_socket.clone(),
        })
    }

    /// Sends a command and waits up to `timeout` for the reply. A refusal comes back as a reply
    /// with `accepted == 0`.
    pub fn request(
        &self,
        command: ControlCommand,
        decision: u32,
        params: [f64; 8],
        timeout: Duration,
    ) -> Result<ControlReply, DaemonError> {
        let request_id = monotonic_ns();
        let request = ControlRequest {
            header: MessageHeader::new(PayloadKind::ControlRequest, 0, 0, monotonic_ns()),
            request_id,
            command: command as u32,
            decision,
            params,
        };
        let no_answer = |detail: String| {
            DaemonError::Common(sabir_daemon_kit::Failure::NoAnswer {
                daemon: "controller",
                at: self.socket.display().to_string(),
                detail,
            })
        };
        let timeout = timeout.max(Duration::from_millis(1));
        let mut stream = connect_within(&self.socket, timeout).map_err(|e| {
            no_answer(match e.kind() {
                ErrorKind::NotFound => "it does not exist".to_owned(),
                ErrorKind::ConnectionRefused => "nobody listens on it".to_owned(),
                ErrorKind::PermissionDenied => {
                    "permission denied (this user may not reach the socket)".to_owned()
                }
                _ => format!("connecting failed: {e}"),
            })
        })?;
        stream
            .set_read_timeout(Some(timeout))
            .and_then(|()| stream.set_write_timeout(Some(timeout)))
            .map_err(|e| no_answer(format!("setting timeouts failed: {e}")))?;
        stream
            .write_all(&request.to_bytes())
            .map_err(|e| no_answer(format!("sending the request failed: {e}")))?;
        let mut bytes = [0u8; CONTROL_REPLY_BYTES];
        stream.read_exact(&mut bytes).map_err(|e| {
            no_answer(match e.kind() {
                ErrorKind::WouldBlock | ErrorKind::TimedOut => {
                    format!("no reply within {} ms", timeout.as_millis())
                }
                ErrorKind::UnexpectedEof => {
                    "the controller closed the connection without a reply (busy with other requests?)"
                        .to_owned()
                }
                _ => format!("reading the reply failed: {e}"),
            })
        })?;
        let reply = ControlReply::from_bytes(&bytes);
        if reply.header.check(PayloadKind::ControlReply).is_err() || reply.request_id != request_id
        {
            return Err(no_answer(
                "the reply is not one of this protocol version, or not to this request".to_owned(),
            ));
        }
        Ok(reply)
    }
}

/// One line describing the delegator's state, for operators.
pub fn describe(r: &ControlReply) -> String {
    let state = match r.state {
        0 => "idle",
        1 => "running",
        2 => "HALTED",
        _ => "unknown",
    };
    let motion = match MotionKind::from_raw(r.phase) {
        Some(p) => format!(
            "{p:?} ({}/{}) {:.0}%",
            (r.step_index + 1).min(r.step_count),
            r.step_count,
            r.progress * 100.0
        ),
        None => "-".to_owned(),
    };
    let mut line = format!(
        "state {state} | task {} | motion {motion} | tasks done {} | monitor {} | tip ref ({:.2}, {:.2}, {:.2}) mm",
        r.task_id,
        r.completed_tasks,
        match r.monitor_alive {
            1 => "alive",
            2 =>
                "NOT VOUCHING (a new monitor publishes: check it, then `controller ack --accept-monitor`)",
            _ => "NOT VOUCHING (no heartbeat, or not armed)",
        },
        r.reference[0],
        r.reference[1],
        r.reference[2],
    );
    if let Some(fault) = r.fault_summary() {
        line.push_str(&format!(" | {fault}"));
    }
    if r.state == 2 {
        line.push_str(&format!(" | {}", r.message()));
    }
    line
}
