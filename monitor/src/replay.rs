//! `monitor replay`: a recording run through the daemon's own scoring path
//! ([`crate::analysis::Analysis`]): the same scorer, smoothing, explanation, envelope check,
//! lookahead predictor (when the recording holds the plans: session files do, `models generate`
//! datasets do not) and flight recorder, so the alarms and incident files are the ones the
//! daemon would have produced on that input. What only a live daemon sees (stale input,
//! overload, samples of another protocol, foreign publishers) is not in a recording and is not
//! replayed.

use std::path::{Path, PathBuf};

use models::DbnModel;
use models::recording::{Recording, RecordingError, RecordingWriter};
use sabir_config::MonitorConfig;
use sabir_protocol::PlannedMotion;

use crate::analysis::{Analysis, AnalysisError};
use crate::recorder::{IncidentContext, alarm_json, write_incident};
use crate::scorer::AlarmEvent;
use crate::session_record::{PlanEventError, plan_from_json, plan_json};

/// The tick period of recordings that did not store one (all were made at 2 kHz).
const LEGACY_PERIOD_NS: u64 = 500_000;

/// Why a replay failed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording cannot be read.
    #[error("cannot replay: {0}")]
    Read(RecordingError),
    /// No `--model` was given and the recording names none (only session files do).
    #[error(
        "{}: the recording names no model (only session files of `monitor run` do): give --model FILE",
        path.display()
    )]
    NoModel {
        /// The recording.
        path: PathBuf,
    },
    /// The recording's variables are not the model's.
    #[error(
        "{}: its {recording} state variables are not the {model} the model describes (another robot or protocol version)",
        path.display()
    )]
    Schema {
        /// The recording.
        path: PathBuf,
        /// Variables in the recording.
        recording: usize,
        /// Variables of the model.
        model: usize,
    },
    /// A plan event of the recording cannot be read.
    #[error("{}: {source}", path.display())]
    Plan {
        /// The recording.
        path: PathBuf,
        /// What is wrong with the event.
        source: PlanEventError,
    },
    /// The model cannot be armed as configured.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// An output file (incident or `--out`) could not be written.
    #[error(transparent)]
    Output(#[from] RecordingError),
}

/// What the replay writes besides its report.
#[derive(Debug, Clone, Default)]
pub struct ReplayOutputs {
    /// Where incident files go (none if `None`).
    pub incident_dir: Option<PathBuf>,
    /// A recording of the replay (states, scores, plans and alarms, the session layout).
    pub out: Option<PathBuf>,
    /// The model's identity, for the files' metadata.
    pub model_identity: String,
    /// The effective configuration (TOML), for the files' metadata.
    pub config_text: String,
}

/// What a replay did.
#[derive(Debug, Clone, Default)]
pub struct ReplayReport {
    /// States in the recording.
    pub states: usize,
    /// Transitions scored.
    pub scored: u64,
    /// States refused as invalid.
    pub invalid: u64,
    /// Plans put in force.
    pub plans: usize,
    /// Whether the lookahead predictor ran (the model has one, prediction is on and the
    /// recording holds plans).
    pub predicted: bool,
    /// Every alarm decision (raised, updated, cleared), in order.
    pub alarms: Vec<AlarmEvent>,
    /// Per scored tick: (tick, NLL, smoothed NLL).
    pub nll: Vec<(u64, f64, f64)>,
    /// Incident files written.
    pub incidents: Vec<PathBuf>,
    /// The `--out` recording, if written.
    pub out: Option<PathBuf>,
}

/// The model file a session recording was made with, as its metadata names it.
pub fn session_model_path(rec: &Recording) -> Option<PathBuf> {
    rec.metadata
        .get("session")
        .and_then(|md| md.get("model_path"))
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
}

/// The plans of a recording, in order, with the tick each is in force from.
pub fn plans_of(path: &Path, rec: &Recording) -> Result<Vec<(u64, PlannedMotion)>, ReplayError> {
    rec.events
        .iter()
        .filter(|e| e["type"] == "plan")
        .map(|e| {
            plan_from_json(e).map_err(|source| ReplayError::Plan {
                path: path.to_owned(),
                source,
            })
        })
        .collect()
}

