//! The simulated SABiR as one plain struct: five drives, the kinematics that turn their joint
//! angles into a needle, the tissue that pushes back, the sensors, and the faults. No IPC here;
//! the `sim-plant` process adapts it to topics.

use nalgebra::{SVector, Vector3};
use sabir_config::PlantConfig;
use sabir_protocol::FaultRequest;
use sabir_protocol::FaultStatus;

use crate::drive::{self, DiscreteDrive, DriveModel, DriveState};
use crate::faults::{self, ActiveFaults, EncoderMode, FaultSchedule};
use crate::kinematics::{JOINTS, Joints, Kinematics, KinematicsError, NeedleState};
use crate::rng::Rng;
use crate::tissue::{Tissue, TissueWrench};

/// Tip travel (mm) outside the gel block within which the plant already sub-steps.
const CONTACT_MARGIN_MM: f64 = 2.0;

/// Joint damping levels (N·m·s/rad) with a precomputed exact discretization: the tissue's speed-
/// dependent resistance is integrated implicitly at the nearest level below it.
fn damping_levels() -> Vec<f64> {
    let mut levels = vec![0.0];
    let mut d = 1e-4;
    while d < 1e4 {
        levels.push(d);
        d *= 1.25;
    }
    levels
}

/// What the sensors read at a tick: the content of a hardware sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// Encoder readings as joint angles, rad.
    pub joint_position: Joints,
    /// Tachometer readings as joint speeds, rad/s.
    pub joint_speed: Joints,
    /// Motor torques from the current sensors, N·m (motor side).
    pub motor_torque: Joints,
}

/// What really happened at a tick (for tests and evaluation; a real robot has no such thing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantTruthState {
    /// True (load-side) joint angles, rad.
    pub joint_angle: Joints,
    /// Where the needle is.
    pub needle: NeedleState,
    /// Tissue wrench over the last period's final sub-step.
    pub wrench: TissueWrench,
    /// Which blocks the needle is engaged in (bit 0 outer, bit 1 inner).
    pub punctured: u32,
    /// Active fault kinds, one bit per kind.
    pub active_faults: u32,
    /// Kind and onset of the first fault that started.
    pub first_fault: Option<(sabir_protocol::FaultKind, u64)>,
    /// Motors (bit per motor) whose commanded voltage a saturation fault's reduced limit cut in
    /// the last period. A saturation whose limit is never reached changes nothing: this tells
    /// whether it has had any effect yet.
    pub fault_limited: u32,
}

/// Voltages and enable for one period, as the plant applies them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveCommand {
    /// Amplifier voltages, V (clipped to the limits).
    pub voltage: Joints,
    /// Whether the amplifiers are on.
    pub enable: bool,
}

impl DriveCommand {
    /// Amplifiers off.
    pub const OFF: DriveCommand = DriveCommand {
        voltage: [0.0; JOINTS],
        enable: false,
    };
}

/// Why a plant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// The home joint angles do not give a valid needle.
    #[error("the configured home pose is not reachable: {0}")]
    Home(KinematicsError),
    /// The period is not a whole number of nanoseconds > 0.
    #[error("the control period must be > 0 ns")]
    Period,
}

/// The plant.
#[derive(Debug, Clone)]
pub struct Plant {
    config: PlantConfig,
    kinematics: Kinematics,
    model: DriveModel,
    /// Each joint's drive over one tick (`[plant.joints]`: the joints may differ).
    full_step: Vec<DiscreteDrive>,
    /// Sub-step discretizations with extra joint damping: per [`damping_levels`] entry, one
    /// per joint.
    damped_sub_steps: Vec<Vec<DiscreteDrive>>,
    damping_levels: Vec<f64>,
    drives: [DriveState; JOINTS],
    tissue: Tissue,
    faults: FaultSchedule,
    active: ActiveFaults,
    sensor_rng: Rng,
    burst_rng: Rng,
    tick: u64,
    period_s: f64,
    reading: SensorReading,
    last_good_encoder: Joints,
    needle: NeedleState,
    wrench: TissueWrench,
    substepped_ticks: u64,
    fault_limited: u32,
    /// Each motor's shaft angle while its holding brake is engaged (`None`: released).
    braked_at: [Option<f64>; JOINTS],
    /// Ticks since the amplifiers went off (0 while they are on).
    off_ticks: u64,
    /// Ticks from the amplifiers going off to the brakes holding.
    brake_engage_ticks: u64,
}

