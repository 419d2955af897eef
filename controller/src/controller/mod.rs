//! The controller as one plain struct, ticked at 2 kHz: task delegator, motion layer, joint
//! loops, estimators, and the software state it publishes. No IPC here; the robot proxy feeds it
//! hardware readings and takes its voltages.

use sabir_config::{SabirConfig, TissueBlock};
use sabir_protocol::schema::{self, intermediate as im};
use sabir_protocol::{MotionKind, PlannedMotion, SOFTWARE_SAMPLE_LEN, Severity};
use sabir_robot::drive::DriveModel;
use sabir_robot::kinematics::{JOINTS, Joints, Kinematics, Pose, axis_of};

use crate::delegator::{DelegatorState, HaltReason};
use crate::estimation::{ForceDepth, ForceEstimator, geometric_depth};
use crate::joint_loop::{JointLoop, JointLoopDesign};
use crate::motion::{ActiveMotion, OuterLoop};
use crate::raised::RaisedAlarms;
use crate::sweep::{SweepFault, SweepOnset, SweepRequest, SweepRequestError, SweepScheduled};
use crate::task::TaskPlan;

mod delegation;
mod holding;
mod io;

pub use io::{AlarmInput, ControllerError, HardwareInput, InjectedFault, Status, TickOutput};

/// The controller.
#[derive(Debug, Clone)]
pub struct Controller {
    config: SabirConfig,
    kinematics: Kinematics,
    tissue: TissueBlock,
    home: Joints,
    gear_ratio: f64,
    period_s: f64,
    loops: Vec<JointLoop>,
    outer: OuterLoop,
    estimator: ForceEstimator,
    force_depth: ForceDepth,
    state: DelegatorState,
    plan: Option<TaskPlan>,
    step_index: usize,
    motion: Option<ActiveMotion>,
    hold_pose: Pose,
    task_id: u64,
    next_task_id: u64,
    completed_tasks: u64,
    monitor_alive: bool,
    raised: RaisedAlarms,
    retract_started: bool,
    sweep: Option<SweepFault>,
    armed_sweep: Option<SweepRequest>,
    pending_plan: Option<PlannedMotion>,
    software: [f64; SOFTWARE_SAMPLE_LEN],
    tick: u64,
    pending_start: bool,
    /// Whether the joint loops and the outer loop hold what the robot measured (set by the
    /// first hardware sample of a controller built with [`Controller::new`]).
    joints_anchored: bool,
    /// The pose held since start, once the encoders gave one: an acknowledgement of the
    /// start-up halt needs it.
    start_pose: Option<Pose>,
    /// The inserted length the encoders show now (the geometric depth in the outer block), mm.
    measured_depth: f64,
    /// The encoder angles of the newest hardware sample: what a halt holds.
    last_position: Option<Joints>,
}

fn pose6(p: &Pose) -> [f64; 6] {
    let d = axis_of(p[3], p[4]);
    [p[0], p[1], p[2], d.x, d.y, d.z]
}

impl Controller {
    /// The controller of a robot whose state it does not know: what a process that (re)starts
    /// beside a robot builds. It starts halted ([`HaltReason::Restarted`]); its first hardware
    /// sample sets the joint loops at rest at the measured angles and the held pose to the
    /// measured one, so it commands no motion; nothing moves until an operator acknowledges
    /// (abort: hold and take tasks; retract: pull a needle in tissue out along its axis). The
    /// joint loops come from the plant's drive model and the configured poles.
    pub fn new(config: &SabirConfig) -> Result<Self, ControllerError> {
        let mut c = Self::at_home(config)?;
        c.state = DelegatorState::Halted {
            reason: HaltReason::Restarted,
            tick: 0,
        };
        c.joints_anchored = false;
        c.start_pose = None;
        Ok(c)
    }

