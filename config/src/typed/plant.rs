//! `[plant]`: the simulated robot's drives, sensors and tissue, validated.

use super::geometry::Geometry;
use super::geometry::validate_geometry;
use crate::error::Problems;
use crate::raw::{RawBlock, RawPlant};

/// One motor + tendon drive, validated (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct DriveParams {
    /// Ω
    pub resistance: f64,
    /// H
    pub inductance: f64,
    /// N·m/A (= V·s/rad)
    pub torque_constant: f64,
    /// kg·m²
    pub rotor_inertia: f64,
    /// N·m·s/rad
    pub rotor_damping: f64,
    /// motor turns per joint turn
    pub gear_ratio: f64,
    /// N·m/rad at the joint
    pub tendon_stiffness: f64,
    /// N·m·s/rad at the joint
    pub tendon_damping: f64,
    /// kg·m² at the joint
    pub link_inertia: f64,
    /// N·m·s/rad at the joint
    pub link_damping: f64,
    /// V (±)
    pub voltage_limit: f64,
}

/// Sensors, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorParams {
    /// Encoder counts per motor revolution.
    pub encoder_counts_per_rev: u32,
    /// Current-sensor noise standard deviation, A.
    pub current_noise: f64,
    /// Tachometer noise standard deviation (joint side), rad/s.
    pub speed_noise: f64,
}

/// One tissue block, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct TissueBlock {
    /// Lower corner, mm.
    pub min: [f64; 3],
    /// Upper corner, mm.
    pub max: [f64; 3],
    /// N/mm
    pub stiffness: f64,
    /// N/mm²
    pub stiffness_quadratic: f64,
    /// N
    pub puncture_force: f64,
    /// N
    pub cutting_force: f64,
    /// N/mm
    pub friction: f64,
    /// N·s/mm²
    pub viscous_friction: f64,
    /// N/mm²
    pub lateral_stiffness: f64,
}

/// The two tissue blocks, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct TissueParams {
    /// mm/s
    pub velocity_epsilon: f64,
    /// mm
    pub hole_tolerance: f64,
    /// The gel block.
    pub outer: TissueBlock,
    /// The stiffer block inside it.
    pub inner: TissueBlock,
}

/// One joint of the simulated robot, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct JointParams {
    /// Its motor + tendon drive.
    pub drive: DriveParams,
    /// Current-sensor noise standard deviation, A.
    pub current_noise: f64,
    /// Tachometer noise standard deviation, rad/s.
    pub speed_noise: f64,
}

/// The joints' names in `[plant.joints]`, in the robot's order.
pub const JOINT_KEYS: [&str; 5] = ["front1", "front2", "rear1", "rear2", "tilt"];

/// `[plant]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Seed of the sensor-noise generator.
    pub seed: u64,
    /// Sub-steps per tick while the needle touches tissue.
    pub substeps: usize,
    /// ns without a motor command after which the amplifiers switch off (realtime clock).
    pub command_timeout_ns: u64,
    /// Whether each motor has a fail-safe holding brake that locks its shaft whenever its
    /// amplifier is off (the command watchdog, a disabled command, a tripped standstill check).
    pub holding_brake: bool,
    /// ns from the amplifiers going off to the brakes holding (the motors are free between).
    pub brake_engage_ns: u64,
    /// ns after a new controller takes over the motor commands during which the drives accept
    /// only holding (realtime clock): a motor that leaves the standstill window trips them off.
    pub handover_settle_ns: u64,
    /// The standstill window while settling: motor travel from the handover, rad (motor side).
    pub standstill_rad: f64,
    /// Robot geometry.
    pub geometry: Geometry,
    /// The common motor + tendon drive: what the controller models every joint with, and each
    /// joint's unless `[plant.joints.<joint>]` says otherwise.
    pub drive: DriveParams,
    /// Sensors (the common noise levels; per joint in `joints`).
    pub sensors: SensorParams,
    /// Each joint's own drive and sensor noise, in the robot's joint order (front1, front2,
    /// rear1, rear2, tilt): the common description with its `[plant.joints.<joint>]` values.
    pub joints: [JointParams; 5],
    /// Tissue blocks.
    pub tissue: TissueParams,
}

