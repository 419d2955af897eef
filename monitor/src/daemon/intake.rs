//! The monitor's intake: which samples it takes, and the hardware samples kept until the
//! software sample of the same tick arrives to be joined with them. A sample from a publisher
//! that is not its topic's writer, hardware values that are not finite or absurd, and hardware
//! ticks that go back or jump are refused here (never adopted as the clock); samples of another
//! protocol version or kind are counted as foreign. No allocation after construction.

use iceoryx2::identifiers::UniquePublisherId;
use sabir_protocol::ipc::{self, Admission};
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{HardwareSample, MAX_TICK_STEP, MessageHeader, PayloadKind, PlannedMotion};
use tracing::info;

use super::ports::MonitorPorts;
use super::{DaemonError, runtime};

/// Hardware samples kept while waiting for their software sample. As deep as the subscriber
/// buffer: the loop drains every queued hardware sample before the software ones, so after a
/// stall of N ticks the ring must still hold the first of them (with 64 slots a 10-minute soak
/// under load lost 18 samples this way).
const HW_RING: usize = MAX_TICK_STEP as usize;

/// The writers of the three input topics, the hardware ring and this pass's refusals.
pub(super) struct Intake {
    ring: Vec<Option<HardwareSample>>,
    hardware_source: ipc::SoleSource,
    software_source: ipc::SoleSource,
    plan_source: ipc::SoleSource,
    newest_hardware_tick: Option<u64>,
    /// Samples of another protocol version or kind seen in this pass.
    pub foreign: u64,
    /// Samples refused in this pass before they could be joined.
    pub refused: u64,
}

impl Intake {
    /// An empty intake. The plant is never handed over (a restarted plant starts its clock
    /// again: restart the monitor with it); a restarted controller continues the plant's ticks
    /// and is accepted once the old one has been silent for `stale_input_ns`, by when stale
    /// input has been alarmed and motion halted.
    pub fn new(stale_input_ns: u64) -> Self {
        Self {
            ring: vec![None; HW_RING],
            hardware_source: ipc::SoleSource::strict(),
            software_source: ipc::SoleSource::with_handover(stale_input_ns),
            plan_source: ipc::SoleSource::with_handover(stale_input_ns),
            newest_hardware_tick: None,
            foreign: 0,
            refused: 0,
        }
    }

    /// Starts a pass of the loop: its counts from zero.
    pub fn begin_pass(&mut self) {
        self.foreign = 0;
        self.refused = 0;
    }

    /// Takes every queued hardware sample into the ring.
    pub fn drain_hardware(&mut self, ports: &MonitorPorts) -> Result<(), DaemonError> {
        while let Some(h) = ports
            .hardware
            .receive()
            .map_err(runtime("receiving hardware samples"))?
        {
            if self.hardware_source.admit(h.origin(), monotonic_ns()) != Admission::Writer {
                self.refused += 1;
                continue;
            }
            if h.header.check(PayloadKind::Hardware).is_err() {
                self.foreign += 1;
                continue;
            }
            // Garbage values are refused here, not at the join: the controller does not answer
            // such a sample, so no software sample of its tick ever comes to join.
            let garbage = h
                .joint_position
                .iter()
                .chain(&h.joint_speed)
                .chain(&h.motor_torque)
                .any(|v| !v.is_finite() || v.abs() > crate::scorer::ABSURD);
            if garbage {
                self.refused += 1;
                continue;
            }
            let tick = h.header.tick;
            match self.newest_hardware_tick {
                // A lockstep plant repeats an unanswered sample.
                Some(t) if tick == t => continue,
                Some(t) if tick < t || tick - t > MAX_TICK_STEP => {
                    self.refused += 1;
                    continue;
                }
                _ => self.newest_hardware_tick = Some(tick),
            }
            self.ring[slot(tick)] = Some(*h);
        }
        Ok(())
    }

    /// Takes every queued planned motion; returns the newest valid one, if any came.
    pub fn take_plans(
        &mut self,
        ports: &MonitorPorts,
    ) -> Result<Option<PlannedMotion>, DaemonError> {
        let mut newest = None;
        while let Some(p) = ports.plans.receive().map_err(runtime("receiving plans"))? {
            if self.plan_source.admit(p.origin(), monotonic_ns()) == Admission::Foreign {
                self.refused += 1;
                continue;
            }
            if p.header.check(PayloadKind::Plan).is_ok() {
                newest = Some(*p);
            }
        }
        Ok(newest)
    }

    /// Whether to take a software sample published by `origin` with `header`: from the topic's
    /// writer (or its successor after stale input) and of this protocol.
    pub fn admit_software(&mut self, origin: UniquePublisherId, header: &MessageHeader) -> bool {
        match self.software_source.admit(origin, monotonic_ns()) {
            Admission::Writer => {}
            Admission::Handover => {
                info!("a new controller publishes the software samples (after stale input)")
            }
            Admission::Foreign => {
                self.refused += 1;
                return false;
            }
        }
        if header.check(PayloadKind::Software).is_err() {
            self.foreign += 1;
            return false;
        }
        true
    }

    /// The hardware sample of `tick`, if it came. A software sample can arrive after its
    /// hardware sample was queued but before this pass took it: the queue is drained again then.
    pub fn hardware_of(
        &mut self,
        ports: &MonitorPorts,
        tick: u64,
    ) -> Result<Option<HardwareSample>, DaemonError> {
        if self.ring[slot(tick)].is_none_or(|h| h.header.tick != tick) {
            self.drain_hardware(ports)?;
        }
        Ok(self.ring[slot(tick)].filter(|h| h.header.tick == tick))
    }
}

/// The ring slot of `tick`.
fn slot(tick: u64) -> usize {
    (tick % HW_RING as u64) as usize
}
