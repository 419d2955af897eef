//! Operator requests: what each command does to the delegator, who may send it, and the reply
//! that reports the delegator's state. Requests arrive on two paths: the operator socket, where
//! the kernel names the sender and the [`OperatorPolicy`] decides, and the shared-memory control
//! service, which cannot name its sender and therefore only answers status requests.

use sabir_protocol::time::monotonic_ns;
use sabir_protocol::{
    AckDecision, ControlCommand, ControlReply, ControlRequest, FaultInjection, MessageHeader,
    PayloadKind,
};
use tracing::{info, warn};

use super::monitor_link::MonitorLink;
use super::operators::OperatorPolicy;
use super::peer::PeerCredentials;
use super::summary::RunSummary;
use crate::{
    Controller, Decision, DelegatorState, HaltReason, InjectedFault, InsertTask, SweepOnset,
    SweepRequest, Task,
};
use sabir_protocol::MotionKind;

/// Who sent a request, as far as its path can tell.
#[derive(Debug, Clone, Copy)]
pub enum Sender<'a> {
    /// The operator socket: the kernel's credentials of the connected process, judged by the
    /// policy.
    Peer(&'a PeerCredentials, &'a OperatorPolicy),
    /// The shared-memory control service: anyone of the services' user; status only.
    SharedMemory,
}

/// The delegator's side of a request: the state it reads and changes.
pub struct Delegator<'a> {
    /// The controller and its delegator.
    pub controller: &'a mut Controller,
    /// The monitor link (`ack --accept-monitor` resets it).
    pub link: &'a mut MonitorLink,
    /// Counters of this run.
    pub summary: &'a mut RunSummary,
    /// Whether the monitor vouches now.
    pub alive: bool,
}

impl Delegator<'_> {
    /// Carries out `request` if `sender` may send it and answers with the outcome and the
    /// delegator's state. Accepted commands and refusals are logged (they are rare).
    pub fn answer(&mut self, request: &ControlRequest, sender: Sender<'_>) -> ControlReply {
        let command = ControlCommand::from_raw(request.command);
        let outcome = if request.header.check(PayloadKind::ControlRequest).is_err() {
            Err("the request's header has another protocol version or kind".into())
        } else {
            match sender {
                Sender::Peer(peer, policy) => policy.authorize(peer, command),
                Sender::SharedMemory if command == Some(ControlCommand::Status) => Ok(()),
                Sender::SharedMemory => Err(
                    "the shared-memory control service answers status requests only: commands go to the operator socket (security.operator-socket)"
                        .to_owned(),
                ),
            }
            .and_then(|()| self.carry_out(request, command))
        };
        let mut reply = reply_for(
            self.controller,
            request.request_id,
            self.link.reply_code(self.alive),
            self.summary.ticks,
        );
        let (uid, pid) = match sender {
            Sender::Peer(peer, _) => (i64::from(peer.uid), i64::from(peer.pid)),
            Sender::SharedMemory => (-1, -1),
        };
        match outcome {
            Ok(Some(message)) => {
                info!(uid, pid, "{message}");
                if matches!(
                    command,
                    Some(ControlCommand::Insert | ControlCommand::Move | ControlCommand::Home)
                ) {
                    self.summary.tasks_accepted += 1;
                }
                reply.set_message(&message);
            }
            Ok(None) => {}
            Err(reason) => {
                warn!(uid, pid, "operator command refused: {reason}");
                reply.accepted = 0;
                reply.set_message(&reason);
            }
        }
        reply
    }

    /// Does what an authorized request asks: `Ok(Some(summary))` for a command carried out,
    /// `Ok(None)` for a status request, `Err(reason)` for a refusal.
    fn carry_out(
        &mut self,
        request: &ControlRequest,
        command: Option<ControlCommand>,
    ) -> Result<Option<String>, String> {
        let p = request.params;
        let controller = &mut *self.controller;
        match command {
            None => Err(format!("unknown command {}", request.command)),
            Some(ControlCommand::Status) => Ok(None),
            Some(ControlCommand::Insert) => controller
                .submit(&Task::Insert(InsertTask {
                    entry: [p[0], p[1], p[2]],
                    yaw: p[3],
                    pitch: p[4],
                    depth: p[5],
                }))
                .map(|id| Some(format!("insert task {id} accepted")))
                .map_err(|e| e.to_string()),
            Some(ControlCommand::Move) => controller
                .submit(&Task::Move([p[0], p[1], p[2], p[3], p[4]]))
                .map(|id| Some(format!("move task {id} accepted")))
                .map_err(|e| e.to_string()),
            Some(ControlCommand::Home) => controller
                .submit(&Task::Home)
                .map(|id| Some(format!("home task {id} accepted")))
                .map_err(|e| e.to_string()),
            Some(ControlCommand::Acknowledge)
                if request.decision == AckDecision::AcceptMonitor as u32 =>
            {
                self.link.accept().map_err(str::to_owned).map(|()| {
                    controller.replace_monitor();
                    Some(
                        "accepted the monitor publishing now; the old one's alarms count until it vouches 1 s with none of its own"
                            .to_owned(),
                    )
                })
            }
            Some(ControlCommand::Acknowledge) => {
                let decision = match request.decision {
                    x if x == AckDecision::Resume as u32 => Some(Decision::Resume),
                    x if x == AckDecision::Retract as u32 => Some(Decision::Retract),
                    x if x == AckDecision::Abort as u32 => Some(Decision::Abort),
                    _ => None,
                };
                match decision {
                    None => Err(format!("unknown decision {}", request.decision)),
                    Some(d) => controller
                        .acknowledge(d)
                        .map(|()| Some(acknowledged(controller, d)))
                        .map_err(|e| e.to_string()),
                }
            }
            Some(ControlCommand::Stop) => Ok(Some(if controller.operator_stop() {
                "stopped: motion halted by an operator, latched until acknowledged (ack --resume, --retract or --abort)".to_owned()
            } else {
                "already halted: the first halt's reason stands".to_owned()
            })),
            Some(ControlCommand::InjectSweep) => {
                let onset = if p[6] > 0.0 {
                    let Some(kind) = MotionKind::from_raw(p[6] as u32) else {
                        return Err(format!("unknown motion kind {}", p[6]));
                    };
                    SweepOnset::IntoMotion {
                        kind,
                        progress: p[7],
                    }
                } else if p[0] < 0.0 {
                    SweepOnset::AtTick(controller.status_tick() + 1)
                } else {
                    SweepOnset::AtTick(p[0] as u64)
                };
                let request = SweepRequest {
                    onset,
                    duration_ticks: (p[1] > 0.0).then_some(p[1] as u64),
                    overshoot_mm: (p[2] > 0.0).then_some(p[2]),
                    lateral_mm: (p[3] > 0.0).then_some(p[3]),
                    drift: p[4] > 0.0,
                    lateral_angle: p[5],
                };
                controller
                    .request_sweep(request)
                    .map(|placed| Some(format!("FAULT INJECTION: {placed}")))
                    .map_err(|e| e.to_string())
            }
        }
    }
}

