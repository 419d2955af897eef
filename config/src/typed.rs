//! Stage two: the validated, typed configuration the programs use. Angles are in radians and
//! lengths in millimetres here, whatever the file's units.

use sabir_protocol::ServicePrefix;
use sabir_protocol::ipc::IpcSettings;

use crate::error::Problems;
use crate::raw::{
    RawBlock, RawClock, RawConfig, RawController, RawGeometry, RawMonitor, RawPlant, RawSecurity,
};

/// How ticks advance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The wall clock: one tick per period, sleeping between ticks.
    Realtime,
    /// A tick advances when the controller's command for the previous tick has arrived:
    /// deterministic, and as fast as the processes can go.
    Lockstep,
}

/// `[clock]`, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockConfig {
    /// Realtime or lockstep.
    pub mode: ClockMode,
    /// Control period in nanoseconds.
    pub period_ns: u64,
}

/// Geometry of the robot, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Half the distance between a 5-bar's motor pivots, mm.
    pub half_base: f64,
    /// Proximal link length, mm.
    pub proximal_link: f64,
    /// Distal link length, mm.
    pub distal_link: f64,
    /// x of the front plane, mm.
    pub front_plane_x: f64,
    /// z of the front motor pivots, mm.
    pub front_base_z: f64,
    /// x of the rear tilt axis, mm.
    pub rear_pivot_x: f64,
    /// z of the rear tilt axis, mm.
    pub rear_pivot_z: f64,
    /// Hub-to-tip needle length, mm.
    pub needle_length: f64,
    /// Least front-gimbal-to-tip distance, mm.
    pub front_clearance: f64,
    /// Joint angles at home, rad.
    pub home: [f64; 5],
    /// Lower joint limits, rad.
    pub joint_min: [f64; 5],
    /// Upper joint limits, rad.
    pub joint_max: [f64; 5],
    /// Largest 5-bar Jacobian condition number counted as regular.
    pub max_condition: f64,
    /// Lower corner of the tip workspace box, mm.
    pub workspace_min: [f64; 3],
    /// Upper corner of the tip workspace box, mm.
    pub workspace_max: [f64; 3],
    /// Largest |yaw| and |pitch| in the workspace, rad.
    pub workspace_max_angle: f64,
    /// End stops beyond the joint limits, rad.
    pub end_stop_margin: f64,
    /// End-stop stiffness, N·m/rad.
    pub end_stop_stiffness: f64,
    /// End-stop damping, N·m·s/rad.
    pub end_stop_damping: f64,
}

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

/// `[plant]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Seed of the sensor-noise generator.
    pub seed: u64,
    /// Sub-steps per tick while the needle touches tissue.
    pub substeps: usize,
    /// ns without a motor command after which the amplifiers switch off (realtime clock).
    pub command_timeout_ns: u64,
    /// Robot geometry.
    pub geometry: Geometry,
    /// Motor + tendon drive (all five are alike).
    pub drive: DriveParams,
    /// Sensors.
    pub sensors: SensorParams,
    /// Tissue blocks.
    pub tissue: TissueParams,
}

/// The whole configuration, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SabirConfig {
    /// Service prefix.
    pub prefix: ServicePrefix,
    /// Queue sizes and port counts.
    pub ipc: IpcSettings,
    /// Clock.
    pub clock: ClockConfig,
    /// The simulated plant.
    pub plant: PlantConfig,
    /// The controller.
    pub controller: ControllerConfig,
    /// The monitor.
    pub monitor: MonitorConfig,
    /// Who may vouch and who may command.
    pub security: SecurityConfig,
}

/// `[security]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SecurityConfig {
    /// The key file that authenticates the monitor's heartbeat and alarms (`security.key-file`),
    /// if configured. The monitor and controller refuse to start without one.
    pub key_file: Option<std::path::PathBuf>,
    /// The Unix socket on which the controller takes operator requests
    /// (`security.operator-socket`, resolved: never empty).
    pub operator_socket: std::path::PathBuf,
    /// The group whose members may command the delegator (`security.operator-group`); other
    /// users who reach the socket may only read its status.
    pub operator_group: Option<String>,
}