    /// A controller at rest at home and idle, for a robot known to be at rest at home: the
    /// closed-loop simulation, whose plant it builds in the same process at home. A process
    /// beside a robot uses [`Controller::new`], which holds what it measures instead.
    pub fn at_home(config: &SabirConfig) -> Result<Self, ControllerError> {
        let plant = &config.plant;
        let period_s = config.clock.period_ns as f64 * 1e-9;
        let design = JointLoopDesign::new(
            &DriveModel::new(&plant.drive),
            period_s,
            &config.controller.poles,
        )?;
        let kinematics = Kinematics::new(&plant.geometry);
        let hold_pose = kinematics.home_pose()?;
        let home = plant.geometry.home;
        Ok(Self {
            loops: (0..JOINTS)
                .map(|_| JointLoop::new(design.clone()))
                .collect(),
            outer: OuterLoop::new(
                home,
                config.controller.outer_period_ticks,
                config.controller.outer_gain,
            ),
            estimator: ForceEstimator::new(&plant.drive, &config.controller.estimation, period_s),
            force_depth: ForceDepth::new(&config.controller.estimation),
            tissue: plant.tissue.outer.clone(),
            kinematics,
            home,
            gear_ratio: plant.drive.gear_ratio,
            period_s,
            state: DelegatorState::Idle,
            plan: None,
            step_index: 0,
            motion: None,
            hold_pose,
            task_id: 0,
            next_task_id: 1,
            completed_tasks: 0,
            monitor_alive: !config.controller.safety.deadman,
            raised: RaisedAlarms::default(),
            retract_started: false,
            sweep: None,
            armed_sweep: None,
            pending_plan: None,
            software: [0.0; SOFTWARE_SAMPLE_LEN],
            tick: 0,
            pending_start: false,
            joints_anchored: true,
            start_pose: Some(hold_pose),
            measured_depth: 0.0,
            last_position: None,
            config: config.clone(),
        })
    }

    /// The newest tick it has processed.
    pub fn status_tick(&self) -> u64 {
        self.tick
    }

    /// The gap before the tissue surface at which an insert task's approach stops, mm.
    pub fn approach_gap(&self) -> f64 {
        self.config.controller.motion.approach_gap
    }

    /// The basic motion in progress and the tick its reference ends, if one is.
    pub fn motion_end(&self) -> Option<(MotionKind, u64)> {
        self.motion.as_ref().map(|m| {
            let duration = m.line.duration().max(m.min_duration);
            (
                m.kind,
                m.start_tick + (duration / self.period_s).round() as u64,
            )
        })
    }

    /// The kinematics it uses.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// The software state of the last tick, in schema order.
    pub fn software(&self) -> &[f64; SOFTWARE_SAMPLE_LEN] {
        &self.software
    }

    /// The planned motion that started at the last tick, if any (taken once).
    pub fn take_plan(&mut self) -> Option<PlannedMotion> {
        self.pending_plan.take()
    }

    /// Tells the controller whether the monitor's heartbeat is fresh (the dead-man input). A
    /// replaced monitor's alarms count as cleared once the new one has vouched for
    /// [`crate::raised::INHERITED_CLEAR_S`] with no raised alarm of its own.
    pub fn set_monitor_alive(&mut self, alive: bool) {
        self.monitor_alive = alive || !self.config.controller.safety.deadman;
        let clear_after = (crate::raised::INHERITED_CLEAR_S / self.period_s).round() as u64;
        self.raised.note_vouching(alive, self.tick, clear_after);
    }

    /// Notes an alarm publication of the monitor (raised, updated or cleared). Alarms at or
    /// above the halt severity block resume, retract and new tasks until cleared (one first
    /// raised while motion was halted does not block the retract: see [`crate::raised`]).
    /// Returns whether it is a raised alarm at the halt severity not noted before: only such a
    /// one halts (an update of a raised alarm does not halt a retract taken past it). No
    /// allocation.
    pub fn note_alarm(&mut self, alarm_id: u64, severity: Severity, cleared: bool) -> bool {
        if cleared {
            self.raised.cleared(alarm_id);
            false
        } else if severity >= self.config.controller.safety.halt_severity {
            self.raised.raised(alarm_id, self.is_halted())
        } else {
            false
        }
    }

