//! The operator side of the delegator's control service: one request, one reply.

use std::time::{Duration, Instant};

use sabir_config::SabirConfig;
use sabir_protocol::ipc;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{
    ControlCommand, ControlReply, ControlRequest, MessageHeader, MotionKind, PayloadKind, Topic,
};

use super::{DaemonError, runtime};

/// A connection to the delegator of one prefix.
pub struct ControlClient {
    _node: sabir_protocol::ipc::IpcNode,
    client: iceoryx2::port::client::Client<ipc::IpcService, ControlRequest, (), ControlReply, ()>,
    service_name: String,
}

impl ControlClient {
    /// Connects to the control service of `config.prefix`.
    pub fn connect(config: &SabirConfig) -> Result<Self, DaemonError> {
        let node = ipc::create_node("controller-client")?;
        let service = ipc::open_control_service(&node, &config.prefix, &config.ipc)?;
        let client = service
            .client_builder()
            .create()
            .map_err(runtime("creating the control client"))?;
        Ok(Self {
            _node: node,
            client,
            service_name: config.prefix.name(Topic::Control),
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
        let pending = self
            .client
            .send_copy(ControlRequest {
                header: MessageHeader::new(PayloadKind::ControlRequest, 0, 0, monotonic_ns()),
                request_id,
                command: command as u32,
                decision,
                params,
            })
            .map_err(runtime("sending the command"))?;
        let started = Instant::now();
        loop {
            if let Some(r) = pending.receive().map_err(runtime("receiving the reply"))? {
                if r.request_id == request_id {
                    return Ok(*r);
                }
                continue;
            }
            if started.elapsed() >= timeout {
                return Err(DaemonError::NoAnswer {
                    service: self.service_name.clone(),
                    timeout_ms: timeout.as_millis() as u64,
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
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
    if r.state == 2 {
        line.push_str(&format!(" | {}", r.message()));
    }
    line
}
