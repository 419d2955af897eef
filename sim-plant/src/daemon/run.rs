//! The tick loop of the plant process.
//!
//! - `lockstep`: publish the sample of tick t, wait (on the command event, never spinning) until
//!   the command answering tick t arrives, apply it over one period, publish tick t+1. Fully
//!   deterministic and as fast as the controller answers. While no answer comes, the sample is
//!   repeated every 20 ms (same tick), so a controller that starts later can join; subscribers
//!   ignore a tick they have already seen.
//! - `realtime`: one tick every period of `CLOCK_MONOTONIC` (absolute sleeps). At each tick the
//!   command answering the previous sample is applied if it has arrived; if not, the tick counts
//!   as a late command and the last command is held. A tick that starts more than a period after
//!   its deadline counts as a deadline miss.
//!
//! After start-up the loop allocates nothing and logs nothing per tick: counts are kept in
//! [`RunSummary`] and reported at exit (fault injections, which are rare, are logged).

use std::time::Duration;

use sabir_config::{ClockMode, SabirConfig};
use sabir_protocol::ipc::{self, Admission, SoleSource};
use sabir_protocol::runtime::StopFlag;
use sabir_protocol::time::{monotonic_ns, sleep_until_ns};
use sabir_protocol::{
    FaultReply, FaultStatus, HW_FLAG_DRIVES_TRIPPED, HW_FLAG_LOCKSTEP, HardwareSample,
    MessageHeader, MotorCommand, NO_COMMAND, PayloadKind, PlantTruth,
};
use tracing::{info, warn};

use super::ports::PlantPorts;
use super::{DaemonError, runtime};
use crate::faults::SampleCorruption;
use crate::{DriveCommand, Plant};

/// How long a lockstep wait sleeps before it checks for a stop request.
const LOCKSTEP_POLL: Duration = Duration::from_millis(20);

/// Options of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Which clock drives the ticks.
    pub clock: ClockMode,
    /// Stop after this many ticks (run until stopped if `None`).
    pub max_ticks: Option<u64>,
}

/// What a run did, reported at exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunSummary {
    /// Ticks simulated.
    pub ticks: u64,
    /// Realtime ticks whose command had not arrived in time (the previous one was held); counted
    /// from the first command on.
    pub late_commands: u64,
    /// Realtime ticks that started more than a period after their deadline.
    pub deadline_misses: u64,
    /// Commands refused for a wrong protocol version or kind.
    pub bad_commands: u64,
    /// Commands that arrived for a tick already past.
    pub stale_commands: u64,
    /// Fault requests accepted.
    pub faults_accepted: u64,
    /// Fault requests refused.
    pub faults_refused: u64,
    /// Times the command watchdog switched the amplifiers off.
    pub command_timeouts: u64,
    /// Commands refused because they came from a publisher other than the controller the plant
    /// takes commands from (see [`sabir_protocol::ipc::SoleSource`]).
    pub foreign_commands: u64,
    /// Times a new controller took over the command stream after the old one fell silent past
    /// the command timeout.
    pub command_handovers: u64,
    /// Times the drives' standstill check tripped them off: a motor left its standstill window
    /// while a new controller was settling in.
    pub standstill_trips: u64,
}

/// The drives' standstill check after a change of command writer (a new controller after the
/// old one fell silent; the plant's first controller finds it at rest at home): for the
/// settling time the drives accept only holding.
/// A motor whose shaft travels past the standstill window from where it was when the new writer
/// took over trips the amplifiers off (brakes on) until the next change of writer: a controller
/// that starts by stepping towards a pose it was configured with, rather than holding the one
/// it measured, moves the needle by a few encoder counts at most.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Settling {
    /// Until when (`CLOCK_MONOTONIC`, ns).
    until_ns: u64,
    /// The motor angles at the handover (motor side, rad).
    origin: sabir_robot::kinematics::Joints,
}

