//! The monitor's alarm stream: each alarm event as its payload, numbered, signed with the
//! stream key and published, and the alarm event notified, so the delegator wakes at once.

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use sabir_protocol::auth::{self, StreamKey};
use sabir_protocol::ipc::IpcService;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{ALARM_CONTRIBUTORS, Alarm, MessageHeader, PayloadKind};

use super::ports::MonitorPorts;
use super::summary::RunSummary;
use super::{DaemonError, runtime};
use crate::scorer::AlarmEvent;

/// Publishes alarm events: consecutive sequence numbers from 1, this boot's nonce, an HMAC.
pub struct AlarmStream<'a> {
    publisher: &'a Publisher<IpcService, Alarm, ()>,
    notifier: &'a Notifier<IpcService>,
    key: &'a StreamKey,
    boot_nonce: u64,
    period_ns: u64,
    sequence: u64,
}

impl<'a> AlarmStream<'a> {
    /// The stream on `ports`' alarm publisher and event, signed with `key`.
    pub fn new(
        ports: &'a MonitorPorts,
        key: &'a StreamKey,
        boot_nonce: u64,
        period_ns: u64,
    ) -> Self {
        Self {
            publisher: &ports.alarms,
            notifier: &ports.alarm_ready,
            key,
            boot_nonce,
            period_ns,
            sequence: 0,
        }
    }

    /// Publishes `e` and wakes the alarm's subscribers; counts it in `summary`. No allocation.
    pub fn publish(&mut self, e: &AlarmEvent, summary: &mut RunSummary) -> Result<(), DaemonError> {
        self.sequence += 1;
        let mut alarm = alarm_payload(e, self.period_ns);
        alarm.sequence = self.sequence;
        alarm.boot_nonce = self.boot_nonce;
        self.key.sign(&mut alarm);
        self.publisher
            .send_copy(alarm)
            .map_err(runtime("publishing an alarm"))?;
        self.notifier
            .notify()
            .map_err(runtime("notifying alarm subscribers"))?;
        summary.alarms += 1;
        Ok(())
    }
}

/// The payload of an alarm event, unsigned (`sequence`, `boot_nonce` and `mac` are the
/// publisher's to set).
pub fn alarm_payload(e: &AlarmEvent, period_ns: u64) -> Alarm {
    let mut idx = [0u16; ALARM_CONTRIBUTORS];
    let mut nll = [0.0; ALARM_CONTRIBUTORS];
    for k in 0..e.contributor_count {
        idx[k] = e.contributors[k].0;
        nll[k] = e.contributors[k].1;
    }
    Alarm {
        header: MessageHeader::new(
            PayloadKind::Alarm,
            e.tick,
            e.tick * period_ns,
            monotonic_ns(),
        ),
        alarm_id: e.alarm_id,
        onset_tick: e.onset_tick,
        kind: e.kind as u32,
        severity: e.severity as u32,
        state: e.state as u32,
        horizon_ticks: e.horizon_ticks,
        score: e.score,
        threshold: e.threshold,
        lead_time_s: e.lead_time_s,
        contributor_index: idx,
        contributor_count: e.contributor_count as u32,
        predicted_deviation_mm: e.predicted_deviation_mm as f32,
        contributor_nll: nll,
        cause: e.cause as u32,
        reserved: 0,
        sequence: 0,
        boot_nonce: 0,
        mac: [0; auth::MAC_LEN],
    }
}
