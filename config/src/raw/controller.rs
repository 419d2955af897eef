//! `[controller]` as parsed: gains, poles, motion, safety, estimation, fault injection.

use serde::{Deserialize, Serialize};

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
            approach_speed_mm_s: 5.0,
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
    /// FAULT INJECTION: accept `controller inject-sweep` (the paper's sweep event) from
    /// operators. Off: the request is refused and nothing is armed.
    pub sweep: bool,
}
