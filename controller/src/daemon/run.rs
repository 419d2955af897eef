//! The controller process's loop. It follows the plant's clock: it sleeps on the hardware event
//! (never spinning), steps the controller on every new hardware sample in tick order and
//! publishes the software sample of the same tick (and the planned motion when one starts), and
//! answers the newest sample with a motor command. Operator commands, alarms and heartbeats are
//! handled between ticks. After start-up the loop allocates nothing and logs nothing per tick;
//! halts and accepted tasks, which are rare, are logged.
//!
//! When the process was descheduled and finds several samples queued, it catches up: each one is
//! stepped (the joint observers, estimators and the monitor's software stream stay one step per
//! plant tick), but only the newest gets a command, since the plant has already moved past the
//! others. Those ticks are counted as `superseded`.

use std::collections::VecDeque;
use std::time::Duration;

use sabir_config::SabirConfig;
use sabir_protocol::auth::StreamKey;
use sabir_protocol::ipc::{self, Admission, SoleSource};
use sabir_protocol::runtime::StopFlag;
use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{
    AlarmKind, AlarmState, Heartbeat, MessageHeader, MotorCommand, PayloadKind, Severity,
    SoftwareSample, Topic,
};
use tracing::{info, warn};

use super::monitor_link::MonitorLink;
use super::operator_socket::OperatorSocket;
use super::operators::OperatorPolicy;
use super::ports::ControllerPorts;
use super::requests::{Delegator, Sender};
pub use super::summary::RunSummary;
use super::{DaemonError, runtime};
use crate::proxy::RobotProxy;
use crate::{AlarmInput, Controller, DelegatorState, HardwareInput, TickOutput};

/// How long the loop sleeps on the hardware event before it checks for a stop request.
const WAIT: Duration = Duration::from_millis(10);

/// The most one pass of the loop adds to the time without a heartbeat. A pass waits at most
/// [`WAIT`]; a longer one means this process (or the whole host) was not running, and a
/// heartbeat the monitor could not send while the host stood still is not a dead monitor: the
/// dead-man counts the time the controller was awake to receive one.
const AWAKE_STEP_CAP_NS: u64 = 2 * WAIT.as_nanos() as u64;

/// Hardware samples the controller catches up on after a stall (128 ms at 2 kHz); older ones
/// are dropped and counted as lost. By then the plant's command watchdog has switched the
/// amplifiers off and the monitor has raised a stale-input alarm.
const CATCH_UP_QUEUE: usize = 256;

/// The robot proxy over iceoryx2: hardware samples from the plant (or a robot driver) in, motor
/// commands out.
pub struct IpcProxy<'a> {
    ports: &'a ControllerPorts,
    /// The newest tick taken from the subscriber.
    last_tick: Option<u64>,
    /// New samples taken from the subscriber but not yet stepped, oldest first (allocated once).
    pending: VecDeque<HardwareInput>,
    /// The robot the hardware samples come from, latched at the first sample; never handed
    /// over (a restarted plant is a new robot: restart the controller).
    source: SoleSource,
    /// A foreign sample arrived since the loop last looked: motion must halt.
    foreign_seen: bool,
    /// A sample said the drives tripped themselves off since the loop last looked.
    tripped_seen: bool,
    period_ns: u64,
    summary: RunSummary,
}

impl<'a> IpcProxy<'a> {
    fn new(ports: &'a ControllerPorts, period_ns: u64) -> Self {
        Self {
            ports,
            last_tick: None,
            pending: VecDeque::with_capacity(CATCH_UP_QUEUE),
            source: SoleSource::strict(),
            foreign_seen: false,
            tripped_seen: false,
            period_ns,
            summary: RunSummary::default(),
        }
    }