/// `[monitor]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorConfig {
    /// Smoothing window, transitions.
    pub window: usize,
    /// Threshold override (None: the model's calibrated one).
    pub threshold: Option<f64>,
    /// Severity of detection alarms (2 warning, 3 critical).
    pub detection_severity: u32,
    /// ns without a new joined sample before input is stale.
    pub stale_input_ns: u64,
    /// ns from publication to scoring beyond which the monitor is overloaded.
    pub overload_ns: u64,
    /// ns between heartbeats.
    pub heartbeat_period_ns: u64,
    /// ns between status samples.
    pub status_period_ns: u64,
    /// Ticks between updates of a latched alarm.
    pub alarm_update_ticks: u64,
    /// Ticks below threshold before a detection alarm clears.
    pub clear_after_ticks: u64,
    /// Prediction horizon k (0: off).
    pub prediction_horizon_ticks: usize,
    /// Ticks between rollouts.
    pub prediction_every_ticks: u64,
    /// Prediction alarm threshold (None: report only).
    pub prediction_threshold: Option<f64>,
    /// Ticks of state kept before an alarm.
    pub recorder_ticks: usize,
    /// Ticks after an alarm in its incident file.
    pub incident_post_ticks: usize,
    /// Where incident files go (None: no incident files).
    pub incident_dir: Option<std::path::PathBuf>,
}

/// Where the joint loops' poles go.
#[derive(Debug, Clone, PartialEq)]
pub struct PoleConfig {
    /// Dominant pair natural frequency, rad/s.
    pub dominant_rad_s: f64,
    /// Dominant pair damping ratio.
    pub dominant_damping: f64,
    /// Integrator pole, rad/s.
    pub integral_rad_s: f64,
    /// Damping ratio given to the tendon resonance.
    pub resonance_damping: f64,
    /// Observer speed-up factor.
    pub observer_speedup: f64,
}

/// Speeds and task geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionConfig {
    /// mm/s
    pub free_speed: f64,
    /// mm/s
    pub approach_speed: f64,
    /// mm/s
    pub insert_speed: f64,
    /// mm/s
    pub retract_speed: f64,
    /// mm/s²
    pub max_accel: f64,
    /// rad/s
    pub angular_speed: f64,
    /// mm
    pub ready_offset: f64,
    /// mm
    pub approach_gap: f64,
    /// s
    pub hold_s: f64,
    /// mm
    pub min_depth: f64,
    /// mm
    pub max_depth: f64,
    /// Whether an insert task returns home.
    pub return_home: bool,
}

/// What the delegator does on a halt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeAction {
    /// Stop where it is.
    Hold,
    /// Stop, then retract along the needle axis to the ready point.
    HoldThenRetract,
}

/// Alarm and dead-man handling.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// Least severity that halts (1 info, 2 warning, 3 critical, as in the wire protocol).
    pub halt_severity: u32,
    /// The safe action.
    pub safe_action: SafeAction,
    /// s
    pub retract_after_s: f64,
    /// Whether the dead-man is on.
    pub deadman: bool,
    /// ns
    pub heartbeat_timeout_ns: u64,
}

/// Force and depth estimation.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimationConfig {
    /// Hz
    pub force_filter_hz: f64,
    /// N
    pub contact_force: f64,
}

/// `[controller]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// Inner ticks per outer update.
    pub outer_period_ticks: usize,
    /// Outer-loop correction gain.
    pub outer_gain: f64,
    /// Pole locations.
    pub poles: PoleConfig,
    /// Motion.
    pub motion: MotionConfig,
    /// Safety.
    pub safety: SafetyConfig,
    /// Estimation.
    pub estimation: EstimationConfig,
    /// FAULT INJECTION: the delegator's workspace check is removed.
    pub skip_workspace_check: bool,
}

