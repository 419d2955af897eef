//! `[monitor]` as parsed.

use serde::{Deserialize, Serialize};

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
    /// Detection also by the model's per-group CUSUMs at their calibrated thresholds.
    pub group_cusum: bool,
    /// Detection also by the model's rate checks (each joint's encoder against its
    /// tachometer) at their calibrated thresholds.
    pub rate_check: bool,
    /// Detection also by the model's drive checks (each motor's current against its commanded
    /// voltage and its speed) at their calibrated thresholds.
    pub drive_check: bool,
    /// Detection also by the contact check: a depth estimate beyond this many mm before the
    /// insert phase, or with the tip off the planned insertion line (the needle in the tissue
    /// where it should not be, the sweep itself); 0 turns it off.
    pub contact_check_mm: f64,
    /// The contact check's distance of the tip from the planned insertion line, mm, beyond
    /// which the needle in the tissue is off its line.
    pub contact_off_line_mm: f64,
    /// Prediction with the model's lookahead predictor at its calibrated thresholds.
    pub lookahead_prediction: bool,
    /// Severity of prediction alarms: "warning" or "critical" (the delegator halts on critical
    /// by default).
    pub prediction_severity: String,
    /// Severity of the alarm for task parameters outside the model's training envelope:
    /// "warning" or "critical".
    pub envelope_severity: String,
    /// Mean-rollout prediction (the paper's method, an experiment): horizon k in ticks (0 turns
    /// it off).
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
    /// Directory of session recordings, one file per start ("" records none).
    pub record_dir: String,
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
            group_cusum: true,
            rate_check: true,
            drive_check: true,
            contact_check_mm: 0.05,
            contact_off_line_mm: 1.0,
            lookahead_prediction: true,
            prediction_severity: "critical".into(),
            envelope_severity: "warning".into(),
            prediction_horizon_ticks: 0,
            prediction_every_ticks: 100,
            prediction_threshold: None,
            recorder_seconds: 2.0,
            incident_post_seconds: 0.5,
            incident_dir: "incidents".into(),
            record_dir: String::new(),
        }
    }
}