    /// Moves every queued sample of a new tick into `pending`: the batch [`RobotProxy::read`]
    /// then returns, one by one. Called once per pass of the loop, so a plant that answers at
    /// once (lockstep) cannot keep the loop stepping without serving heartbeats and operators.
    fn take_queued(&mut self) -> Result<(), DaemonError> {
        while let Some(sample) = self
            .ports
            .hardware
            .receive()
            .map_err(runtime("receiving hardware samples"))?
        {
            if self.source.admit(sample.origin(), monotonic_ns()) != Admission::Writer {
                if self.summary.foreign_hardware == 0 {
                    warn!("hardware samples from a publisher that is not the robot: refused");
                }
                self.summary.foreign_hardware += 1;
                self.foreign_seen = true;
                continue;
            }
            let s = *sample;
            let finite = s
                .joint_position
                .iter()
                .chain(&s.joint_speed)
                .chain(&s.motor_torque)
                .all(|v| v.is_finite());
            // Garbage values never reach the joint loops: the tick is not answered (a lockstep
            // plant repeats it; the monitor raises an invalid-sample alarm).
            if s.header.check(PayloadKind::Hardware).is_err() || !finite {
                self.summary.bad_samples += 1;
                continue;
            }
            // Lockstep repeats an unanswered sample: ticks already seen are skipped.
            if self.last_tick.is_some_and(|t| s.header.tick <= t) {
                continue;
            }
            // A jump past MAX_TICK_STEP is a forged or garbage sample: refused, never adopted
            // as the clock (the monitor raises an invalid-sample alarm for it).
            if self
                .last_tick
                .is_some_and(|t| s.header.tick - t > sabir_protocol::MAX_TICK_STEP)
            {
                self.summary.bad_samples += 1;
                continue;
            }
            self.tripped_seen |= s.header.flags & sabir_protocol::HW_FLAG_DRIVES_TRIPPED != 0;
            if let Some(t) = self.last_tick {
                self.summary.lost_samples += s.header.tick - t - 1;
            }
            self.last_tick = Some(s.header.tick);
            if self.pending.len() == CATCH_UP_QUEUE {
                self.pending.pop_front();
                self.summary.lost_samples += 1;
            }
            self.pending.push_back(HardwareInput {
                tick: s.header.tick,
                position: s.joint_position,
                speed: s.joint_speed,
                torque: s.motor_torque,
            });
        }
        Ok(())
    }
}

impl RobotProxy for IpcProxy<'_> {
    type Error = DaemonError;

    fn read(&mut self) -> Result<Option<HardwareInput>, DaemonError> {
        Ok(self.pending.pop_front())
    }

    fn newer_available(&mut self) -> Result<bool, DaemonError> {
        self.take_queued()?;
        Ok(!self.pending.is_empty())
    }

    fn command(&mut self, tick: u64, output: &TickOutput) -> Result<(), DaemonError> {
        let command = MotorCommand {
            header: MessageHeader::new(
                PayloadKind::MotorCommand,
                tick,
                tick * self.period_ns,
                monotonic_ns(),
            ),
            voltage: output.voltage,
            enable: u32::from(output.enable),
            reserved: 0,
        };
        self.ports
            .commands
            .send_copy(command)
            .map_err(runtime("publishing a motor command"))?;
        self.ports
            .command_ready
            .notify()
            .map_err(runtime("notifying the plant"))?;
        Ok(())
    }
}