struct Loop<'a> {
    /// The controller the commands come from: a new one is accepted only after the old one has
    /// been silent for the command timeout (the amplifiers' watchdog has switched them off).
    command_source: SoleSource,
    last_command_ns: u64,
    command_timeout_ns: u64,
    service: sabir_protocol::service::ServiceNotifier,
    plant: Plant,
    ports: PlantPorts,
    period_ns: u64,
    lockstep: bool,
    summary: RunSummary,
    /// The command answering the current tick, once it has arrived.
    current: Option<MotorCommand>,
    /// What the drives get when no fresh command arrived (realtime only).
    held: DriveCommand,
    applied_tick: u64,
    /// The tick whose sample a corrupt-sample fault last corrupted.
    corrupted_tick: Option<u64>,
    /// The standstill check of a writer settling in, while it runs.
    settling: Option<Settling>,
    /// The standstill check tripped: the drives stay off until the next change of writer.
    tripped: bool,
    settle_ns: u64,
    standstill_rad: f64,
    stop: &'a StopFlag,
}

/// Runs the plant until `stop` is set or `max_ticks` is reached.
pub fn run(
    config: &SabirConfig,
    options: &RunOptions,
    stop: &StopFlag,
) -> Result<RunSummary, DaemonError> {
    let plant = Plant::new(&config.plant, config.clock.period_ns)?;
    let ports = PlantPorts::open(config)?;
    info!(
        prefix = %config.prefix,
        clock = ?options.clock,
        period_us = config.clock.period_ns / 1000,
        "sim-plant ready: publishing {}",
        config.prefix.name(sabir_protocol::Topic::Hardware)
    );
    sabir_protocol::service::apply_realtime_settings();
    let mut service = sabir_protocol::service::ServiceNotifier::from_env();
    service.ready("sim-plant: publishing");
    let mut l = Loop {
        command_source: SoleSource::with_handover(config.plant.command_timeout_ns),
        last_command_ns: monotonic_ns(),
        command_timeout_ns: config.plant.command_timeout_ns,
        service,
        plant,
        ports,
        period_ns: config.clock.period_ns,
        lockstep: options.clock == ClockMode::Lockstep,
        summary: RunSummary::default(),
        current: None,
        held: DriveCommand::OFF,
        applied_tick: NO_COMMAND,
        corrupted_tick: None,
        settling: None,
        tripped: false,
        settle_ns: config.plant.handover_settle_ns,
        standstill_rad: config.plant.standstill_rad,
        stop,
    };
    l.publish()?;
    match options.clock {
        ClockMode::Lockstep => l.run_lockstep(options.max_ticks)?,
        ClockMode::Realtime => l.run_realtime(options.max_ticks)?,
    }
    l.service.stopping();
    l.summary.ticks = l.plant.tick();
    info!(
        ticks = l.summary.ticks,
        late_commands = l.summary.late_commands,
        deadline_misses = l.summary.deadline_misses,
        bad_commands = l.summary.bad_commands,
        stale_commands = l.summary.stale_commands,
        faults_accepted = l.summary.faults_accepted,
        faults_refused = l.summary.faults_refused,
        command_timeouts = l.summary.command_timeouts,
        foreign_commands = l.summary.foreign_commands,
        command_handovers = l.summary.command_handovers,
        standstill_trips = l.summary.standstill_trips,
        "sim-plant stopped"
    );
    Ok(l.summary)
}

