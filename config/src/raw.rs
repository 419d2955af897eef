//! Stage one: the configuration file as parsed. Every section rejects unknown keys, every key has
//! a documented default (the values in `config/sabir.toml`), and nothing here is validated yet.

use serde::{Deserialize, Serialize};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawConfig {
    /// `[ipc]`: service prefix and queue sizes.
    pub ipc: RawIpc,
    /// `[clock]`: how ticks advance.
    pub clock: RawClock,
    /// `[plant]`: the simulated robot.
    pub plant: RawPlant,
    /// `[controller]`: motion control and the task delegator.
    pub controller: RawController,
    /// `[monitor]`: the online monitor.
    pub monitor: RawMonitor,
    /// `[security]`: the secret that authenticates the monitor's streams.
    pub security: RawSecurity,
}

/// `[security]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawSecurity {
    /// Path of the key file ("" for none: the monitor and controller then refuse to start).
    pub key_file: String,
    /// Unix socket on which the controller takes operator requests ("" for
    /// `<temporary directory>/sabir-<prefix>.sock`).
    pub operator_socket: String,
    /// Group whose members may command the delegator ("" for none: only root and the
    /// controller's own user may).
    pub operator_group: String,
}

/// `[ipc]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawIpc {
    /// Prefix of every service name.
    pub prefix: String,
    /// Samples a subscriber queues before the oldest is overwritten.
    pub subscriber_buffer: i64,
    /// Alarms kept for late subscribers.
    pub alarm_history: i64,
    /// Subscribers per service.
    pub max_subscribers: i64,
    /// Nodes per service.
    pub max_nodes: i64,
    /// Directory of iceoryx2's node and service files ("" for iceoryx2's default).
    pub root_path: String,
}

impl Default for RawIpc {
    fn default() -> Self {
        Self {
            prefix: "sabir".into(),
            subscriber_buffer: 64,
            alarm_history: 16,
            max_subscribers: 8,
            max_nodes: 16,
            root_path: String::new(),
        }
    }
}

/// `[clock]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawClock {
    /// `"realtime"` or `"lockstep"`.
    pub mode: String,
    /// Control period in microseconds.
    pub period_us: i64,
}

impl Default for RawClock {
    fn default() -> Self {
        Self {
            mode: "realtime".into(),
            period_us: 500,
        }
    }
}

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
    /// `[plant.geometry]`
    pub geometry: RawGeometry,
    /// `[plant.drive]`
    pub drive: RawDrive,
    /// `[plant.sensors]`
    pub sensors: RawSensors,
    /// `[plant.tissue]`
    pub tissue: RawTissue,
}

impl Default for RawPlant {
    fn default() -> Self {
        Self {
            seed: 1,
            substeps: 10,
            command_timeout_ms: 10,
            geometry: RawGeometry::default(),
            drive: RawDrive::default(),
            sensors: RawSensors::default(),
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

/// `[controller]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawController {
    /// Inner (2 kHz) ticks per outer (Cartesian) loop update.
    pub outer_period_ticks: i64,
    /// Fraction of the Cartesian error the outer loop corrects per update.
    pub outer_gain: f64,
    /// `[controller.poles]`
    pub poles: RawPoles,
    /// `[controller.motion]`
    pub motion: RawMotion,
    /// `[controller.safety]`
    pub safety: RawSafety,
    /// `[controller.estimation]`
    pub estimation: RawEstimation,
    /// `[controller.fault-injection]`
    pub fault_injection: RawControllerFaults,
}

impl Default for RawController {
    fn default() -> Self {
        Self {
            outer_period_ticks: 20,
            outer_gain: 0.3,
            poles: RawPoles::default(),
            motion: RawMotion::default(),
            safety: RawSafety::default(),
            estimation: RawEstimation::default(),
            fault_injection: RawControllerFaults::default(),
        }
    }
}

/// `[controller.poles]`: where the joint loops' closed-loop poles go.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawPoles {
    /// Natural frequency of the dominant pair.
    pub dominant_hz: f64,
    /// Damping ratio of the dominant pair.
    pub dominant_damping: f64,
    /// The integrator's real pole.
    pub integral_rad_s: f64,
    /// Damping ratio given to the tendon resonance (its frequency is kept).
    pub resonance_damping: f64,
    /// Observer poles: the dominant pair this many times faster.
    pub observer_speedup: f64,
}

impl Default for RawPoles {
    fn default() -> Self {
        Self {
            dominant_hz: 25.0,
            dominant_damping: 0.9,
            integral_rad_s: 120.0,
            resonance_damping: 0.1,
            observer_speedup: 4.0,
        }
    }
}

/// `[controller.motion]`: speeds and the geometry of the biopsy task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMotion {
    /// Free-space tip speed.
    pub free_speed_mm_s: f64,
    /// Approach speed.
    pub approach_speed_mm_s: f64,
    /// Insertion speed.
    pub insert_speed_mm_s: f64,
    /// Retraction speed.
    pub retract_speed_mm_s: f64,
    /// Tip acceleration limit.
    pub max_accel_mm_s2: f64,
    /// Axis rotation speed.
    pub angular_speed_deg_s: f64,
    /// Ready point: this far before the entry point along the needle axis.
    pub ready_offset_mm: f64,
    /// The approach stops this far before the surface.
    pub approach_gap_mm: f64,
    /// Time the needle is held at depth.
    pub hold_s: f64,
    /// Least insertion depth past the surface.
    pub min_depth_mm: f64,
    /// Greatest insertion depth past the surface.
    pub max_depth_mm: f64,
    /// Whether an insert task ends with a return home.
    pub return_home: bool,
}