/// Runs the controller until `stop` is set.
pub fn run(config: &SabirConfig, stop: &StopFlag) -> Result<RunSummary, DaemonError> {
    let mut controller = Controller::new(config)?;
    // Without the key no heartbeat or alarm could be believed: refused before any port opens.
    let mut link = MonitorLink::new(StreamKey::from_config(config.security.key_file.as_deref())?);
    let policy = OperatorPolicy::for_this_process(config.security.operator_group.as_deref())?;
    let ports = ControllerPorts::open(config)?;
    // After the shared-memory roles: a second controller of this prefix has been refused before
    // it touches the first one's socket.
    let mut operators = OperatorSocket::bind(&config.security.operator_socket)?;
    let started_ns = monotonic_ns();
    info!(
        prefix = %config.prefix,
        deadman = config.controller.safety.deadman,
        skip_workspace_check = config.controller.skip_workspace_check,
        sweep_injection = config.controller.sweep_injection,
        operator_group = config.security.operator_group.as_deref().unwrap_or("(none)"),
        "controller ready: answering {} on {}, operator requests on {}",
        config.prefix.name(Topic::Hardware),
        config.prefix.name(Topic::Command),
        operators.path().display()
    );
    if config.controller.skip_workspace_check {
        warn!("FAULT INJECTION: the delegator's workspace check is off");
    }
    if config.controller.sweep_injection {
        warn!("FAULT INJECTION: operators may inject a sweep (`controller inject-sweep`)");
    }
    sabir_protocol::service::apply_realtime_settings();
    let mut service = sabir_protocol::service::ServiceNotifier::from_env();
    service.ready("controller: running");
    let mut proxy = IpcProxy::new(&ports, config.clock.period_ns);
    let timeout_ns = config.controller.safety.heartbeat_timeout_ns;
    // Awake time since the newest heartbeat (None before the first), see AWAKE_STEP_CAP_NS.
    let mut silent_ns: Option<u64> = None;
    let mut last_pass_ns = monotonic_ns();
    let mut monitor_healthy = false;
    let mut halted_before = false;
    // For the one diagnostic line when the monitor stops vouching: its newest heartbeat, when
    // it arrived, and whether it vouched in the pass before.
    let mut newest_heartbeat: Option<(Heartbeat, u64)> = None;
    let mut was_alive = false;
    // The newest tick answered with a motor command, and the drives' command watchdog in ticks
    // (realtime: the plant's ticks are the wall clock; a lockstep plant waits, so no gap opens).
    let mut last_commanded: Option<u64> = None;
    let watchdog_ticks = config.plant.command_timeout_ns / config.clock.period_ns.max(1);
    while !stop.is_set() {
        service.feed();
        let now = monotonic_ns();
        if let Some(s) = silent_ns.as_mut() {
            *s += (now - last_pass_ns).min(AWAKE_STEP_CAP_NS);
        }
        last_pass_ns = now;
        // Dead-man input: a fresh heartbeat from a monitor that vouches for the robot.
        while let Some(hb) = ports
            .heartbeats
            .receive()
            .map_err(runtime("receiving heartbeats"))?
        {
            if hb.header.check(PayloadKind::Heartbeat).is_err() {
                continue;
            }
            let broken_before = link.distrust();
            let believed = link.heartbeat(hb.origin(), &hb, now);
            if broken_before.is_none()
                && let Some(why) = link.distrust()
            {
                // Once per break: the link believes nothing more until an operator accepts.
                warn!(
                    sequence = hb.sequence,
                    "the monitor link broke ({}): not vouching until `controller ack --accept-monitor`",
                    why.describe()
                );
            }
            if believed {
                silent_ns = Some(0);
                newest_heartbeat = Some((*hb, now));
                // Degraded or not armed counts as no monitor at all.
                monitor_healthy = hb.vouches();
            }
        }
        // A broken link (also by an alarm out of sequence) believes nothing: no dead-man input.
        let alive = monitor_healthy
            && silent_ns.is_some_and(|s| s <= timeout_ns)
            && link.distrust().is_none();
        if was_alive && !alive {
            // Once per loss, not per tick: what the dead-man saw, to tell a silent monitor from
            // one that said it cannot vouch, and a stalled host from a stalled monitor.
            let (hb, at) = newest_heartbeat.expect("alive implies a heartbeat");
            warn!(
                awake_silent_ms = silent_ns.unwrap_or(0) / 1_000_000,
                wall_since_ms = (now - at) / 1_000_000,
                sequence = hb.sequence,
                health = hb.health,
                armed = hb.armed,
                sent_ms_ago = now.saturating_sub(hb.header.mono_ns) / 1_000_000,
                "the monitor stopped vouching for the robot"
            );
        }
        was_alive = alive;
        controller.set_monitor_alive(alive);
        serve_operators(
            &ports,
            &mut operators,
            &policy,
            &mut Delegator {
                controller: &mut controller,
                link: &mut link,
                summary: &mut proxy.summary,
                alive,
            },
        )?;
        let mut stepped = false;
        // Every queued sample in tick order (several only after a stall), alarms before each.
        proxy.take_queued()?;
        while let Some(hw) = proxy.read()? {
            stepped = true;
            // Unanswered for longer than the drives' watchdog: the amplifiers went off and the
            // brakes on while the references ran on, and the observers stepped voltages that
            // were never applied. Every sample of the catch-up re-anchors the joint loops at its
            // encoder angles, so the newest, the one commanded, holds where the robot is.
            if let Some(last) = last_commanded
                && hw.tick.saturating_sub(last) > watchdog_ticks
            {
                let newest = proxy.last_tick.unwrap_or(hw.tick);
                let ms = (newest - last) * config.clock.period_ns / 1_000_000;
                controller.halt_for_stall(ms);
                log_halt(&controller, &mut halted_before, &mut proxy.summary);
            }
            let alarm = take_alarm(&ports, started_ns, &mut link, &mut controller)?;
            let out = controller.step(&hw, alarm.as_ref());
            if proxy.newer_available()? {
                proxy.summary.superseded += 1;
            } else {
                proxy.command(hw.tick, &out)?;
                last_commanded = Some(hw.tick);
            }
            let software = SoftwareSample {
                header: MessageHeader::new(
                    PayloadKind::Software,
                    hw.tick,
                    hw.tick * config.clock.period_ns,
                    monotonic_ns(),
                ),
                values: *controller.software(),
            };
            ports
                .software
                .send_copy(software)
                .map_err(runtime("publishing a software sample"))?;
            ports
                .software_ready
                .notify()
                .map_err(runtime("notifying software subscribers"))?;
            if let Some(mut plan) = controller.take_plan() {
                plan.header.mono_ns = monotonic_ns();
                ports
                    .plans
                    .send_copy(plan)
                    .map_err(runtime("publishing a planned motion"))?;
            }
            proxy.summary.ticks += 1;
            log_halt(&controller, &mut halted_before, &mut proxy.summary);
        }
        if std::mem::take(&mut proxy.foreign_seen) {
            controller.halt_for_foreign_hardware();
            log_halt(&controller, &mut halted_before, &mut proxy.summary);
        }
        if std::mem::take(&mut proxy.tripped_seen) {
            controller.halt_for_tripped_drives();
            log_halt(&controller, &mut halted_before, &mut proxy.summary);
        }
        if !stepped {
            // No new sample (a stalled or dead plant): still obey alarms and the dead-man.
            let alarm = take_alarm(&ports, started_ns, &mut link, &mut controller)?;
            controller.supervise(alarm.as_ref());
            log_halt(&controller, &mut halted_before, &mut proxy.summary);
            ipc::wait_for_events(&ports.hardware_ready, WAIT)
                .map_err(runtime("waiting for hardware samples"))?;
        }
    }
    service.stopping();
    let s = proxy.summary;
    info!(
        ticks = s.ticks,
        lost_samples = s.lost_samples,
        superseded = s.superseded,
        bad_samples = s.bad_samples,
        foreign_hardware = s.foreign_hardware,
        monitor_foreign = link.counters.foreign,
        monitor_unauthenticated = link.counters.unauthenticated,
        monitor_out_of_sequence = link.counters.out_of_sequence,
        halts = s.halts,
        tasks_accepted = s.tasks_accepted,
        "controller stopped"
    );
    Ok(s)
}