pub(crate) fn validate(raw: &RawConfig, p: &mut Problems) -> Option<SabirConfig> {
    let prefix = match ServicePrefix::new(&raw.ipc.prefix) {
        Ok(prefix) => Some(prefix),
        Err(e) => {
            p.add("ipc.prefix", e.to_string());
            None
        }
    };
    let ipc = IpcSettings {
        subscriber_buffer: p.int_in("ipc.subscriber-buffer", raw.ipc.subscriber_buffer, 1, 4096),
        alarm_history: p.int_in("ipc.alarm-history", raw.ipc.alarm_history, 0, 1024),
        max_subscribers: p.int_in("ipc.max-subscribers", raw.ipc.max_subscribers, 1, 256),
        max_nodes: p.int_in("ipc.max-nodes", raw.ipc.max_nodes, 2, 1024),
        root_path: absolute_path_or_none(p, "ipc.root-path", &raw.ipc.root_path),
    };
    // Saturating: the raw values are whatever the file says (found by the property tests).
    // One publisher per service (every topic has one writer) plus its subscribers.
    let ports = raw.ipc.max_subscribers.saturating_add(1);
    if raw.ipc.max_nodes < ports {
        p.add(
            "ipc.max-nodes",
            format!(
                "must be at least 1 publisher + max-subscribers = {}, got {}",
                ports, raw.ipc.max_nodes
            ),
        );
    }
    let clock = validate_clock(&raw.clock, p);
    let plant = validate_plant(&raw.plant, p);
    let controller = validate_controller(&raw.controller, p);
    let monitor = validate_monitor(&raw.monitor, clock.period_ns, p);
    Some(SabirConfig {
        prefix: prefix?,
        ipc,
        clock,
        plant,
        controller,
        monitor,
        security: validate_security(&raw.security, &raw.ipc.prefix, p),
    })
}

/// Longest path a Unix socket address holds (`sun_path` is 108 bytes, one for the NUL).
const MAX_SOCKET_PATH: usize = 107;

/// `raw` as an absolute path, `None` if empty; a relative path is a problem (the daemons'
/// working directories differ, so it would name different places).
fn absolute_path_or_none(p: &mut Problems, key: &str, raw: &str) -> Option<std::path::PathBuf> {
    if raw.is_empty() {
        return None;
    }
    let path = std::path::PathBuf::from(raw);
    if !path.is_absolute() {
        p.add(key, format!("must be an absolute path, got \"{raw}\""));
        return None;
    }
    Some(path)
}

fn validate_security(raw: &RawSecurity, prefix: &str, p: &mut Problems) -> SecurityConfig {
    let operator_socket =
        absolute_path_or_none(p, "security.operator-socket", &raw.operator_socket)
            .unwrap_or_else(|| std::env::temp_dir().join(format!("sabir-{prefix}.sock")));
    let length = operator_socket.as_os_str().len();
    if length > MAX_SOCKET_PATH {
        p.add(
            "security.operator-socket",
            format!(
                "a Unix socket path holds at most {MAX_SOCKET_PATH} bytes, `{}` has {length}",
                operator_socket.display()
            ),
        );
    }
    let operator_group = (!raw.operator_group.is_empty()).then(|| raw.operator_group.clone());
    if let Some(group) = &operator_group
        && !group
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
    {
        p.add(
            "security.operator-group",
            format!("must be a group name (letters, digits, `_`, `-`, `.`), got \"{group}\""),
        );
    }
    SecurityConfig {
        key_file: (!raw.key_file.is_empty()).then(|| std::path::PathBuf::from(&raw.key_file)),
        operator_socket,
        operator_group,
    }
}

fn validate_clock(raw: &RawClock, p: &mut Problems) -> ClockConfig {
    let mode = match raw.mode.as_str() {
        "realtime" => ClockMode::Realtime,
        "lockstep" => ClockMode::Lockstep,
        other => {
            p.add(
                "clock.mode",
                format!("must be \"realtime\" or \"lockstep\", got \"{other}\""),
            );
            ClockMode::Realtime
        }
    };
    let period_us = p.int_in("clock.period-us", raw.period_us, 100, 100_000);
    ClockConfig {
        mode,
        period_ns: period_us as u64 * 1000,
    }
}

fn validate_plant(raw: &RawPlant, p: &mut Problems) -> PlantConfig {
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
        geometry: validate_geometry(&raw.geometry, p),
        drive,
        sensors,
        tissue,
    }
}

