//! `[plant]` as parsed: geometry, drives, sensors, tissue.

use serde::{Deserialize, Serialize};

/// `[plant]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawPlant {
    /// Seed of the sensor-noise generator.
    pub seed: u64,
    /// Sub-steps per tick while the needle touches tissue.
    pub substeps: i64,
    /// Milliseconds without a motor command after which the amplifiers switch off (realtime).
    pub command_timeout_ms: i64,
    /// Whether each motor has a fail-safe holding brake, engaged whenever its amplifier is off.
    pub holding_brake: bool,
    /// Milliseconds from the amplifiers going off to the brakes holding (a spring-applied
    /// brake's engage time).
    pub brake_engage_ms: f64,
    /// Milliseconds after a new controller takes over the motor commands during which the
    /// drives accept only holding: a motor that moves past the standstill window trips them off.
    pub handover_settle_ms: i64,
    /// The standstill window while settling, in encoder counts of motor travel.
    pub standstill_counts: f64,
    /// `[plant.geometry]`
    pub geometry: RawGeometry,
    /// `[plant.drive]`
    pub drive: RawDrive,
    /// `[plant.sensors]`
    pub sensors: RawSensors,
    /// `[plant.joints.<joint>]`: one joint's drive and sensors where they differ from
    /// `[plant.drive]` and `[plant.sensors]`.
    pub joints: RawJoints,
    /// `[plant.tissue]`
    pub tissue: RawTissue,
}

/// `[plant.joints]`: per-joint departures from the common drive and sensor description.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RawJoints {
    /// Motor front1.
    pub front1: RawJoint,
    /// Motor front2.
    pub front2: RawJoint,
    /// Motor rear1.
    pub rear1: RawJoint,
    /// Motor rear2.
    pub rear2: RawJoint,
    /// Motor tilt.
    pub tilt: RawJoint,
}

impl RawJoints {
    /// The five joints in the robot's order (front1, front2, rear1, rear2, tilt).
    pub fn in_order(&self) -> [&RawJoint; 5] {
        [
            &self.front1,
            &self.front2,
            &self.rear1,
            &self.rear2,
            &self.tilt,
        ]
    }
}

/// One joint's departures (unset: the common value). The gear ratio, voltage limit and encoder
/// resolution are the common ones: they define the units the controller reads and commands in.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawJoint {
    /// Armature resistance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resistance_ohm: Option<f64>,
    /// Armature inductance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inductance_h: Option<f64>,
    /// Torque constant (= back-EMF constant).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_constant_nm_per_a: Option<f64>,
    /// Rotor + capstan inertia.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_inertia_kg_m2: Option<f64>,
    /// Rotor viscous damping.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_damping_nm_s: Option<f64>,
    /// Tendon stiffness at the joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tendon_stiffness_nm_per_rad: Option<f64>,
    /// Tendon damping at the joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tendon_damping_nm_s: Option<f64>,
    /// Link inertia at the joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link_inertia_kg_m2: Option<f64>,
    /// Link viscous damping (friction) at the joint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link_damping_nm_s: Option<f64>,
    /// Current-sensor noise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_noise_a: Option<f64>,
    /// Tachometer noise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speed_noise_rad_s: Option<f64>,
}

impl Default for RawPlant {
    fn default() -> Self {
        Self {
            seed: 1,
            substeps: 10,
            command_timeout_ms: 10,
            holding_brake: true,
            brake_engage_ms: 20.0,
            handover_settle_ms: 250,
            standstill_counts: 4.0,
            geometry: RawGeometry::default(),
            drive: RawDrive::default(),
            sensors: RawSensors::default(),
            joints: RawJoints::default(),
            tissue: RawTissue::default(),
        }
    }
}

