//! The task delegator's side of the controller: tasks submitted and decomposed into steps,
//! steps started as motions, halts, the operator's decisions after one, and supervision
//! (alarms and the dead-man) ahead of every tick.

use sabir_config::SafeAction;
use sabir_protocol::trajectory::LineMotion;
use sabir_protocol::{MessageHeader, MotionKind, PayloadKind, PlannedMotion};

use super::{AlarmInput, Controller};
use crate::delegator::{AckRefusal, Decision, DelegatorState, HaltReason};
use crate::motion::ActiveMotion;
use crate::raised::StillRaised;
use crate::task::{Refusal, Step, Task, plan, retract_from_tissue};

impl Controller {
    /// Submits a task; on acceptance returns its id. Motion starts at the next tick.
    pub fn submit(&mut self, task: &Task) -> Result<u64, Refusal> {
        match self.state {
            DelegatorState::Halted { .. } => return Err(Refusal::Halted),
            DelegatorState::Running => return Err(Refusal::Busy),
            DelegatorState::Idle => {}
        }
        if !self.monitor_alive {
            return Err(Refusal::NoMonitor);
        }
        match self.raised.any() {
            Some(StillRaised::Alarm(id)) => return Err(Refusal::AlarmRaised(id)),
            Some(StillRaised::Overflow) => return Err(Refusal::AlarmsRaised),
            Some(StillRaised::Inherited) => return Err(Refusal::InheritedAlarms),
            None => {}
        }
        let current = self.reference_pose(self.tick);
        // A needle the encoders show in tissue (a task aborted mid-insertion, a restart there)
        // leaves along its own axis first: any other first motion would drag it sideways.
        let depth = self.measured_depth();
        let out = (depth > 0.0)
            .then(|| retract_from_tissue(&current, depth, &self.config.controller.motion));
        let from = out.as_ref().map_or(current, |r| r.end);
        let mut p = plan(
            task,
            &from,
            &self.kinematics,
            &self.config.controller.motion,
            !self.config.controller.skip_workspace_check,
        )?;
        if let Some(r) = out {
            p.steps.insert(0, r.steps[0]);
            p.start = current;
        }
        self.plan = Some(p);
        self.step_index = 0;
        self.task_id = self.next_task_id;
        self.next_task_id += 1;
        self.state = DelegatorState::Running;
        self.pending_start = true;
        Ok(self.task_id)
    }

    /// An operator's decision after a halt.
    pub fn acknowledge(&mut self, decision: Decision) -> Result<(), AckRefusal> {
        let DelegatorState::Halted { reason, .. } = self.state else {
            return Err(AckRefusal::NotHalted);
        };
        if reason == HaltReason::Restarted {
            return self.acknowledge_start(decision);
        }
        if reason == HaltReason::DrivesTripped && decision != Decision::Abort {
            return Err(AckRefusal::DrivesOff);
        }
        // Motion again only once the cause is gone: the monitor has cleared every alarm that
        // halts (abort, which moves nothing, is always allowed). The retract is the way out of
        // the held state: alarms first raised while held do not block it.
        let blocking = match decision {
            Decision::Abort => None,
            Decision::Resume => self.raised.any(),
            Decision::Retract => self.raised.any_blocking_retract(),
        };
        still_raised(blocking)?;
        match decision {
            Decision::Abort => {
                self.drop_task();
                Ok(())
            }
            Decision::Resume => {
                if !self.monitor_alive {
                    return Err(AckRefusal::NoMonitor);
                }
                let Some(plan) = &self.plan else {
                    return Err(AckRefusal::NothingToDo);
                };
                if self.step_index >= plan.steps.len() {
                    return Err(AckRefusal::NothingToDo);
                }
                self.state = DelegatorState::Running;
                self.pending_start = true;
                Ok(())
            }
            Decision::Retract => {
                if !self.monitor_alive {
                    return Err(AckRefusal::NoMonitor);
                }
                let Some(ready) = self.plan.as_ref().and_then(|p| p.ready) else {
                    return Err(AckRefusal::NothingToDo);
                };
                let mut retract = self.plan.clone().expect("checked above");
                retract.steps = vec![Step {
                    kind: MotionKind::Retract,
                    end: ready,
                    speed: self.config.controller.motion.retract_speed,
                    min_duration: 0.0,
                }];
                self.plan = Some(retract);
                self.step_index = 0;
                self.state = DelegatorState::Running;
                self.pending_start = true;
                Ok(())
            }
        }
    }