/// What an accepted acknowledgement says: the decision and the pose the delegator holds now or
/// moves to (so that the operator sees, before anything moves, what will be held).
fn acknowledged(controller: &Controller, decision: Decision) -> String {
    let status = controller.status();
    let (verb, p) = match (decision, controller.plan_end()) {
        (Decision::Abort, _) | (_, None) => ("holding", status.reference),
        (_, Some(end)) => ("moving to", end),
    };
    format!(
        "acknowledged: {decision:?}; {verb} tip ({:.2}, {:.2}, {:.2}) mm, yaw {:.4}, pitch {:.4} rad",
        p[0], p[1], p[2], p[3], p[4]
    )
}

/// The reply to request `request_id`: the delegator's state now, accepted unless changed.
pub(super) fn reply_for(
    controller: &Controller,
    request_id: u64,
    monitor_alive: u32,
    ticks: u64,
) -> ControlReply {
    let s = controller.status();
    let mut r = ControlReply {
        header: MessageHeader::new(
            PayloadKind::ControlReply,
            controller.status_tick(),
            0,
            monotonic_ns(),
        ),
        request_id,
        task_id: s.task_id,
        halt_alarm_id: 0,
        halt_tick: 0,
        completed_tasks: s.completed_tasks,
        accepted: 1,
        state: s.state.code(),
        phase: s.phase.map_or(0, |p| p as u32),
        step_index: s.step_index as u32,
        step_count: s.step_count as u32,
        halt_reason: 0,
        halt_alarm_kind: 0,
        halt_severity: 0,
        progress: s.progress,
        reference: s.reference,
        monitor_alive,
        message_len: 0,
        message: [0; sabir_protocol::CONTROL_MESSAGE_LEN],
        ticks_seen: ticks,
        fault_injection: FaultInjection::Off as u32,
        fault_motion: 0,
        fault_onset_tick: 0,
    };
    match s.fault {
        InjectedFault::Off => {}
        InjectedFault::Ready => r.fault_injection = FaultInjection::Ready as u32,
        InjectedFault::Scheduled { onset_tick } => {
            r.fault_injection = FaultInjection::Scheduled as u32;
            r.fault_onset_tick = onset_tick;
        }
        InjectedFault::Armed { kind } => {
            r.fault_injection = FaultInjection::Armed as u32;
            r.fault_motion = kind as u32;
        }
    }
    if let DelegatorState::Halted { reason, tick } = s.state {
        r.halt_reason = reason.code();
        r.halt_tick = tick;
        if let HaltReason::Alarm {
            alarm_id,
            kind,
            severity,
            ..
        } = reason
        {
            r.halt_alarm_id = alarm_id;
            r.halt_alarm_kind = kind as u32;
            r.halt_severity = severity as u32;
        }
        r.set_message(&format!("halted at tick {tick}: {reason}"));
    }
    r
}