impl Plant {
    /// A plant at rest at its home pose, at tick 0.
    pub fn new(config: &PlantConfig, period_ns: u64) -> Result<Self, PlantError> {
        if period_ns == 0 {
            return Err(PlantError::Period);
        }
        let kinematics = Kinematics::new(&config.geometry);
        let needle = kinematics
            .forward(&config.geometry.home)
            .map_err(PlantError::Home)?;
        kinematics
            .needle_jacobian(&config.geometry.home, &needle)
            .map_err(PlantError::Home)?;
        let model = DriveModel::new(&config.drive);
        let period_s = period_ns as f64 * 1e-9;
        let levels = damping_levels();
        let h = period_s / config.substeps as f64;
        let damped_sub_steps = levels
            .iter()
            .map(|extra| {
                config
                    .joints
                    .iter()
                    .map(|joint| {
                        let mut p = joint.drive.clone();
                        p.link_damping += extra;
                        DriveModel::new(&p).discretize(h)
                    })
                    .collect()
            })
            .collect();
        let mut plant = Self {
            full_step: config
                .joints
                .iter()
                .map(|joint| DriveModel::new(&joint.drive).discretize(period_s))
                .collect(),
            damped_sub_steps,
            damping_levels: levels,
            model,
            kinematics,
            drives: [DriveState::zeros(); JOINTS],
            tissue: Tissue::new(&config.tissue),
            faults: FaultSchedule::default(),
            active: ActiveFaults::default(),
            fault_limited: 0,
            sensor_rng: Rng::new(config.seed, 0),
            burst_rng: Rng::new(config.seed, 1),
            tick: 0,
            period_s,
            reading: SensorReading {
                joint_position: config.geometry.home,
                joint_speed: [0.0; JOINTS],
                motor_torque: [0.0; JOINTS],
            },
            last_good_encoder: config.geometry.home,
            needle,
            wrench: TissueWrench::default(),
            substepped_ticks: 0,
            braked_at: [None; JOINTS],
            off_ticks: 0,
            brake_engage_ticks: config.brake_engage_ns.div_ceil(period_ns),
            config: config.clone(),
        };
        plant.active = plant.faults.active_at(0);
        plant.sense();
        Ok(plant)
    }

    /// The tick the current state and reading belong to.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// Its kinematics.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// Its continuous drive model: the common description (`[plant.drive]`; a joint of
    /// `[plant.joints]` may differ).
    pub fn drive_model(&self) -> &DriveModel {
        &self.model
    }

    /// The sensors' reading at the current tick.
    pub fn reading(&self) -> &SensorReading {
        &self.reading
    }

    /// How an active corrupt-sample fault corrupts the sample published at the current tick.
    pub fn sample_corruption(&self) -> Option<crate::faults::SampleCorruption> {
        self.active.corruption
    }

    /// The tissue and its state.
    pub fn tissue(&self) -> &Tissue {
        &self.tissue
    }

    /// The state `[i, θm, ωm, θl, ωl]` of drive `j` (motor-side units, relative to home).
    pub fn drive_state(&self, j: usize) -> &DriveState {
        &self.drives[j]
    }

    /// Ticks so far that needed sub-stepping (needle at or in tissue).
    pub fn substepped_ticks(&self) -> u64 {
        self.substepped_ticks
    }

    /// True (load-side) joint angles.
    pub fn joint_angles(&self) -> Joints {
        let home = &self.config.geometry.home;
        let n = self.config.drive.gear_ratio;
        std::array::from_fn(|j| home[j] + self.drives[j][drive::LOAD_ANGLE] / n)
    }

    /// True (load-side) joint speeds, rad/s; the sensors report motor speeds.
    pub fn joint_speeds(&self) -> Joints {
        let n = self.config.drive.gear_ratio;
        std::array::from_fn(|j| self.drives[j][drive::LOAD_SPEED] / n)
    }

    /// Ground truth at the current tick.
    pub fn truth(&self) -> PlantTruthState {
        let blocks = self.tissue.blocks();
        PlantTruthState {
            joint_angle: self.joint_angles(),
            needle: self.needle,
            wrench: self.wrench,
            punctured: u32::from(blocks[0].engaged) | (u32::from(blocks[1].engaged) << 1),
            active_faults: self.active.bits,
            first_fault: self.faults.first_onset(),
            fault_limited: self.fault_limited,
        }
    }