    /// Whether motion is halted (latched until an operator acknowledges).
    fn is_halted(&self) -> bool {
        matches!(self.state, DelegatorState::Halted { .. })
    }

    /// An operator accepted a new monitor: the alarms the one it replaces raised still count
    /// until the new one has vouched for [`crate::raised::INHERITED_CLEAR_S`] with no raised
    /// alarm of its own (it raises again what still holds).
    pub fn replace_monitor(&mut self) {
        self.raised.inherit();
    }

    /// FAULT INJECTION: schedules a sweep perturbation of the reference (it replaces any sweep
    /// scheduled or armed before). For a simulation that builds the controller in its own
    /// process; operators' requests go through [`Controller::request_sweep`], which the rig's
    /// configuration gates.
    pub fn inject_sweep(&mut self, fault: SweepFault) {
        self.sweep = Some(fault);
        self.armed_sweep = None;
    }

    /// FAULT INJECTION: places an operator's sweep request: at its tick, or armed until the next
    /// basic motion of its kind starts. It replaces any sweep scheduled or armed before, and a
    /// task's end or halt clears it. Refused unless the rig's configuration allows fault
    /// injection, past the size bounds, and at a tick while no task runs (it would move an idle
    /// robot).
    pub fn request_sweep(
        &mut self,
        request: SweepRequest,
    ) -> Result<SweepScheduled, SweepRequestError> {
        if !self.config.controller.sweep_injection {
            return Err(SweepRequestError::Disabled);
        }
        match request.onset {
            SweepOnset::AtTick(tick) => {
                if self.state != DelegatorState::Running {
                    return Err(SweepRequestError::NoTask);
                }
                let fault = request.place(tick, self.motion_end(), self.approach_gap())?;
                self.inject_sweep(fault);
                Ok(SweepScheduled::At(fault))
            }
            SweepOnset::IntoMotion { kind, progress } => {
                request.validate()?;
                self.sweep = None;
                self.armed_sweep = Some(request);
                Ok(SweepScheduled::Armed { kind, progress })
            }
        }
    }

    /// Drops any sweep scheduled or armed: a task's end or halt clears injected faults.
    pub(super) fn clear_injected_faults(&mut self) {
        self.sweep = None;
        self.armed_sweep = None;
    }

    /// Fault injection as operators see it: allowed or not, and the sweep pending.
    pub fn injected_fault(&self) -> InjectedFault {
        if let Some(s) = &self.sweep {
            InjectedFault::Scheduled {
                onset_tick: s.onset_tick,
            }
        } else if let Some(SweepRequest {
            onset: SweepOnset::IntoMotion { kind, .. },
            ..
        }) = self.armed_sweep
        {
            InjectedFault::Armed { kind }
        } else if self.config.controller.sweep_injection {
            InjectedFault::Ready
        } else {
            InjectedFault::Off
        }
    }

    /// Places an armed sweep if the motion that just started at `tick` is the one it waits for.
    pub(super) fn place_armed_sweep(&mut self, tick: u64) {
        let Some(request) = self.armed_sweep else {
            return;
        };
        let SweepOnset::IntoMotion { kind, progress } = request.onset else {
            return;
        };
        let Some(motion) = self.motion_end().filter(|&(k, _)| k == kind) else {
            return;
        };
        let onset = tick + (progress * motion.1.saturating_sub(tick) as f64).round() as u64;
        // Validated when armed, and the motion is of its kind: placing cannot fail.
        if let Ok(fault) = request.place(onset, Some(motion), self.approach_gap()) {
            self.sweep = Some(fault);
        }
        self.armed_sweep = None;
    }