pub(super) fn validate_plant(raw: &RawPlant, p: &mut Problems) -> PlantConfig {
    let d = &raw.drive;
    let k = |name: &str| format!("plant.drive.{name}");
    let drive = DriveParams {
        resistance: p.within(&k("resistance-ohm"), d.resistance_ohm, 1e-3, 1e3),
        inductance: p.within(&k("inductance-h"), d.inductance_h, 1e-7, 1.0),
        torque_constant: p.within(
            &k("torque-constant-nm-per-a"),
            d.torque_constant_nm_per_a,
            1e-4,
            10.0,
        ),
        rotor_inertia: p.within(&k("rotor-inertia-kg-m2"), d.rotor_inertia_kg_m2, 1e-9, 1e-2),
        rotor_damping: p.within(&k("rotor-damping-nm-s"), d.rotor_damping_nm_s, 0.0, 1.0),
        gear_ratio: p.within(&k("gear-ratio"), d.gear_ratio, 1.0, 1000.0),
        tendon_stiffness: p.within(
            &k("tendon-stiffness-nm-per-rad"),
            d.tendon_stiffness_nm_per_rad,
            1.0,
            1e5,
        ),
        tendon_damping: p.within(&k("tendon-damping-nm-s"), d.tendon_damping_nm_s, 0.0, 10.0),
        link_inertia: p.within(&k("link-inertia-kg-m2"), d.link_inertia_kg_m2, 1e-7, 1.0),
        link_damping: p.within(&k("link-damping-nm-s"), d.link_damping_nm_s, 0.0, 10.0),
        voltage_limit: p.within(&k("voltage-limit-v"), d.voltage_limit_v, 0.1, 400.0),
    };
    let s = &raw.sensors;
    let sensors = SensorParams {
        encoder_counts_per_rev: p.int_in(
            "plant.sensors.encoder-counts-per-rev",
            s.encoder_counts_per_rev,
            4,
            1 << 24,
        ) as u32,
        current_noise: p.within(
            "plant.sensors.current-noise-a",
            s.current_noise_a,
            0.0,
            10.0,
        ),
        speed_noise: p.within(
            "plant.sensors.speed-noise-rad-s",
            s.speed_noise_rad_s,
            0.0,
            100.0,
        ),
    };
    let t = &raw.tissue;
    let outer = validate_block("plant.tissue.outer", &t.outer, p);
    let inner = validate_block("plant.tissue.inner", &t.inner, p);
    for axis in 0..3 {
        if inner.min[axis] < outer.min[axis] || inner.max[axis] > outer.max[axis] {
            p.add(
                "plant.tissue.inner",
                format!(
                    "the inner block must lie inside the outer block (axis {}: inner [{}, {}], outer [{}, {}])",
                    ["x", "y", "z"][axis],
                    inner.min[axis],
                    inner.max[axis],
                    outer.min[axis],
                    outer.max[axis]
                ),
            );
            break;
        }
    }
    let tissue = TissueParams {
        velocity_epsilon: p.within(
            "plant.tissue.velocity-epsilon-mm-s",
            t.velocity_epsilon_mm_s,
            1e-6,
            100.0,
        ),
        hole_tolerance: p.within(
            "plant.tissue.hole-tolerance-mm",
            t.hole_tolerance_mm,
            1e-6,
            10.0,
        ),
        outer,
        inner,
    };
    let joints = std::array::from_fn(|j| {
        let o = raw.joints.in_order()[j];
        let key = |name: &str| format!("plant.joints.{}.{name}", JOINT_KEYS[j]);
        // Each set value is checked against the same bounds as the common one.
        let mut value = |v: Option<f64>, name: &str, common: f64, lo: f64, hi: f64| {
            v.map_or(common, |v| p.within(&key(name), v, lo, hi))
        };
        JointParams {
            drive: DriveParams {
                resistance: value(
                    o.resistance_ohm,
                    "resistance-ohm",
                    drive.resistance,
                    1e-3,
                    1e3,
                ),
                inductance: value(o.inductance_h, "inductance-h", drive.inductance, 1e-7, 1.0),
                torque_constant: value(
                    o.torque_constant_nm_per_a,
                    "torque-constant-nm-per-a",
                    drive.torque_constant,
                    1e-4,
                    10.0,
                ),
                rotor_inertia: value(
                    o.rotor_inertia_kg_m2,
                    "rotor-inertia-kg-m2",
                    drive.rotor_inertia,
                    1e-9,
                    1e-2,
                ),
                rotor_damping: value(
                    o.rotor_damping_nm_s,
                    "rotor-damping-nm-s",
                    drive.rotor_damping,
                    0.0,
                    1.0,
                ),
                gear_ratio: drive.gear_ratio,
                tendon_stiffness: value(
                    o.tendon_stiffness_nm_per_rad,
                    "tendon-stiffness-nm-per-rad",
                    drive.tendon_stiffness,
                    1.0,
                    1e5,
                ),
                tendon_damping: value(
                    o.tendon_damping_nm_s,
                    "tendon-damping-nm-s",
                    drive.tendon_damping,
                    0.0,
                    10.0,
                ),
                link_inertia: value(
                    o.link_inertia_kg_m2,
                    "link-inertia-kg-m2",
                    drive.link_inertia,
                    1e-7,
                    1.0,
                ),
                link_damping: value(
                    o.link_damping_nm_s,
                    "link-damping-nm-s",
                    drive.link_damping,
                    0.0,
                    10.0,
                ),
                voltage_limit: drive.voltage_limit,
            },
            current_noise: value(
                o.current_noise_a,
                "current-noise-a",
                sensors.current_noise,
                0.0,
                10.0,
            ),
            speed_noise: value(
                o.speed_noise_rad_s,
                "speed-noise-rad-s",
                sensors.speed_noise,
                0.0,
                100.0,
            ),
        }
    });
    PlantConfig {
        seed: raw.seed,
        substeps: p.int_in("plant.substeps", raw.substeps, 1, 100),
        command_timeout_ns: p.int_in(
            "plant.command-timeout-ms",
            raw.command_timeout_ms,
            1,
            10_000,
        ) as u64
            * 1_000_000,
        holding_brake: raw.holding_brake,
        brake_engage_ns: (p.within("plant.brake-engage-ms", raw.brake_engage_ms, 0.0, 1000.0) * 1e6)
            as u64,
        handover_settle_ns: p.int_in(
            "plant.handover-settle-ms",
            raw.handover_settle_ms,
            0,
            60_000,
        ) as u64
            * 1_000_000,
        standstill_rad: p.within(
            "plant.standstill-counts",
            raw.standstill_counts,
            0.5,
            1000.0,
        ) * std::f64::consts::TAU
            / sensors.encoder_counts_per_rev as f64,
        geometry: validate_geometry(&raw.geometry, p),
        drive,
        sensors,
        joints,
        tissue,
    }
}