    /// An operator's decision on the start-up halt: there is no task to resume; abort holds the
    /// measured pose and takes tasks; retract pulls a needle the encoders show in tissue out
    /// along its axis (to the approach gap before the surface) and then holds there.
    fn acknowledge_start(&mut self, decision: Decision) -> Result<(), AckRefusal> {
        if self.start_pose().is_none() {
            return Err(AckRefusal::PoseUnknown);
        }
        match decision {
            Decision::Resume => Err(AckRefusal::NothingToDo),
            Decision::Abort => {
                self.drop_task();
                Ok(())
            }
            Decision::Retract => {
                if !self.monitor_alive {
                    return Err(AckRefusal::NoMonitor);
                }
                still_raised(self.raised.any())?;
                let depth = self.measured_depth();
                if depth <= 0.0 {
                    return Err(AckRefusal::NotInTissue);
                }
                let current = self.reference_pose(self.tick);
                self.plan = Some(retract_from_tissue(
                    &current,
                    depth,
                    &self.config.controller.motion,
                ));
                self.step_index = 0;
                self.state = DelegatorState::Running;
                self.pending_start = true;
                Ok(())
            }
        }
    }

    /// Drops the task and any motion: idle, holding the pose held now.
    fn drop_task(&mut self) {
        self.plan = None;
        self.motion = None;
        self.state = DelegatorState::Idle;
        self.clear_injected_faults();
    }

    /// An operator's stop: halts motion at once, latched like an alarm halt (also when idle, so
    /// no task starts until acknowledged). Returns false if already halted (the first halt's
    /// reason stands).
    pub fn operator_stop(&mut self) -> bool {
        if let DelegatorState::Halted { .. } = self.state {
            return false;
        }
        self.halt(HaltReason::Operator, self.tick);
        true
    }

    pub(super) fn halt(&mut self, reason: HaltReason, tick: u64) {
        if let DelegatorState::Halted { .. } = self.state {
            return;
        }
        // Hold where the robot is, not where the reference was going: after a stall, a
        // watchdog stop or a frozen encoder the two part, and holding the reference would move
        // the needle to it.
        let measured = self
            .estimated_joints()
            .and_then(|q| self.kinematics.forward(&q).ok().map(|n| (q, n.pose())));
        match measured {
            Some((q, pose)) => {
                self.hold_pose = pose;
                self.outer.hold_at(q, tick);
            }
            None => {
                self.hold_pose = self.reference_pose(tick);
                self.outer.freeze(tick);
            }
        }
        self.motion = None;
        self.state = DelegatorState::Halted { reason, tick };
        self.retract_started = false;
        self.pending_start = false;
        self.clear_injected_faults();
    }

    fn start_step(&mut self, tick: u64) {
        let Some(plan) = &self.plan else { return };
        let Some(step) = plan.steps.get(self.step_index).copied() else {
            return;
        };
        let start = self.reference_pose(tick);
        let m = &self.config.controller.motion;
        let line = LineMotion::new(start, step.end, step.speed, m.max_accel, m.angular_speed);
        self.motion = Some(ActiveMotion {
            kind: step.kind,
            line,
            start_tick: tick,
            min_duration: step.min_duration,
        });
        self.pending_plan = Some(PlannedMotion {
            header: MessageHeader::new(
                PayloadKind::Plan,
                tick,
                tick * self.config.clock.period_ns,
                0,
            ),
            task_id: self.task_id,
            motion_index: self.step_index as u32,
            motion_kind: step.kind as u32,
            start_tick: tick,
            start_pose: start,
            end_pose: step.end,
            max_speed: step.speed,
            max_accel: m.max_accel,
            max_angular_speed: m.angular_speed,
            duration_s: line.duration().max(step.min_duration),
        });
        self.place_armed_sweep(tick);
    }

