//! `[monitor]`: the online monitor, validated.

use sabir_protocol::Severity;

use crate::error::Problems;
use crate::raw::RawMonitor;

/// `[monitor]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorConfig {
    /// Smoothing window, transitions.
    pub window: usize,
    /// Threshold override (None: the model's calibrated one).
    pub threshold: Option<f64>,
    /// Severity of detection alarms (warning or critical).
    pub detection_severity: Severity,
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
    /// Whether the model's per-group CUSUMs raise detection alarms too.
    pub group_cusum: bool,
    /// Whether the model's rate checks (encoder against tachometer) raise detection alarms too.
    pub rate_check: bool,
    /// Whether the model's drive checks (each motor's current against its voltage and speed)
    /// raise detection alarms too.
    pub drive_check: bool,
    /// The contact check's tolerance on the depth estimates, mm (0: off).
    pub contact_check_mm: f64,
    /// The contact check's distance of the tip from the planned insertion line, mm.
    pub contact_off_line_mm: f64,
    /// Whether the model's lookahead predictor raises prediction alarms.
    pub lookahead_prediction: bool,
    /// Severity of prediction alarms (warning or critical).
    pub prediction_severity: Severity,
    /// Severity of alarms for task parameters outside the training envelope.
    pub envelope_severity: Severity,
    /// Mean-rollout horizon k, ticks (`None`: rollouts off, `prediction-horizon-ticks = 0`).
    pub prediction_horizon_ticks: Option<usize>,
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
    /// Where session recordings go (None: no recording).
    pub record_dir: Option<std::path::PathBuf>,
}

pub(super) fn validate_monitor(m: &RawMonitor, period_ns: u64, p: &mut Problems) -> MonitorConfig {
    let k = |name: &str| format!("monitor.{name}");
    let threshold = m.threshold.map(|t| p.finite(&k("threshold"), t));
    let ticks_per_s = 1e9 / period_ns as f64;
    let mut severity = |key: &str, value: &str| match value {
        "warning" => Severity::Warning,
        "critical" => Severity::Critical,
        other => {
            p.add(
                k(key),
                format!("must be \"warning\" or \"critical\", got \"{other}\""),
            );
            Severity::Critical
        }
    };
    let detection_severity = severity("detection-severity", &m.detection_severity);
    let prediction_severity = severity("prediction-severity", &m.prediction_severity);
    let envelope_severity = severity("envelope-severity", &m.envelope_severity);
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
        group_cusum: m.group_cusum,
        rate_check: m.rate_check,
        drive_check: m.drive_check,
        contact_check_mm: p.within(&k("contact-check-mm"), m.contact_check_mm, 0.0, 10.0),
        contact_off_line_mm: p.within(&k("contact-off-line-mm"), m.contact_off_line_mm, 0.1, 50.0),
        lookahead_prediction: m.lookahead_prediction,
        prediction_severity,
        envelope_severity,
        prediction_horizon_ticks: Some(p.int_in(
            &k("prediction-horizon-ticks"),
            m.prediction_horizon_ticks,
            0,
            2000,
        ))
        .filter(|&k| k > 0),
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
        record_dir: (!m.record_dir.is_empty()).then(|| std::path::PathBuf::from(&m.record_dir)),
    }
}