    /// A snapshot for operators.
    pub fn status(&self) -> Status {
        Status {
            state: self.state,
            task_id: self.task_id,
            phase: self.motion.map(|m| m.kind),
            step_index: self.step_index,
            step_count: self.plan.as_ref().map_or(0, |p| p.steps.len()),
            progress: self.motion.map_or(0.0, |m| {
                m.line.progress(m.elapsed(self.tick, self.period_s))
            }),
            completed_tasks: self.completed_tasks,
            reference: self.reference_pose(self.tick),
            fault: self.injected_fault(),
        }
    }

    /// The reference pose at `tick` (the active motion's, or the held pose), without faults.
    pub fn reference_pose(&self, tick: u64) -> Pose {
        match &self.motion {
            Some(m) => m.line.pose_at(m.elapsed(tick, self.period_s)),
            None => self.hold_pose,
        }
    }

    /// The reference the motion layer follows: the planned one, perturbed while a sweep fault
    /// is active.
    fn commanded_pose(&self, tick: u64) -> Pose {
        let mut p = self.reference_pose(tick);
        if let Some(s) = &self.sweep {
            let shape = s.shape(tick);
            if shape > 0.0 {
                let d = axis_of(p[3], p[4]);
                // Sideways: the horizontal normal to the axis, turned about the axis.
                let h = nalgebra::Vector3::new(-p[3].sin(), p[3].cos(), 0.0);
                let v = d.cross(&h);
                let side = h * s.lateral_angle.cos() + v * s.lateral_angle.sin();
                for i in 0..3 {
                    p[i] += shape * (s.overshoot_mm * d[i] + s.lateral_mm * side[i]);
                }
            }
        }
        p
    }