    pub(super) fn advance_delegator(&mut self, tick: u64) {
        match self.state {
            DelegatorState::Running => {
                if self.pending_start {
                    self.pending_start = false;
                    self.start_step(tick);
                    return;
                }
                let Some(m) = self.motion else { return };
                if !m.finished(tick, self.period_s) {
                    return;
                }
                self.hold_pose = m.line.end;
                self.motion = None;
                self.step_index += 1;
                let remaining = self
                    .plan
                    .as_ref()
                    .is_some_and(|p| self.step_index < p.steps.len());
                if remaining {
                    self.start_step(tick);
                } else {
                    self.state = DelegatorState::Idle;
                    self.completed_tasks += 1;
                    self.clear_injected_faults();
                }
            }
            DelegatorState::Halted {
                tick: halted_at, ..
            } => {
                let safety = &self.config.controller.safety;
                if safety.safe_action == SafeAction::HoldThenRetract && !self.retract_started {
                    let held_s = (tick - halted_at) as f64 * self.period_s;
                    if let Some(ready) = self.plan.as_ref().and_then(|p| p.ready)
                        && held_s >= safety.retract_after_s
                    {
                        self.retract_started = true;
                        let start = self.hold_pose;
                        let m = &self.config.controller.motion;
                        self.motion = Some(ActiveMotion {
                            kind: MotionKind::Retract,
                            line: LineMotion::new(
                                start,
                                ready,
                                m.retract_speed,
                                m.max_accel,
                                m.angular_speed,
                            ),
                            start_tick: tick,
                            min_duration: 0.0,
                        });
                    }
                }
                if let Some(m) = self.motion
                    && m.finished(tick, self.period_s)
                {
                    self.hold_pose = m.line.end;
                    self.motion = None;
                    self.outer.freeze(tick);
                }
            }
            DelegatorState::Idle => {}
        }
    }

    /// Supervision alone: halts on an alarm at or above the configured severity, and on a missing
    /// heartbeat while a task runs. [`Controller::step`] calls it first; the process also calls it
    /// when no hardware sample arrives (a dead plant), so the delegator still halts and says why.
    pub fn supervise(&mut self, alarm: Option<&AlarmInput>) {
        let tick = self.tick;
        if let Some(a) = alarm
            && a.severity >= self.config.controller.safety.halt_severity
        {
            // Raised until the monitor clears it (see `note_alarm`); the daemon has noted it
            // already, a direct caller of `step` has not.
            self.raised.raised(a.alarm_id, self.is_halted());
            self.halt(
                HaltReason::Alarm {
                    alarm_id: a.alarm_id,
                    kind: a.kind,
                    severity: a.severity,
                    alarm_tick: a.tick,
                },
                tick,
            );
        }
        if !self.monitor_alive && self.state == DelegatorState::Running {
            self.halt(HaltReason::DeadMan, tick);
        }
    }
}

/// The refusal for alarms still raised (`raised` as [`crate::raised::RaisedAlarms::any`] says:
/// one named, more than it remembers, or a replaced monitor's), if any.
fn still_raised(raised: Option<StillRaised>) -> Result<(), AckRefusal> {
    match raised {
        Some(StillRaised::Alarm(id)) => Err(AckRefusal::AlarmRaised(id)),
        Some(StillRaised::Overflow) => Err(AckRefusal::AlarmsRaised),
        Some(StillRaised::Inherited) => Err(AckRefusal::InheritedAlarms),
        None => Ok(()),
    }
}
