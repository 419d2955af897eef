//! `monitor replay RECORDING`: loads the recording, the model (`--model`, or the one a session
//! file names) and the configuration, runs [`crate::replay::replay`] and prints every alarm
//! decision as `monitor watch` would, then a summary.

use std::io::Write;
use std::path::{Path, PathBuf};

use sabir_daemon_kit::ConfigArgs;

use super::DaemonError;
use super::alarm_stream::alarm_payload;
use super::loaded_model::load_model;
use super::watch::describe_alarm;
use crate::replay::{ReplayError, ReplayOutputs, replay, session_model_path};

/// Runs `monitor replay`.
pub fn replay_command(
    recording: &Path,
    config: &ConfigArgs,
    model: Option<&Path>,
    threshold: Option<f64>,
    incident_dir: Option<PathBuf>,
    out: Option<PathBuf>,
) -> Result<(), DaemonError> {
    // The overrides are validated like the file's values (a NaN threshold is refused).
    let loaded = sabir_config::load_with_overrides(config.config.as_deref(), |raw| {
        if threshold.is_some() {
            raw.monitor.threshold = threshold;
        }
    })?;
    let rec = models::recording::read(recording).map_err(ReplayError::Read)?;
    let model_path = match model {
        Some(p) => p.to_owned(),
        None => session_model_path(&rec).ok_or_else(|| ReplayError::NoModel {
            path: recording.to_owned(),
        })?,
    };
    let model = load_model(&model_path)?;
    let outputs = ReplayOutputs {
        incident_dir,
        out,
        model_identity: model.identity.clone(),
        config_text: loaded.effective_toml(),
    };
    let period_ns = rec.period_ns.unwrap_or(loaded.config.clock.period_ns);
    let report = replay(
        recording,
        &rec,
        model.model,
        &loaded.config.monitor,
        &outputs,
    )?;
    let mut stdout = std::io::stdout().lock();
    // A reader that closed the pipe ends the listing; the files are written regardless.
    let _ = (|| -> std::io::Result<()> {
        writeln!(
            stdout,
            "replaying {} ({} states) with {}",
            recording.display(),
            report.states,
            model.identity
        )?;
        for a in &report.alarms {
            writeln!(stdout, "{}", describe_alarm(&alarm_payload(a, period_ns)))?;
        }
        let raised = report
            .alarms
            .iter()
            .filter(|a| a.state == sabir_protocol::AlarmState::Raised)
            .count();
        writeln!(
            stdout,
            "replayed: {} transitions scored, {} states invalid, {} plans, prediction {}; {} alarm decisions ({} raised)",
            report.scored,
            report.invalid,
            report.plans,
            if report.predicted {
                "on"
            } else {
                "off (no plans in the recording, or no lookahead predictor)"
            },
            report.alarms.len(),
            raised
        )?;
        for p in &report.incidents {
            writeln!(stdout, "incident file {}", p.display())?;
        }
        if let Some(p) = &report.out {
            writeln!(stdout, "replay written to {}", p.display())?;
        }
        Ok(())
    })();
    Ok(())
}