impl Default for RawMotion {
    fn default() -> Self {
        Self {
            free_speed_mm_s: 20.0,
            approach_speed_mm_s: 10.0,
            insert_speed_mm_s: 5.0,
            retract_speed_mm_s: 10.0,
            max_accel_mm_s2: 200.0,
            angular_speed_deg_s: 20.0,
            ready_offset_mm: 15.0,
            approach_gap_mm: 2.0,
            hold_s: 0.5,
            min_depth_mm: 2.0,
            max_depth_mm: 20.0,
            return_home: true,
        }
    }
}

/// `[controller.safety]`: what the delegator does on alarms and without a monitor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawSafety {
    /// Least alarm severity that halts motion: "info", "warning" or "critical".
    pub halt_severity: String,
    /// "hold" (stop where it is) or "hold-then-retract" (stop, then pull the needle out along
    /// its axis to the ready point).
    pub safe_action: String,
    /// With "hold-then-retract", how long to hold before retracting.
    pub retract_after_s: f64,
    /// Refuse and halt motion when the monitor's heartbeat is missing.
    pub deadman: bool,
    /// How long the heartbeat may be missing.
    pub heartbeat_timeout_ms: i64,
}

impl Default for RawSafety {
    fn default() -> Self {
        Self {
            halt_severity: "critical".into(),
            safe_action: "hold".into(),
            retract_after_s: 0.5,
            deadman: true,
            heartbeat_timeout_ms: 100,
        }
    }
}

/// `[controller.estimation]`: force and depth estimators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawEstimation {
    /// Bandwidth of the low-pass filter on estimated forces.
    pub force_filter_hz: f64,
    /// Axial force above which the needle counts as touching tissue.
    pub contact_force_n: f64,
}

impl Default for RawEstimation {
    fn default() -> Self {
        Self {
            force_filter_hz: 20.0,
            contact_force_n: 0.08,
        }
    }
}

/// `[controller.fault-injection]`: software faults, for evaluation only. Off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawControllerFaults {
    /// FAULT INJECTION: remove the delegator's workspace check, so an illegal target reaches the
    /// motion layer (the paper's out-of-workspace event).
    pub skip_workspace_check: bool,
}

/// `[monitor]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawMonitor {
    /// Transitions the NLL is smoothed over.
    pub window: i64,
    /// Detection threshold in nats; unset means the model file's calibrated threshold.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    /// Severity of detection alarms: "warning" or "critical".
    pub detection_severity: String,
    /// Milliseconds without a new joined sample after which input counts as stale.
    pub stale_input_ms: i64,
    /// Milliseconds from a sample's publication to its scoring beyond which the monitor counts
    /// as overloaded (it still scores everything; a warning).
    pub overload_ms: i64,
    /// Heartbeat period.
    pub heartbeat_period_ms: i64,
    /// Status period.
    pub status_period_ms: i64,
    /// Ticks between updates of a latched alarm.
    pub alarm_update_ticks: i64,
    /// Ticks below the threshold after which a detection alarm clears.
    pub clear_after_ticks: i64,
    /// Prediction horizon k in ticks (0 turns prediction off).
    pub prediction_horizon_ticks: i64,
    /// Ticks between two rollouts.
    pub prediction_every_ticks: i64,
    /// Prediction alarm threshold on the rollout's average tip NLL (nats); unset reports the
    /// score without alarming.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction_threshold: Option<f64>,
    /// Seconds of full state the flight recorder keeps before an alarm.
    pub recorder_seconds: f64,
    /// Seconds after an alarm that go into its incident file.
    pub incident_post_seconds: f64,
    /// Directory of incident files ("" disables them).
    pub incident_dir: String,
}

impl Default for RawMonitor {
    fn default() -> Self {
        Self {
            window: 50,
            threshold: None,
            detection_severity: "critical".into(),
            stale_input_ms: 20,
            overload_ms: 50,
            heartbeat_period_ms: 10,
            status_period_ms: 50,
            alarm_update_ticks: 200,
            clear_after_ticks: 2000,
            prediction_horizon_ticks: 1000,
            prediction_every_ticks: 100,
            prediction_threshold: None,
            recorder_seconds: 2.0,
            incident_post_seconds: 0.5,
            incident_dir: "incidents".into(),
        }
    }
}