pub(super) fn validate_block(section: &str, b: &RawBlock, p: &mut Problems) -> TissueBlock {
    let k = |name: &str| format!("{section}.{name}");
    for axis in 0..3 {
        if !(b.min_mm[axis].is_finite()
            && b.max_mm[axis].is_finite()
            && b.min_mm[axis] < b.max_mm[axis]
            && b.min_mm[axis] >= -1000.0
            && b.max_mm[axis] <= 1000.0)
        {
            p.add(
                k("min-mm"),
                format!(
                    "axis {}: min {} must be below max {}, both in [-1000, 1000] mm",
                    ["x", "y", "z"][axis],
                    b.min_mm[axis],
                    b.max_mm[axis]
                ),
            );
        }
    }
    TissueBlock {
        min: b.min_mm,
        max: b.max_mm,
        stiffness: p.within(&k("stiffness-n-per-mm"), b.stiffness_n_per_mm, 1e-9, 100.0),
        stiffness_quadratic: p.within(
            &k("stiffness-quadratic-n-per-mm2"),
            b.stiffness_quadratic_n_per_mm2,
            0.0,
            100.0,
        ),
        puncture_force: p.within(&k("puncture-force-n"), b.puncture_force_n, 1e-9, 100.0),
        cutting_force: p.within(&k("cutting-force-n"), b.cutting_force_n, 0.0, 100.0),
        friction: p.within(&k("friction-n-per-mm"), b.friction_n_per_mm, 0.0, 100.0),
        viscous_friction: p.within(
            &k("viscous-friction-n-s-per-mm2"),
            b.viscous_friction_n_s_per_mm2,
            0.0,
            100.0,
        ),
        lateral_stiffness: p.within(
            &k("lateral-stiffness-n-per-mm2"),
            b.lateral_stiffness_n_per_mm2,
            0.0,
            100.0,
        ),
    }
}
