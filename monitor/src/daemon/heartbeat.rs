//! The monitor's heartbeat: every heartbeat period, numbered, signed, and saying whether the
//! monitor is armed (the delegator's dead-man treats "not armed" like a missing heartbeat). A
//! heartbeat that goes out several periods late is logged once with the thread's CPU time in
//! between, which tells a busy loop from one that was not scheduled.

use iceoryx2::port::publisher::Publisher;
use sabir_protocol::auth::{self, StreamKey};
use sabir_protocol::ipc::IpcService;
use sabir_protocol::{Component, Health, Heartbeat, MessageHeader, PayloadKind};
use tracing::warn;

use super::ports::MonitorPorts;
use super::{DaemonError, runtime};

/// Sends the heartbeat on its period.
pub struct Heartbeats<'a> {
    publisher: &'a Publisher<IpcService, Heartbeat, ()>,
    key: &'a StreamKey,
    boot_nonce: u64,
    tick_period_ns: u64,
    every_ns: u64,
    next_ns: u64,
    sequence: u64,
    /// When the previous heartbeat went out: wall and this thread's CPU time, ns.
    previous: Option<(u64, u64)>,
}

impl<'a> Heartbeats<'a> {
    /// Heartbeats every `every_ns` on `ports`, signed with `key`; the first is due at once.
    pub fn new(
        ports: &'a MonitorPorts,
        key: &'a StreamKey,
        boot_nonce: u64,
        tick_period_ns: u64,
        every_ns: u64,
    ) -> Self {
        Self {
            publisher: &ports.heartbeat,
            key,
            boot_nonce,
            tick_period_ns,
            every_ns,
            next_ns: 0,
            sequence: 0,
            previous: None,
        }
    }

    /// Whether a heartbeat is due at `now` (monotonic ns).
    pub fn due(&self, now: u64) -> bool {
        now >= self.next_ns
    }

    /// Sends the next heartbeat at `now` for the newest tick, armed or not. No allocation; logs
    /// only when it is more than five periods late.
    pub fn send(&mut self, now: u64, newest_tick: u64, armed: bool) -> Result<(), DaemonError> {
        self.next_ns = now + self.every_ns;
        self.sequence += 1;
        let cpu = sabir_protocol::time::thread_cpu_ns();
        if let Some((wall0, cpu0)) = self.previous
            && now - wall0 > 5 * self.every_ns
        {
            warn!(
                since_previous_ms = (now - wall0) / 1_000_000,
                cpu_ms = (cpu - cpu0) / 1_000_000,
                sequence = self.sequence,
                "heartbeat late: the monitor's loop did not run for several periods"
            );
        }
        self.previous = Some((now, cpu));
        let mut hb = Heartbeat {
            header: MessageHeader::new(
                PayloadKind::Heartbeat,
                newest_tick,
                newest_tick * self.tick_period_ns,
                now,
            ),
            sequence: self.sequence,
            component: Component::Monitor as u32,
            health: if armed {
                Health::Ok as u32
            } else {
                Health::Degraded as u32
            },
            pid: std::process::id(),
            armed: u32::from(armed),
            boot_nonce: self.boot_nonce,
            mac: [0; auth::MAC_LEN],
        };
        self.key.sign(&mut hb);
        self.publisher
            .send_copy(hb)
            .map_err(runtime("publishing the heartbeat"))?;
        Ok(())
    }
}