/// Counts and logs a halt once, when it happens.
fn log_halt(controller: &Controller, halted_before: &mut bool, summary: &mut RunSummary) {
    let halted = matches!(controller.status().state, DelegatorState::Halted { .. });
    if halted && !*halted_before {
        summary.halts += 1;
        if let DelegatorState::Halted { reason, tick } = controller.status().state {
            warn!(tick, "motion halted: {reason}");
        }
    }
    *halted_before = halted;
}

/// The most severe new alarm at the halt severity the accepted monitor published since start
/// (raised, or first seen as an update), if any; every publication (cleared ones too) is noted,
/// so that the delegator knows which alarms are still raised. Alarms from another publisher are
/// refused.
fn take_alarm(
    ports: &ControllerPorts,
    started_ns: u64,
    link: &mut MonitorLink,
    controller: &mut Controller,
) -> Result<Option<AlarmInput>, DaemonError> {
    let mut worst: Option<AlarmInput> = None;
    while let Some(a) = ports
        .alarms
        .receive()
        .map_err(runtime("receiving alarms"))?
    {
        if a.header.check(PayloadKind::Alarm).is_err()
            || !link.alarm(a.origin(), &a, monotonic_ns())
            || a.header.mono_ns < started_ns
        {
            continue;
        }
        let (Some(kind), Some(severity), Some(state)) = (
            AlarmKind::from_raw(a.kind),
            Severity::from_raw(a.severity),
            AlarmState::from_raw(a.state),
        ) else {
            continue;
        };
        // Only an alarm not raised before halts: an update of one a retract was taken past
        // (raised while held) must not stop that retract.
        if !controller.note_alarm(a.alarm_id, severity, state == AlarmState::Cleared) {
            continue;
        }
        if worst.is_none_or(|w| severity > w.severity) {
            worst = Some(AlarmInput {
                alarm_id: a.alarm_id,
                kind,
                severity,
                tick: a.header.tick,
            });
        }
    }
    Ok(worst)
}

/// Answers every pending operator request: those on the operator socket as the policy allows
/// their senders, status requests on the shared-memory control service.
fn serve_operators(
    ports: &ControllerPorts,
    operators: &mut OperatorSocket,
    policy: &OperatorPolicy,
    delegator: &mut Delegator<'_>,
) -> Result<(), DaemonError> {
    operators.serve(
        |peer| policy.is_operator(peer),
        |peer, request| delegator.answer(request, Sender::Peer(peer, policy)),
    );
    while let Some(request) = ports
        .control
        .receive()
        .map_err(runtime("receiving status requests"))?
    {
        let reply = delegator.answer(&request, Sender::SharedMemory);
        request
            .send_copy(reply)
            .map_err(runtime("answering a status request"))?;
    }
    Ok(())
}