    /// Validates and schedules a fault request; returns the onset tick. A fault scheduled for the
    /// next tick acts on the reading published for that tick.
    pub fn inject(&mut self, request: &FaultRequest) -> Result<u64, FaultStatus> {
        let next = self.tick + 1;
        match faults::validate(request, next)? {
            None => {
                self.faults.clear();
                Ok(next)
            }
            Some(fault) => {
                self.faults.schedule(fault)?;
                Ok(fault.onset)
            }
        }
    }

    /// Applies `command` over one period and advances to the next tick: integrates the drives
    /// (exactly, in one step in free space; in `substeps` exact steps with the tissue wrench
    /// updated between them when the needle is at or in tissue), then samples the sensors.
    pub fn step(&mut self, command: &DriveCommand) {
        let limit = self.config.drive.voltage_limit;
        let mut fault_limited = 0;
        let voltage: Joints = std::array::from_fn(|j| {
            if !command.enable || !command.voltage[j].is_finite() {
                0.0
            } else {
                let v = command.voltage[j].clamp(-limit, limit);
                let lim = limit * self.active.voltage_fraction[j];
                if v.abs() > lim {
                    fault_limited |= 1 << j;
                }
                v.clamp(-lim, lim)
            }
        });
        self.fault_limited = fault_limited;
        self.update_brakes(command.enable);
        let slip = self.active.slip;
        if self.tissue.may_touch(&self.needle, CONTACT_MARGIN_MM) || self.at_end_stop() {
            self.substepped_ticks += 1;
            for _ in 0..self.config.substeps {
                let (mut torque, damping) = self.tissue_torques();
                let speed = self.joint_speeds();
                let stops = self.end_stop_torques();
                for j in 0..JOINTS {
                    torque[j] += stops[j];
                }
                for j in 0..JOINTS {
                    // Implicit part: the model carries damping `level`, and the explicit input
                    // gives back `level · q̇` so the total still equals the tissue torque.
                    let k = self.damping_levels.partition_point(|l| *l <= damping[j]) - 1;
                    let level = self.damping_levels[k];
                    let input = torque[j] + level * speed[j];
                    self.drives[j] = self.damped_sub_steps[k][j].step(
                        &self.drives[j],
                        voltage[j],
                        input,
                        slip[j],
                    );
                }
                self.hold_braked_shafts();
                self.update_needle();
            }
        } else {
            self.wrench = TissueWrench::default();
            for j in 0..JOINTS {
                self.drives[j] = self.full_step[j].step(&self.drives[j], voltage[j], 0.0, slip[j]);
            }
            self.hold_braked_shafts();
            self.update_needle();
        }
        self.tick += 1;
        self.active = self.faults.active_at(self.tick);
        self.sense();
    }

    /// Engages the holding brakes (with `plant.holding-brake`) once the amplifiers have been
    /// off for the brakes' engage time, at the shaft angles of that moment, and releases them
    /// when the amplifiers come on.
    fn update_brakes(&mut self, enabled: bool) {
        self.off_ticks = if enabled { 0 } else { self.off_ticks + 1 };
        let engaged = self.config.holding_brake && self.off_ticks > self.brake_engage_ticks;
        for j in 0..JOINTS {
            self.braked_at[j] = match (engaged, self.braked_at[j]) {
                (false, _) => None,
                (true, Some(angle)) => Some(angle),
                (true, None) => Some(self.drives[j][drive::MOTOR_ANGLE]),
            };
        }
    }

    /// A braked shaft does not turn: its angle stays where the brake caught it, its speed and
    /// (the amplifier being off) its current are zero. Applied after each integration step, so
    /// the brake acts as a very stiff lock while the tendon and the link move on it.
    fn hold_braked_shafts(&mut self) {
        for j in 0..JOINTS {
            if let Some(angle) = self.braked_at[j] {
                self.drives[j][drive::MOTOR_ANGLE] = angle;
                self.drives[j][drive::MOTOR_SPEED] = 0.0;
                self.drives[j][drive::CURRENT] = 0.0;
            }
        }
    }

    /// Whether the holding brakes are engaged (the amplifiers off, with brakes configured).
    pub fn braked(&self) -> bool {
        self.braked_at.iter().any(Option::is_some)
    }

    /// Each motor's shaft angle, motor side relative to home, rad: what the drives' own
    /// standstill check watches.
    pub fn motor_angles(&self) -> Joints {
        std::array::from_fn(|j| self.drives[j][drive::MOTOR_ANGLE])
    }

    fn update_needle(&mut self) {
        // Outside the reachable set (only under a wild fault) the needle keeps its last pose.
        if let Ok(needle) = self.kinematics.forward(&self.joint_angles()) {
            self.needle = needle;
        }
    }