/// `[plant.geometry]`: the two 5-bar linkages and the needle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawGeometry {
    /// Half the distance between a 5-bar's two motor pivots.
    pub half_base_mm: f64,
    /// Length of each proximal (motor) link.
    pub proximal_link_mm: f64,
    /// Length of each distal link.
    pub distal_link_mm: f64,
    /// x of the front 5-bar's plane.
    pub front_plane_x_mm: f64,
    /// z of the front 5-bar's motor pivots.
    pub front_base_z_mm: f64,
    /// x of the rear plane's tilt axis.
    pub rear_pivot_x_mm: f64,
    /// z of the rear plane's tilt axis.
    pub rear_pivot_z_mm: f64,
    /// Needle length from the rear hub to the tip.
    pub needle_length_mm: f64,
    /// Least distance from the front gimbal to the tip.
    pub front_clearance_mm: f64,
    /// Joint angles at home (front 1, front 2, rear 1, rear 2, tilt).
    pub home_deg: [f64; 5],
    /// Lower joint limits.
    pub joint_min_deg: [f64; 5],
    /// Upper joint limits.
    pub joint_max_deg: [f64; 5],
    /// Largest condition number of a 5-bar Jacobian counted as away from singularities.
    pub max_condition: f64,
    /// Lower corner of the tip workspace box (x, y, z).
    pub workspace_min_mm: [f64; 3],
    /// Upper corner of the tip workspace box (x, y, z).
    pub workspace_max_mm: [f64; 3],
    /// Largest |yaw| and |pitch| of the needle axis inside the workspace.
    pub workspace_max_angle_deg: f64,
    /// Mechanical end stops sit this far beyond the joint limits.
    pub end_stop_margin_deg: f64,
    /// Stiffness of the end stops at the joint.
    pub end_stop_stiffness_nm_per_rad: f64,
    /// Damping of the end stops at the joint.
    pub end_stop_damping_nm_s: f64,
}

impl Default for RawGeometry {
    fn default() -> Self {
        Self {
            half_base_mm: 20.0,
            proximal_link_mm: 60.0,
            distal_link_mm: 85.0,
            front_plane_x_mm: 0.0,
            front_base_z_mm: -100.1147,
            rear_pivot_x_mm: -120.0,
            rear_pivot_z_mm: -100.1147,
            needle_length_mm: 200.0,
            front_clearance_mm: 30.0,
            home_deg: [135.0, 45.0, 135.0, 45.0, 0.0],
            joint_min_deg: [60.0, -20.0, 60.0, -20.0, -35.0],
            joint_max_deg: [200.0, 120.0, 200.0, 120.0, 35.0],
            max_condition: 50.0,
            workspace_min_mm: [75.0, -10.0, -10.0],
            workspace_max_mm: [115.0, 10.0, 10.0],
            workspace_max_angle_deg: 5.7,
            end_stop_margin_deg: 2.0,
            end_stop_stiffness_nm_per_rad: 20.0,
            end_stop_damping_nm_s: 0.05,
        }
    }
}

/// `[plant.drive]`: one motor + tendon drive (the same for all five).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawDrive {
    /// Armature resistance.
    pub resistance_ohm: f64,
    /// Armature inductance.
    pub inductance_h: f64,
    /// Torque constant (= back-EMF constant).
    pub torque_constant_nm_per_a: f64,
    /// Rotor + capstan inertia.
    pub rotor_inertia_kg_m2: f64,
    /// Rotor viscous damping.
    pub rotor_damping_nm_s: f64,
    /// Capstan reduction (motor turns per joint turn).
    pub gear_ratio: f64,
    /// Tendon stiffness at the joint.
    pub tendon_stiffness_nm_per_rad: f64,
    /// Tendon damping at the joint.
    pub tendon_damping_nm_s: f64,
    /// Link inertia at the joint.
    pub link_inertia_kg_m2: f64,
    /// Link viscous damping at the joint.
    pub link_damping_nm_s: f64,
    /// Amplifier voltage limit (±).
    pub voltage_limit_v: f64,
}

