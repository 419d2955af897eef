//! `[controller]`: motion control and the task delegator, validated.

use sabir_protocol::Severity;

use crate::error::Problems;
use crate::raw::RawController;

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
    /// Least severity that halts.
    pub halt_severity: Severity,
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
    /// FAULT INJECTION: operators may inject a sweep (`controller inject-sweep`).
    pub sweep_injection: bool,
}

pub(super) fn validate_controller(c: &RawController, p: &mut Problems) -> ControllerConfig {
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
        "info" => Severity::Info,
        "warning" => Severity::Warning,
        "critical" => Severity::Critical,
        other => {
            p.add(
                "controller.safety.halt-severity",
                format!("must be \"info\", \"warning\" or \"critical\", got \"{other}\""),
            );
            Severity::Critical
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
        sweep_injection: c.fault_injection.sweep,
    }
}