fn validate_geometry(g: &RawGeometry, p: &mut Problems) -> Geometry {
    let k = |name: &str| format!("plant.geometry.{name}");
    let half_base = p.within(&k("half-base-mm"), g.half_base_mm, 0.1, 1000.0);
    let proximal_link = p.within(&k("proximal-link-mm"), g.proximal_link_mm, 0.1, 1000.0);
    let distal_link = p.within(&k("distal-link-mm"), g.distal_link_mm, 0.1, 1000.0);
    if distal_link <= half_base {
        p.add(
            k("distal-link-mm"),
            format!(
                "must exceed half-base-mm ({half_base}) for the 5-bar to close, got {distal_link}"
            ),
        );
    }
    let needle_length = p.within(&k("needle-length-mm"), g.needle_length_mm, 0.1, 1000.0);
    let front_clearance = p.within(&k("front-clearance-mm"), g.front_clearance_mm, 0.1, 1000.0);
    if front_clearance >= needle_length {
        p.add(
            k("front-clearance-mm"),
            format!("must be less than needle-length-mm ({needle_length}), got {front_clearance}"),
        );
    }
    let front_plane_x = p.within(&k("front-plane-x-mm"), g.front_plane_x_mm, -1000.0, 1000.0);
    let rear_pivot_x = p.within(&k("rear-pivot-x-mm"), g.rear_pivot_x_mm, -1000.0, 1000.0);
    if rear_pivot_x >= front_plane_x {
        p.add(
            k("rear-pivot-x-mm"),
            format!("the rear stage must sit behind the front plane (x < {front_plane_x}), got {rear_pivot_x}"),
        );
    }
    let mut home = [0.0; 5];
    let mut joint_min = [0.0; 5];
    let mut joint_max = [0.0; 5];
    for j in 0..5 {
        let (lo, hi, h) = (g.joint_min_deg[j], g.joint_max_deg[j], g.home_deg[j]);
        if !(lo.is_finite() && hi.is_finite() && lo < hi && lo >= -360.0 && hi <= 360.0) {
            p.add(
                k("joint-min-deg"),
                format!(
                    "joint {j}: the lower limit {lo} must be below the upper limit {hi}, both in [-360, 360]"
                ),
            );
        } else if !(h >= lo && h <= hi) {
            p.add(
                k("home-deg"),
                format!("joint {j}: home {h} deg lies outside its limits [{lo}, {hi}]"),
            );
        }
        home[j] = h.to_radians();
        joint_min[j] = lo.to_radians();
        joint_max[j] = hi.to_radians();
    }
    let max_condition = p.within(&k("max-condition"), g.max_condition, 1.0, 1e4);
    if max_condition < 1.0 {
        p.add(
            k("max-condition"),
            format!("must be >= 1, got {max_condition}"),
        );
    }
    for axis in 0..3 {
        let (lo, hi) = (g.workspace_min_mm[axis], g.workspace_max_mm[axis]);
        if !(lo.is_finite() && hi.is_finite() && lo < hi && lo >= -1000.0 && hi <= 1000.0) {
            p.add(
                k("workspace-min-mm"),
                format!("axis {axis}: min {lo} must be below max {hi}, both in [-1000, 1000] mm"),
            );
        }
    }
    let workspace_max_angle = p.within(
        &k("workspace-max-angle-deg"),
        g.workspace_max_angle_deg,
        0.01,
        90.0,
    );
    if workspace_max_angle >= 80.0 {
        p.add(
            k("workspace-max-angle-deg"),
            format!("must be below 80 deg, got {workspace_max_angle}"),
        );
    }
    Geometry {
        end_stop_margin: p
            .within(&k("end-stop-margin-deg"), g.end_stop_margin_deg, 0.0, 30.0)
            .to_radians(),
        end_stop_stiffness: p.within(
            &k("end-stop-stiffness-nm-per-rad"),
            g.end_stop_stiffness_nm_per_rad,
            1e-3,
            1e5,
        ),
        end_stop_damping: p.within(
            &k("end-stop-damping-nm-s"),
            g.end_stop_damping_nm_s,
            0.0,
            10.0,
        ),
        workspace_min: g.workspace_min_mm,
        workspace_max: g.workspace_max_mm,
        workspace_max_angle: workspace_max_angle.to_radians(),
        half_base,
        proximal_link,
        distal_link,
        front_plane_x,
        front_base_z: p.within(&k("front-base-z-mm"), g.front_base_z_mm, -1000.0, 1000.0),
        rear_pivot_x,
        rear_pivot_z: p.within(&k("rear-pivot-z-mm"), g.rear_pivot_z_mm, -1000.0, 1000.0),
        needle_length,
        front_clearance,
        home,
        joint_min,
        joint_max,
        max_condition,
    }
}