impl Default for RawDrive {
    fn default() -> Self {
        Self {
            resistance_ohm: 2.3,
            inductance_h: 0.24e-3,
            torque_constant_nm_per_a: 0.0235,
            rotor_inertia_kg_m2: 1.2e-6,
            rotor_damping_nm_s: 1e-6,
            gear_ratio: 10.0,
            tendon_stiffness_nm_per_rad: 150.0,
            tendon_damping_nm_s: 0.02,
            link_inertia_kg_m2: 5e-5,
            link_damping_nm_s: 1e-4,
            voltage_limit_v: 24.0,
        }
    }
}

/// `[plant.sensors]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawSensors {
    /// Encoder counts per motor revolution (quadrature).
    pub encoder_counts_per_rev: i64,
    /// Standard deviation of the current-sensor noise.
    pub current_noise_a: f64,
    /// Standard deviation of the tachometer noise (joint side).
    pub speed_noise_rad_s: f64,
}

impl Default for RawSensors {
    fn default() -> Self {
        Self {
            encoder_counts_per_rev: 2000,
            current_noise_a: 0.002,
            speed_noise_rad_s: 0.0005,
        }
    }
}

/// `[plant.tissue]`: the gel block and the stiffer block inside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawTissue {
    /// Axial speed over which friction and cutting reach full strength (smoothed sign).
    pub velocity_epsilon_mm_s: f64,
    /// Re-entering within this distance of an existing hole needs no new puncture.
    pub hole_tolerance_mm: f64,
    /// `[plant.tissue.outer]`
    pub outer: RawBlock,
    /// `[plant.tissue.inner]`
    pub inner: RawBlock,
}

impl Default for RawTissue {
    fn default() -> Self {
        Self {
            velocity_epsilon_mm_s: 0.5,
            hole_tolerance_mm: 0.5,
            outer: RawBlock {
                min_mm: [95.0, -30.0, -20.0],
                max_mm: [125.0, 30.0, 20.0],
                stiffness_n_per_mm: 0.03,
                stiffness_quadratic_n_per_mm2: 0.005,
                puncture_force_n: 0.3,
                cutting_force_n: 0.15,
                friction_n_per_mm: 0.008,
                viscous_friction_n_s_per_mm2: 0.002,
                lateral_stiffness_n_per_mm2: 0.03,
            },
            inner: RawBlock {
                min_mm: [105.0, -6.0, -6.0],
                max_mm: [117.0, 6.0, 6.0],
                stiffness_n_per_mm: 0.10,
                stiffness_quadratic_n_per_mm2: 0.02,
                puncture_force_n: 0.6,
                cutting_force_n: 0.4,
                friction_n_per_mm: 0.02,
                viscous_friction_n_s_per_mm2: 0.004,
                lateral_stiffness_n_per_mm2: 0.12,
            },
        }
    }
}

/// One tissue block: an axis-aligned box and its needle-force parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawBlock {
    /// Lower corner (x, y, z).
    pub min_mm: [f64; 3],
    /// Upper corner (x, y, z).
    pub max_mm: [f64; 3],
    /// Linear pre-puncture surface stiffness.
    pub stiffness_n_per_mm: f64,
    /// Quadratic pre-puncture surface stiffness.
    pub stiffness_quadratic_n_per_mm2: f64,
    /// Surface force at which the needle punctures the block.
    pub puncture_force_n: f64,
    /// Force to cut new material at the tip.
    pub cutting_force_n: f64,
    /// Coulomb friction per inserted length.
    pub friction_n_per_mm: f64,
    /// Viscous friction per inserted length and axial speed.
    pub viscous_friction_n_s_per_mm2: f64,
    /// Lateral (sideways) stiffness per inserted length.
    pub lateral_stiffness_n_per_mm2: f64,
}

impl Default for RawBlock {
    fn default() -> Self {
        RawTissue::default().outer
    }
}