    /// One 2 kHz tick: supervision (alarms, dead-man), the delegator, the motion layer, the joint
    /// loops and the estimators. Returns the voltages for the next period. No allocation.
    pub fn step(&mut self, hw: &HardwareInput, alarm: Option<&AlarmInput>) -> TickOutput {
        let tick = hw.tick;
        self.tick = tick;
        if !self.joints_anchored || self.start_pose.is_none() {
            self.anchor(hw);
        }
        self.last_position = Some(hw.position);
        // Supervision first, so a halt acts on this very tick's command.
        self.supervise(alarm);
        self.advance_delegator(tick);

        // Measurement.
        let measured = self.kinematics.forward(&hw.position).ok();
        let moving = self.motion.is_some();
        if self.outer.due(tick) && (moving || !self.is_halted()) {
            let period = self.outer.period_ticks();
            let now = self.commanded_pose(tick);
            let ahead = self.commanded_pose(tick + period);
            self.outer.update(
                tick,
                &self.kinematics,
                &hw.position,
                measured.as_ref(),
                &now,
                &ahead,
            );
        }
        let (q_ref, rate) = self.outer.reference(tick);

        // Joint loops.
        let n = self.gear_ratio;
        let mut voltage = [0.0; JOINTS];
        let mut saturated = 0;
        let mut outputs = [Default::default(); JOINTS];
        for j in 0..JOINTS {
            let y = n * (hw.position[j] - self.home[j]);
            let r = n * (q_ref[j] - self.home[j]);
            let r_dot = n * rate[j] / self.period_s;
            let out = self.loops[j].update(y, r, r_dot);
            voltage[j] = out.voltage;
            saturated += usize::from(out.saturated);
            outputs[j] = out;
        }

        // Estimation.
        let (wrench, depth_force, depth_geometry) = match &measured {
            Some(needle) => {
                let w = self.estimator.update(
                    &hw.speed,
                    &hw.torque,
                    &self.outer.state.jacobian,
                    needle,
                );
                let df = self.force_depth.update(&w, needle);
                let dg = geometric_depth(
                    &self.tissue,
                    needle,
                    self.config.plant.geometry.needle_length,
                );
                (w, df, dg)
            }
            None => (Default::default(), 0.0, 0.0),
        };
        self.measured_depth = depth_geometry;

        // Software state, in schema order.
        let sw = &mut self.software;
        let (target, start, end, insertion, insert_distance, action) = match &self.plan {
            Some(p) => (
                p.target,
                p.start,
                p.end,
                p.insertion,
                p.insert_distance,
                p.task.action_code(),
            ),
            None => (
                self.hold_pose,
                self.hold_pose,
                self.hold_pose,
                self.hold_pose,
                0.0,
                0,
            ),
        };
        sw[schema::SW_REFERENCE_POSE..][..6].copy_from_slice(&pose6(&target));
        sw[schema::SW_START_POSE..][..6].copy_from_slice(&pose6(&start));
        sw[schema::SW_END_POSE..][..6].copy_from_slice(&pose6(&end));
        sw[schema::SW_INSERTION_POSE..][..6].copy_from_slice(&pose6(&insertion));
        sw[schema::SW_INSERT_DISTANCE] = insert_distance;
        let running = self.state == DelegatorState::Running;
        sw[schema::SW_ACTION] = if running { action as f64 } else { 0.0 };
        sw[schema::SW_PHASE] = self.motion.map_or(0.0, |m| m.kind as u32 as f64);
        sw[schema::SW_DEPTH_FORCE] = depth_force;
        sw[schema::SW_DEPTH_GEOMETRY] = depth_geometry;
        sw[schema::SW_FORCE..][..3].copy_from_slice(wrench.force.as_slice());
        sw[schema::SW_TORQUE..][..3].copy_from_slice(wrench.torque.as_slice());
        let i0 = schema::SW_INTERMEDIATE;
        let st = &self.outer.state;
        for r in 0..5 {
            for c in 0..5 {
                sw[i0 + im::JACOBIAN + 5 * r + c] = st.jacobian[(r, c)];
            }
        }
        sw[i0 + im::CARTESIAN_ERROR..][..5].copy_from_slice(&st.cartesian_error);
        sw[i0 + im::CARTESIAN_COMMAND..][..5].copy_from_slice(&st.cartesian_command);
        sw[i0 + im::JOINT_TARGET..][..5].copy_from_slice(&self.outer.target());
        sw[i0 + im::JOINT_REFERENCE..][..5].copy_from_slice(&q_ref);
        for j in 0..JOINTS {
            let o = &outputs[j];
            sw[i0 + im::VOLTAGE + j] = o.voltage;
            sw[i0 + im::INTEGRATOR + j] = o.integrator;
            sw[i0 + im::OBSERVED_CURRENT + j] = o.estimate[0];
            sw[i0 + im::OBSERVED_MOTOR_SPEED + j] = o.estimate[2] / n;
            sw[i0 + im::OBSERVED_JOINT_ANGLE + j] = self.home[j] + o.estimate[3] / n;
            sw[i0 + im::OBSERVED_JOINT_SPEED + j] = o.estimate[4] / n;
            sw[i0 + im::INNOVATION + j] = o.innovation / n;
        }
        let (progress, speed, elapsed) = match &self.motion {
            Some(m) => {
                let t = m.elapsed(tick, self.period_s);
                (m.progress(tick, self.period_s), m.line.tip_speed(t), t)
            }
            None => (0.0, 0.0, 0.0),
        };
        sw[i0 + im::PROGRESS] = progress;
        sw[i0 + im::REFERENCE_SPEED] = speed;
        sw[i0 + im::MOTION_TIME] = elapsed;
        sw[i0 + im::CONDITION] = st.condition;
        sw[i0 + im::IK_FAILED] = f64::from(u8::from(st.ik_failed));
        sw[i0 + im::SATURATED] = saturated as f64;
        sw[i0 + im::OUTER_PHASE] = self.outer.phase(tick) as f64;
        let tip = measured.map_or([0.0; 6], |n| pose6(&n.pose()));
        sw[schema::SW_TIP_POSE..][..6].copy_from_slice(&tip);
        for j in 0..JOINTS {
            sw[schema::SW_POSITION_ERROR + j] = q_ref[j] - hw.position[j];
            sw[schema::SW_SPEED_ERROR + j] = rate[j] / self.period_s - hw.speed[j];
        }
        TickOutput {
            voltage,
            enable: true,
        }
    }
}