/// Replays recording `rec` (read from `path`) with `model` under `config`.
pub fn replay(
    path: &Path,
    rec: &Recording,
    model: DbnModel,
    config: &MonitorConfig,
    outputs: &ReplayOutputs,
) -> Result<ReplayReport, ReplayError> {
    if rec.schema.variables != model.schema.variables {
        return Err(ReplayError::Schema {
            path: path.to_owned(),
            recording: rec.schema.len(),
            model: model.schema.len(),
        });
    }
    let period_ns = rec.period_ns.unwrap_or(LEGACY_PERIOD_NS);
    let plans = plans_of(path, rec)?;
    let schema = model.schema.clone();
    let mut analysis = Analysis::new(model, config, period_ns, 1, outputs.incident_dir.is_some())?;
    let incident_ctx = outputs.incident_dir.as_ref().map(|dir| IncidentContext {
        dir: dir.clone(),
        schema: schema.clone(),
        period_ns,
        model: outputs.model_identity.clone(),
        config: outputs.config_text.clone(),
    });
    let mut out = match &outputs.out {
        Some(p) => Some(RecordingWriter::create(p, &schema, period_ns, true)?),
        None => None,
    };
    let mut report = ReplayReport {
        states: rec.ticks.len(),
        predicted: analysis.predicts() && !plans.is_empty(),
        ..ReplayReport::default()
    };
    let held: std::collections::BTreeSet<u64> = rec
        .events
        .iter()
        .filter(|e| e["type"] == crate::session_record::HELD_COMMAND_EVENT)
        .filter_map(|e| e["tick"].as_u64())
        .collect();
    let mut next_plan = 0;
    for (k, &tick) in rec.ticks.iter().enumerate() {
        while next_plan < plans.len() && plans[next_plan].0 <= tick {
            let (from, plan) = plans[next_plan];
            analysis.set_plan(plan);
            if let Some(w) = out.as_mut() {
                w.write_event(from, &plan_json(&plan))?;
            }
            report.plans += 1;
            next_plan += 1;
        }
        let state = rec.states.row(k);
        if held.contains(&tick) {
            analysis.note_held_command();
            if let Some(w) = out.as_mut() {
                w.write_event(tick, &crate::session_record::held_command_json())?;
            }
        }
        let step = analysis.step(tick, state);
        if let Some(nll) = step.nll {
            report.nll.push((tick, nll, step.smoothed));
        }
        if let Some(w) = out.as_mut() {
            w.write_state(tick, state)?;
            w.write_nll(
                tick,
                step.nll.unwrap_or(f64::NAN),
                step.smoothed,
                analysis.scorer().per_variable(),
            )?;
        }
        for e in step.alarms.iter().flatten() {
            if let Some(w) = out.as_mut() {
                w.write_event(e.tick, &alarm_json(e, &schema))?;
                crate::recorder::write_alarm_log(w, e)?;
            }
            report.alarms.push(*e);
        }
        if let (Some(snap), Some(ctx)) = (step.incident, &incident_ctx) {
            report.incidents.push(write_incident(ctx, &snap)?);
        }
    }
    if let (Some(snap), Some(ctx)) = (analysis.finish(), &incident_ctx) {
        report.incidents.push(write_incident(ctx, &snap)?);
    }
    let c = analysis.scorer().counters();
    report.scored = report.nll.len() as u64;
    report.invalid = c.invalid;
    if let Some(mut w) = out {
        let mut md = std::collections::BTreeMap::new();
        md.insert("replay_of".to_owned(), path.display().to_string());
        md.insert("model".to_owned(), outputs.model_identity.clone());
        md.insert("config".to_owned(), outputs.config_text.clone());
        w.write_metadata("replay", md)?;
        report.out = Some(w.finish()?);
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use models::{Group, Schema, VariableSpec};

    fn schema(names: &[&str]) -> Schema {
        Schema::new(
            names
                .iter()
                .map(|n| VariableSpec {
                    name: (*n).into(),
                    group: Group::Hardware,
                    unit: "1".into(),
                })
                .collect(),
        )
    }

    #[test]
    fn a_recording_of_other_variables_than_the_models_is_refused() {
        let model_schema = schema(&["x"]);
        let mut data = models::Dataset::new(model_schema);
        let mut t = models::Trajectory::new(1);
        for i in 0..300 {
            t.push(&[(i as f64 * 0.1).sin()]).unwrap();
        }
        data.trajectories.push(t);
        let model = DbnModel::train(
            &data,
            models::ModelKind::Hs,
            &models::SearchSettings::default(),
        )
        .unwrap();
        let rec = Recording {
            schema: schema(&["x", "y"]),
            period_ns: Some(LEGACY_PERIOD_NS),
            ticks: vec![1],
            states: models::Trajectory::from_raw(2, vec![0.0, 0.0]).unwrap(),
            nll: Vec::new(),
            events: Vec::new(),
            logs: Vec::new(),
            metadata: Default::default(),
            truth_names: Vec::new(),
            truth: Vec::new(),
        };
        let config = sabir_config::load_or_default(None).unwrap().config.monitor;
        let err = replay(
            Path::new("r.mcap"),
            &rec,
            model,
            &config,
            &ReplayOutputs::default(),
        )
        .unwrap_err();
        assert!(
            matches!(
                err,
                ReplayError::Schema {
                    recording: 2,
                    model: 1,
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("r.mcap"));
    }

    /// A replay leaves out of the drive checks the states the live monitor was told followed a
    /// held command (the recording's `held_command` events), as the live monitor did.
    #[test]
    fn held_command_events_keep_the_drive_checks_as_they_were_live() {
        use models::relation_check::{
            CalibratedRelation, FittedRelation, Relation, RelationCheck, RelationInput,
        };
        // x(t) = 0.9 x(t−1) + noise, and ten states that break it by ten deviations each.
        let mut s = 0x2545_F491_4F6C_DD1Du64;
        let mut noise = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut x = 0.0;
        let mut values = Vec::new();
        for t in 1..=500u64 {
            x = 0.9 * x + 0.1 * noise() + if (200..210).contains(&t) { 1.0 } else { 0.0 };
            values.push(x);
        }
        let mut data = models::Dataset::new(schema(&["x"]));
        data.trajectories
            .push(models::Trajectory::from_raw(1, values[..150].to_vec()).unwrap());
        let mut model = DbnModel::train(
            &data,
            models::ModelKind::Hs,
            &models::SearchSettings::default(),
        )
        .unwrap();
        model.tick_period_ns = LEGACY_PERIOD_NS;
        let mut config = sabir_config::load_or_default(None).unwrap().config.monitor;
        // The smoothed NLL out of the way: the drive check decides.
        config.threshold = Some(1e9);
        model.calibration = Some(models::calibration::Calibration {
            threshold: 1e9,
            beta: 0.01,
            bound_holds: false,
            window: config.window,
            runs: 1,
            maxima: vec![1e9],
            source: "test".into(),
            tail: None,
        });
        model.relation_check = Some(RelationCheck {
            relations: vec![CalibratedRelation {
                fitted: FittedRelation {
                    relation: Relation {
                        name: "x".into(),
                        tag: sabir_protocol::Cause::MotorFront2 as u32,
                        target: 0,
                        inputs: vec![RelationInput {
                            variable: 0,
                            lag: 1,
                        }],
                    },
                    coefficients: vec![0.9, 0.0],
                    sigma: 0.1 / 12f64.sqrt(),
                    rows: 1000,
                },
                largest_normal: 0.7,
                threshold: 1.0,
            }],
            window: 50,
            guard: 1.5,
            calibration_runs: 20,
        });
        let recording = |events: Vec<serde_json::Value>| Recording {
            schema: schema(&["x"]),
            period_ns: Some(LEGACY_PERIOD_NS),
            ticks: (1..=500).collect(),
            states: models::Trajectory::from_raw(1, values.clone()).unwrap(),
            nll: Vec::new(),
            events,
            logs: Vec::new(),
            metadata: Default::default(),
            truth_names: Vec::new(),
            truth: Vec::new(),
        };
        let detections = |rec: &Recording| {
            replay(
                Path::new("r.mcap"),
                rec,
                model.clone(),
                &config,
                &ReplayOutputs::default(),
            )
            .unwrap()
            .alarms
            .iter()
            .filter(|a| a.kind == sabir_protocol::AlarmKind::Detection)
            .count()
        };
        assert!(
            detections(&recording(Vec::new())) > 0,
            "untold, the relation breaks"
        );
        let held: Vec<serde_json::Value> = (200..210u64)
            .map(|t| serde_json::json!({"type": crate::session_record::HELD_COMMAND_EVENT, "tick": t}))
            .collect();
        assert_eq!(detections(&recording(held)), 0, "the held states left out");
    }

    #[test]
    fn a_plan_event_that_does_not_read_is_named_with_its_tick() {
        let rec = Recording {
            schema: schema(&["x"]),
            period_ns: None,
            ticks: Vec::new(),
            states: models::Trajectory::new(1),
            nll: Vec::new(),
            events: vec![serde_json::json!({"type": "plan", "tick": 42, "task_id": 1})],
            logs: Vec::new(),
            metadata: Default::default(),
            truth_names: Vec::new(),
            truth: Vec::new(),
        };
        let err = plans_of(Path::new("s.mcap"), &rec).unwrap_err();
        assert!(
            err.to_string().contains("s.mcap") && err.to_string().contains("tick 42"),
            "{err}"
        );
    }
}