impl Loop<'_> {
    /// Whether to stop; feeds the service watchdog while the loop runs.
    fn done(&mut self, max_ticks: Option<u64>) -> bool {
        self.service.feed();
        self.stop.is_set() || max_ticks.is_some_and(|m| self.plant.tick() >= m)
    }

    fn run_lockstep(&mut self, max_ticks: Option<u64>) -> Result<(), DaemonError> {
        while !self.done(max_ticks) {
            self.serve_faults()?;
            self.drain_commands()?;
            let Some(command) = self.current.take() else {
                let woken = ipc::wait_for_events(&self.ports.command_ready, LOCKSTEP_POLL)
                    .map_err(runtime("waiting for a motor command"))?;
                if woken == 0 {
                    // Nothing came for a while: repeat the sample, so that a controller that
                    // subscribed after it was first sent can answer it.
                    self.publish()?;
                }
                continue;
            };
            self.apply(&command)?;
        }
        Ok(())
    }

    fn run_realtime(&mut self, max_ticks: Option<u64>) -> Result<(), DaemonError> {
        let mut deadline = monotonic_ns() + self.period_ns;
        while !self.done(max_ticks) {
            sleep_until_ns(deadline);
            let now = monotonic_ns();
            if now > deadline + self.period_ns {
                let behind = (now - deadline) / self.period_ns;
                self.summary.deadline_misses += behind;
                // Re-anchor rather than run a burst of catch-up ticks.
                deadline += behind * self.period_ns;
            }
            self.serve_faults()?;
            self.drain_commands()?;
            match self.current.take() {
                Some(command) => self.apply(&command)?,
                None => {
                    // Before the first command the amplifiers are simply off; after it, a missing
                    // command is late, and after the command timeout the amplifiers' watchdog
                    // switches them off (a dead controller must not leave the motors driving).
                    if self.applied_tick != NO_COMMAND {
                        self.summary.late_commands += 1;
                    }
                    let silent_ns = now.saturating_sub(self.last_command_ns);
                    if self.held.enable && silent_ns > self.command_timeout_ns {
                        self.held = DriveCommand::OFF;
                        self.summary.command_timeouts += 1;
                        warn!(
                            ms = silent_ns / 1_000_000,
                            "no motor command: amplifiers off until commands resume"
                        );
                    }
                    let held = self.held;
                    self.step_with(&held, self.applied_tick)?;
                }
            }
            deadline += self.period_ns;
        }
        Ok(())
    }

    /// Takes every queued command; keeps the one that answers the current tick.
    fn drain_commands(&mut self) -> Result<(), DaemonError> {
        let tick = self.plant.tick();
        while let Some(sample) = self
            .ports
            .commands
            .receive()
            .map_err(runtime("receiving motor commands"))?
        {
            match self.command_source.admit(sample.origin(), monotonic_ns()) {
                Admission::Writer => {}
                Admission::Handover => {
                    self.summary.command_handovers += 1;
                    warn!("a new controller took over the motor commands");
                    self.settle_in();
                }
                Admission::Foreign => {
                    // Said once: a second writer is an attack or a misconfiguration, and its
                    // commands never reach the drives.
                    if self.summary.foreign_commands == 0 {
                        warn!(
                            "motor commands from a publisher that is not the controller: refused"
                        );
                    }
                    self.summary.foreign_commands += 1;
                    continue;
                }
            }
            let command = *sample;
            if command.header.check(PayloadKind::MotorCommand).is_err() {
                self.summary.bad_commands += 1;
            } else if command.header.tick == tick {
                self.current = Some(command);
            } else if command.header.tick < tick {
                self.summary.stale_commands += 1;
            } else {
                self.summary.bad_commands += 1;
            }
        }
        Ok(())
    }

    /// A new writer's commands start: the standstill check runs for the settling time (only in
    /// real time: a lockstep plant is a simulation that starts with its controller).
    fn settle_in(&mut self) {
        self.tripped = false;
        self.settling = (!self.lockstep && self.settle_ns > 0).then(|| Settling {
            until_ns: monotonic_ns() + self.settle_ns,
            origin: self.plant.motor_angles(),
        });
    }

    /// The standstill check of the settling writer, once per applied command: trips the drives
    /// off if a motor left its window, ends when the settling time is over.
    fn check_standstill(&mut self) {
        let Some(s) = self.settling else { return };
        if monotonic_ns() > s.until_ns {
            self.settling = None;
            return;
        }
        let angles = self.plant.motor_angles();
        if let Some(j) =
            (0..angles.len()).find(|&j| (angles[j] - s.origin[j]).abs() > self.standstill_rad)
        {
            self.tripped = true;
            self.settling = None;
            self.summary.standstill_trips += 1;
            warn!(
                motor = j,
                travel_rad = angles[j] - s.origin[j],
                "a new controller moved a motor while settling in: drives off and brakes on until the next controller takes over"
            );
        }
    }

    fn apply(&mut self, command: &MotorCommand) -> Result<(), DaemonError> {
        self.check_standstill();
        let drive = if self.tripped {
            DriveCommand::OFF
        } else {
            DriveCommand {
                voltage: command.voltage,
                enable: command.enable == 1,
            }
        };
        self.held = drive;
        self.last_command_ns = monotonic_ns();
        self.step_with(&drive, command.header.tick)
    }

    fn step_with(&mut self, drive: &DriveCommand, command_tick: u64) -> Result<(), DaemonError> {
        self.plant.step(drive);
        self.applied_tick = command_tick;
        self.publish()
    }

    fn header(&self, kind: PayloadKind) -> MessageHeader {
        let tick = self.plant.tick();
        let mut h = MessageHeader::new(kind, tick, tick * self.period_ns, monotonic_ns());
        if self.lockstep {
            h.flags |= HW_FLAG_LOCKSTEP;
        }
        if self.tripped {
            h.flags |= HW_FLAG_DRIVES_TRIPPED;
        }
        h
    }

    fn publish(&mut self) -> Result<(), DaemonError> {
        let r = *self.plant.reading();
        let mut sample = HardwareSample {
            header: self.header(PayloadKind::Hardware),
            joint_position: r.joint_position,
            joint_speed: r.joint_speed,
            motor_torque: r.motor_torque,
            applied_command_tick: self.applied_tick,
            late_commands: self.summary.late_commands.min(u32::MAX as u64) as u32,
            deadline_misses: self.summary.deadline_misses.min(u32::MAX as u64) as u32,
        };
        let t = self.plant.truth();
        let (first_kind, first_onset) = t
            .first_fault
            .map_or((0, u64::MAX), |(k, onset)| (k as u32, onset));
        let truth = PlantTruth {
            header: self.header(PayloadKind::Truth),
            joint_angle: t.joint_angle,
            tip_position: t.needle.tip.into(),
            needle_axis: t.needle.axis.into(),
            tissue_force: t.wrench.force.into(),
            tissue_moment: t.wrench.moment.into(),
            inserted_length: t.wrench.inserted,
            punctured: t.punctured,
            active_faults: t.active_faults,
            first_fault_onset_tick: first_onset,
            first_fault_kind: first_kind,
            fault_limited: t.fault_limited,
            contact_force: t.wrench.contact,
        };
        self.ports
            .truth
            .send_copy(truth)
            .map_err(runtime("publishing ground truth"))?;
        // FAULT INJECTION: a corrupt-sample fault changes what goes on the wire, not the plant,
        // once per tick (a lockstep repeat of the same tick goes out clean).
        let corruption = self
            .plant
            .sample_corruption()
            .filter(|_| self.corrupted_tick != Some(self.plant.tick()));
        if corruption.is_some() {
            self.corrupted_tick = Some(self.plant.tick());
        }
        match corruption {
            None => {}
            Some(SampleCorruption::Nan(motor)) => sample.joint_position[motor] = f64::NAN,
            Some(SampleCorruption::TickAhead(n)) => {
                sample.header.tick = sample.header.tick.saturating_add(n)
            }
            Some(SampleCorruption::TickBehind(n)) => {
                sample.header.tick = sample.header.tick.saturating_sub(n)
            }
            Some(SampleCorruption::ForeignVersion) => {
                sample.header.version = sabir_protocol::PROTOCOL_VERSION.wrapping_add(1)
            }
        }
        self.ports
            .hardware
            .send_copy(sample)
            .map_err(runtime("publishing a hardware sample"))?;
        self.ports
            .hardware_ready
            .notify()
            .map_err(runtime("notifying hardware subscribers"))?;
        Ok(())
    }

    fn serve_faults(&mut self) -> Result<(), DaemonError> {
        while let Some(request) = self
            .ports
            .faults
            .receive()
            .map_err(runtime("receiving fault requests"))?
        {
            let req = *request;
            let outcome = match req.header.check(PayloadKind::FaultRequest) {
                Err(_) => Err(FaultStatus::BadHeader),
                Ok(()) => self.plant.inject(&req),
            };
            let (status, onset) = match outcome {
                Ok(onset) => {
                    self.summary.faults_accepted += 1;
                    info!(
                        kind = req.fault_kind,
                        motor = req.motor,
                        onset,
                        "fault scheduled"
                    );
                    (FaultStatus::Accepted, onset)
                }
                Err(status) => {
                    self.summary.faults_refused += 1;
                    warn!(
                        kind = req.fault_kind,
                        motor = req.motor,
                        "fault request refused: {}",
                        status.describe()
                    );
                    (status, u64::MAX)
                }
            };
            let reply = FaultReply {
                header: self.header(PayloadKind::FaultReply),
                request_id: req.request_id,
                onset_tick: onset,
                status: status as u32,
                reserved: 0,
            };
            request
                .send_copy(reply)
                .map_err(runtime("answering a fault request"))?;
        }
        Ok(())
    }
}