    /// Whether any joint is at or beyond its mechanical end stop.
    fn at_end_stop(&self) -> bool {
        let g = &self.config.geometry;
        let q = self.joint_angles();
        (0..JOINTS).any(|j| {
            q[j] <= g.joint_min[j] - g.end_stop_margin || q[j] >= g.joint_max[j] + g.end_stop_margin
        })
    }

    /// Torques of the mechanical end stops: a spring-damper beyond `end-stop-margin` outside the
    /// joint limits (what makes a runaway reference hit something instead of folding a linkage).
    fn end_stop_torques(&self) -> Joints {
        let g = &self.config.geometry;
        let q = self.joint_angles();
        let qd = self.joint_speeds();
        std::array::from_fn(|j| {
            let lo = g.joint_min[j] - g.end_stop_margin;
            let hi = g.joint_max[j] + g.end_stop_margin;
            if q[j] > hi {
                -g.end_stop_stiffness * (q[j] - hi) - g.end_stop_damping * qd[j]
            } else if q[j] < lo {
                -g.end_stop_stiffness * (q[j] - lo) - g.end_stop_damping * qd[j]
            } else {
                0.0
            }
        })
    }

    /// Joint torques (N·m) from the tissue wrench at the current state, by virtual work:
    /// `τ_j = F·∂T/∂q_j + M·(d × ∂d/∂q_j)`, and each joint's share of the axial damping
    /// (N·m·s/rad), `(d·∂T/∂q_j)² · (−∂F/∂v)`.
    fn tissue_torques(&mut self) -> (Joints, Joints) {
        let q = self.joint_angles();
        let Ok(jac) = self.kinematics.needle_jacobian(&q, &self.needle) else {
            self.wrench = TissueWrench::default();
            return ([0.0; JOINTS], [0.0; JOINTS]);
        };
        let qdot = SVector::<f64, JOINTS>::from(self.joint_speeds());
        let tip_velocity: Vector3<f64> = jac.tip * qdot;
        self.wrench = self.tissue.wrench(
            &self.needle,
            &tip_velocity,
            self.config.geometry.needle_length,
        );
        let w = &self.wrench;
        let torque = std::array::from_fn(|j| {
            let rot = self.needle.axis.cross(&jac.axis.column(j).into_owned());
            // N·mm → N·m.
            (w.force.dot(&jac.tip.column(j).into_owned()) + w.moment.dot(&rot)) * 1e-3
        });
        let damping = std::array::from_fn(|j| {
            let lever = self.needle.axis.dot(&jac.tip.column(j).into_owned());
            // N·s/mm · mm²/rad² = N·mm·s/rad → N·m·s/rad.
            w.axial_damping * lever * lever * 1e-3
        });
        (torque, damping)
    }

    /// Samples encoders, tachometers and current sensors. The two noise streams are drawn the same
    /// way whatever faults are active, so a fault changes only what it acts on.
    fn sense(&mut self) {
        let home = self.config.geometry.home;
        let n = self.config.drive.gear_ratio;
        let count = std::f64::consts::TAU / self.config.sensors.encoder_counts_per_rev as f64;
        for j in 0..JOINTS {
            let joint = &self.config.joints[j];
            let x = &self.drives[j];
            let current_noise = self.sensor_rng.normal() * joint.current_noise;
            let speed_noise = self.sensor_rng.normal() * joint.speed_noise;
            let burst_encoder = self.burst_rng.normal();
            let burst_current = self.burst_rng.normal();
            let counts = (x[drive::MOTOR_ANGLE] / count).floor();
            let mut position = home[j] + counts * count / n;
            let mut current = x[drive::CURRENT] + current_noise;
            let burst = self.active.noise[j];
            if burst > 0.0 {
                position += burst * burst_encoder;
                current += 10.0 * joint.current_noise.max(1e-3) * burst_current;
            }
            match self.active.encoder[j] {
                None => self.last_good_encoder[j] = position,
                Some(EncoderMode::Freeze) => position = self.last_good_encoder[j],
                Some(EncoderMode::Zero) => position = home[j],
            }
            self.reading.joint_position[j] = position;
            self.reading.joint_speed[j] = x[drive::MOTOR_SPEED] / n + speed_noise;
            // The torque reading is the measured current times the datasheet constant (the
            // common one): a joint whose constant drifted makes less torque than it reports.
            self.reading.motor_torque[j] = self.config.drive.torque_constant * current;
        }
    }

    /// The duration of one tick in seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }
}
