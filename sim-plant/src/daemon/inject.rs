//! The client side of fault injection: send one request to the running plant and wait for its
//! answer.

use std::time::{Duration, Instant};

use sabir_config::SabirConfig;
use sabir_protocol::ipc;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{
    FaultKind, FaultReply, FaultRequest, FaultStatus, MessageHeader, PayloadKind, Topic,
};

use super::{DaemonError, runtime};

/// A fault to request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// What fails.
    pub kind: FaultKind,
    /// Which motor (0-based).
    pub motor: u32,
    /// Kind-specific mode (encoder failure: 0 freeze, 1 zero).
    pub mode: u32,
    /// Kind-specific magnitude.
    pub magnitude: f64,
    /// When it starts ([`sabir_protocol::ONSET_NEXT_TICK`] for the next tick).
    pub onset_tick: u64,
    /// How long it lasts in ticks (0: until cleared).
    pub duration_ticks: u64,
}

/// Sends `spec` to the plant serving `config.prefix` and returns its reply if accepted.
pub fn inject(
    config: &SabirConfig,
    spec: &FaultSpec,
    timeout: Duration,
) -> Result<FaultReply, DaemonError> {
    let node = ipc::create_node_with("sim-plant-inject", &config.ipc)?;
    let service = ipc::open_fault_service(&node, &config.prefix, &config.ipc)?;
    let client = service
        .client_builder()
        .create()
        .map_err(runtime("creating the fault-injection client"))?;
    let request_id = monotonic_ns();
    let request = FaultRequest {
        header: MessageHeader::new(PayloadKind::FaultRequest, 0, 0, monotonic_ns()),
        request_id,
        onset_tick: spec.onset_tick,
        duration_ticks: spec.duration_ticks,
        fault_kind: spec.kind as u32,
        motor: spec.motor,
        mode: spec.mode,
        reserved: 0,
        magnitude: spec.magnitude,
    };
    let pending = client
        .send_copy(request)
        .map_err(runtime("sending the fault request"))?;
    let started = Instant::now();
    loop {
        if let Some(response) = pending
            .receive()
            .map_err(runtime("receiving the fault reply"))?
        {
            let reply = *response;
            if reply.request_id != request_id {
                continue;
            }
            return match FaultStatus::from_raw(reply.status) {
                Some(FaultStatus::Accepted) => Ok(reply),
                Some(status) => Err(DaemonError::FaultRefused(status.describe())),
                None => Err(DaemonError::FaultRefused("unknown status in the reply")),
            };
        }
        if started.elapsed() >= timeout {
            return Err(sabir_daemon_kit::Failure::NoAnswer {
                daemon: "sim-plant",
                at: config.prefix.name(Topic::FaultInjection),
                detail: format!("no reply within {} ms", timeout.as_millis()),
            }
            .into());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
