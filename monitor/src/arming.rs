//! Whether the monitor may start: it must be able to raise an alarm, with a threshold that means
//! what the model's calibration says (its smoothing window, its tick period). The monitor refuses
//! to start otherwise (exit code 3): it fails closed.

use models::DbnModel;
use sabir_config::MonitorConfig;

/// Why a scorer could not be armed: it would run without being able to raise an alarm, or
/// with a threshold that means something else than the model's calibration. The monitor refuses
/// to start on any of these (exit code 3).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScorerError {
    /// The model file has no calibration (`models train --uncalibrated`).
    #[error(
        "the model is not calibrated: it has no detection threshold (train it with held-out runs; `models train` without --uncalibrated)"
    )]
    NotCalibrated,
    /// The threshold in force is not a finite number.
    #[error("the detection threshold {0} is not a finite number: no alarm could ever be raised")]
    ThresholdNotFinite(f64),
    /// The configured smoothing window is not the one the threshold was calibrated with.
    #[error(
        "monitor.window is {configured} but the model was calibrated with a window of {calibrated}: its threshold would mean something else"
    )]
    WindowMismatch {
        /// `monitor.window`.
        configured: usize,
        /// The calibration's window.
        calibrated: usize,
    },
    /// The configured tick period is not the one the model was trained at.
    #[error(
        "clock.period-us is {} but the model was trained at {} us per tick: its dynamics do not apply",
        configured_ns / 1000,
        trained_ns / 1000
    )]
    PeriodMismatch {
        /// `clock.period-us`, ns.
        configured_ns: u64,
        /// The model's tick period, ns.
        trained_ns: u64,
    },
}

/// Decides whether `model` with `config` at `period_ns` can be armed, and with which threshold:
/// a calibrated model, a finite threshold (the configured override or the calibrated one), the
/// calibration's window and the model's tick period.
pub fn arming_threshold(
    model: &DbnModel,
    config: &MonitorConfig,
    period_ns: u64,
) -> Result<f64, ScorerError> {
    let calibration = model
        .calibration
        .as_ref()
        .ok_or(ScorerError::NotCalibrated)?;
    if calibration.window != config.window {
        return Err(ScorerError::WindowMismatch {
            configured: config.window,
            calibrated: calibration.window,
        });
    }
    if model.tick_period_ns != period_ns {
        return Err(ScorerError::PeriodMismatch {
            configured_ns: period_ns,
            trained_ns: model.tick_period_ns,
        });
    }
    let threshold = config.threshold.unwrap_or(calibration.threshold);
    if !threshold.is_finite() {
        return Err(ScorerError::ThresholdNotFinite(threshold));
    }
    Ok(threshold)
}