fn validate_block(section: &str, b: &RawBlock, p: &mut Problems) -> TissueBlock {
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

fn validate_controller(c: &RawController, p: &mut Problems) -> ControllerConfig {
    let k = |name: &str| format!("controller.{name}");
    let outer_gain = p.within(&k("outer-gain"), c.outer_gain, 0.0, 1.0);
    if outer_gain > 1.0 {
        p.add(
            k("outer-gain"),
            format!("must be at most 1, got {outer_gain}"),
        );
    }
    let pk = |name: &str| format!("controller.poles.{name}");
    let poles = PoleConfig {
        dominant_rad_s: p.within(&pk("dominant-hz"), c.poles.dominant_hz, 0.1, 1e4)
            * std::f64::consts::TAU,
        dominant_damping: p.within(
            &pk("dominant-damping"),
            c.poles.dominant_damping,
            0.05,
            10.0,
        ),
        integral_rad_s: p.within(&pk("integral-rad-s"), c.poles.integral_rad_s, 1e-3, 1e4),
        resonance_damping: p.within(
            &pk("resonance-damping"),
            c.poles.resonance_damping,
            1e-4,
            10.0,
        ),
        observer_speedup: p.within(
            &pk("observer-speedup"),
            c.poles.observer_speedup,
            1.0,
            100.0,
        ),
    };
    if c.poles.dominant_hz > 200.0 {
        p.add(pk("dominant-hz"), format!("must stay below 200 Hz (well under the 1 kHz Nyquist rate and the tendon resonance), got {}", c.poles.dominant_hz));
    }
    if c.poles.resonance_damping >= 1.0 {
        p.add(
            pk("resonance-damping"),
            format!("must be below 1, got {}", c.poles.resonance_damping),
        );
    }
    let m = &c.motion;
    let mk = |name: &str| format!("controller.motion.{name}");
    let motion = MotionConfig {
        free_speed: p.within(&mk("free-speed-mm-s"), m.free_speed_mm_s, 0.01, 500.0),
        approach_speed: p.within(
            &mk("approach-speed-mm-s"),
            m.approach_speed_mm_s,
            0.01,
            500.0,
        ),
        insert_speed: p.within(&mk("insert-speed-mm-s"), m.insert_speed_mm_s, 0.01, 1e3),
        retract_speed: p.within(&mk("retract-speed-mm-s"), m.retract_speed_mm_s, 0.01, 500.0),
        max_accel: p.within(&mk("max-accel-mm-s2"), m.max_accel_mm_s2, 0.1, 1e5),
        angular_speed: p
            .within(
                &mk("angular-speed-deg-s"),
                m.angular_speed_deg_s,
                0.01,
                1000.0,
            )
            .to_radians(),
        ready_offset: p.within(&mk("ready-offset-mm"), m.ready_offset_mm, 0.1, 100.0),
        approach_gap: p.within(&mk("approach-gap-mm"), m.approach_gap_mm, 0.01, 100.0),
        hold_s: p.within(&mk("hold-s"), m.hold_s, 0.0, 600.0),
        min_depth: p.within(&mk("min-depth-mm"), m.min_depth_mm, 0.01, 100.0),
        max_depth: p.within(&mk("max-depth-mm"), m.max_depth_mm, 0.01, 100.0),
        return_home: m.return_home,
    };
    if m.min_depth_mm >= m.max_depth_mm {
        p.add(
            mk("min-depth-mm"),
            format!(
                "must be below max-depth-mm ({}), got {}",
                m.max_depth_mm, m.min_depth_mm
            ),
        );
    }
    if m.approach_gap_mm >= m.ready_offset_mm {
        p.add(
            mk("approach-gap-mm"),
            format!(
                "must be below ready-offset-mm ({}), got {}",
                m.ready_offset_mm, m.approach_gap_mm
            ),
        );
    }
    if m.insert_speed_mm_s > 5.0 {
        p.add(
            mk("insert-speed-mm-s"),
            format!(
                "must be at most 5 mm/s while the needle is in tissue, got {}",
                m.insert_speed_mm_s
            ),
        );
    }
    let s = &c.safety;
    let halt_severity = match s.halt_severity.as_str() {
        "info" => 1,
        "warning" => 2,
        "critical" => 3,
        other => {
            p.add(
                "controller.safety.halt-severity",
                format!("must be \"info\", \"warning\" or \"critical\", got \"{other}\""),
            );
            3
        }
    };
    let safe_action = match s.safe_action.as_str() {
        "hold" => SafeAction::Hold,
        "hold-then-retract" => SafeAction::HoldThenRetract,
        other => {
            p.add(
                "controller.safety.safe-action",
                format!("must be \"hold\" or \"hold-then-retract\", got \"{other}\""),
            );
            SafeAction::Hold
        }
    };
    let safety = SafetyConfig {
        halt_severity,
        safe_action,
        retract_after_s: p.within(
            "controller.safety.retract-after-s",
            s.retract_after_s,
            0.0,
            600.0,
        ),
        deadman: s.deadman,
        heartbeat_timeout_ns: p.int_in(
            "controller.safety.heartbeat-timeout-ms",
            s.heartbeat_timeout_ms,
            5,
            60_000,
        ) as u64
            * 1_000_000,
    };
    let estimation = EstimationConfig {
        force_filter_hz: p.within(
            "controller.estimation.force-filter-hz",
            c.estimation.force_filter_hz,
            0.01,
            1e3,
        ),
        contact_force: p.within(
            "controller.estimation.contact-force-n",
            c.estimation.contact_force_n,
            1e-6,
            100.0,
        ),
    };
    ControllerConfig {
        outer_period_ticks: p.int_in(&k("outer-period-ticks"), c.outer_period_ticks, 1, 1000),
        outer_gain,
        poles,
        motion,
        safety,
        estimation,
        skip_workspace_check: c.fault_injection.skip_workspace_check,
    }
}

fn validate_monitor(m: &RawMonitor, period_ns: u64, p: &mut Problems) -> MonitorConfig {
    let k = |name: &str| format!("monitor.{name}");
    let threshold = m.threshold.map(|t| p.finite(&k("threshold"), t));
    let ticks_per_s = 1e9 / period_ns as f64;
    let detection_severity = match m.detection_severity.as_str() {
        "warning" => 2,
        "critical" => 3,
        other => {
            p.add(
                k("detection-severity"),
                format!("must be \"warning\" or \"critical\", got \"{other}\""),
            );
            3
        }
    };
    MonitorConfig {
        window: p.int_in(&k("window"), m.window, 1, 100_000),
        threshold,
        detection_severity,
        stale_input_ns: p.int_in(&k("stale-input-ms"), m.stale_input_ms, 2, 60_000) as u64
            * 1_000_000,
        overload_ns: p.int_in(&k("overload-ms"), m.overload_ms, 1, 60_000) as u64 * 1_000_000,
        heartbeat_period_ns: p.int_in(&k("heartbeat-period-ms"), m.heartbeat_period_ms, 1, 10_000)
            as u64
            * 1_000_000,
        status_period_ns: p.int_in(&k("status-period-ms"), m.status_period_ms, 1, 60_000) as u64
            * 1_000_000,
        alarm_update_ticks: p.int_in(&k("alarm-update-ticks"), m.alarm_update_ticks, 1, 1_000_000)
            as u64,
        clear_after_ticks: p.int_in(&k("clear-after-ticks"), m.clear_after_ticks, 1, 10_000_000)
            as u64,
        prediction_horizon_ticks: p.int_in(
            &k("prediction-horizon-ticks"),
            m.prediction_horizon_ticks,
            0,
            2000,
        ),
        prediction_every_ticks: p.int_in(
            &k("prediction-every-ticks"),
            m.prediction_every_ticks,
            1,
            1_000_000,
        ) as u64,
        prediction_threshold: m
            .prediction_threshold
            .map(|t| p.finite(&k("prediction-threshold"), t)),
        // Bounded, never clamped: the recorder's memory is allocated at start (60 s at 2 kHz
        // is ~90 MB of state).
        recorder_ticks: (p
            .within(&k("recorder-seconds"), m.recorder_seconds, 1e-3, 60.0)
            .clamp(0.0, 60.0)
            * ticks_per_s)
            .round() as usize,
        incident_post_ticks: (p
            .within(
                &k("incident-post-seconds"),
                m.incident_post_seconds,
                0.0,
                60.0,
            )
            .clamp(0.0, 60.0)
            * ticks_per_s)
            .round() as usize,
        incident_dir: (!m.incident_dir.is_empty())
            .then(|| std::path::PathBuf::from(&m.incident_dir)),
    }
}
