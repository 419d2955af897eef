//! Dataset directories: one MCAP recording per run (see `models::recording` for the channel
//! layout; these add the `/truth` channel and a `ground_truth` metadata record) and a
//! `manifest.json` that says how the set was made and which run carries which event where.
//!
//! `manifest.json`:
//!
//! ```json
//! { "format": 1, "seed": 7, "created_by": "models generate ...",
//!   "schema_hash": "…", "period_ns": 500000, "config": "<effective TOML>",
//!   "counts": { "normal": 400, "encoder": 2, "sweep": 2, "oow": 1 },
//!   "runs": [ { "file": "run-00000-normal.mcap", "kind": "normal", "seed": 123,
//!               "rows": 19876, "first_tick": 0, "onset_row": null, "end_row": null,
//!               "onset_tick": null, "motor": null, "completed": true }, … ] }
//! ```
//!
//! Rows `onset_row..end_row` of a run are its event's positive points; `onset_tick` is the tick
//! of `onset_row`. The manifest is written last and atomically, so a directory without one is
//! an interrupted generation, and every file it lists is complete.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use models::Trajectory;
use models::recording::{self, RecordingError, RecordingWriter};
use serde::{Deserialize, Serialize};

use crate::events::{LabeledRun, RunKind, TRUTH_NAMES};
use crate::sabir::sabir_schema;

/// Version of the manifest layout.
pub const MANIFEST_FORMAT: u32 = 1;

/// The manifest of a dataset directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Layout version ([`MANIFEST_FORMAT`]).
    pub format: u32,
    /// Seed the run specs were derived from.
    pub seed: u64,
    /// The command that made it.
    pub created_by: String,
    /// Schema hash of every recording, hex.
    pub schema_hash: String,
    /// Tick period, ns.
    pub period_ns: u64,
    /// The effective configuration the simulation ran with (TOML).
    pub config: String,
    /// Runs per kind.
    pub counts: BTreeMap<String, usize>,
    /// Every run.
    pub runs: Vec<RunEntry>,
}

/// One run of a manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEntry {
    /// Recording file, relative to the directory.
    pub file: String,
    /// What it contains.
    pub kind: RunKind,
    /// Its seed.
    pub seed: u64,
    /// Rows recorded.
    pub rows: usize,
    /// Tick of the first row.
    pub first_tick: u64,
    /// First positive row.
    pub onset_row: Option<usize>,
    /// First row after the event.
    pub end_row: Option<usize>,
    /// Tick of the onset row.
    pub onset_tick: Option<u64>,
    /// Motor of a plant fault.
    pub motor: Option<usize>,
    /// Whether the task completed.
    pub completed: bool,
}

/// Why a dataset directory could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum DatasetDirError {
    /// File system error.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The manifest is not valid JSON of the expected shape.
    #[error("{}: not a dataset manifest: {detail}", path.display())]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A recording could not be written or read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// A recording does not match its manifest entry or the SABiR schema.
    #[error("{}: {detail}", path.display())]
    Mismatch {
        /// The recording.
        path: PathBuf,
        /// What differs.
        detail: String,
    },
}

/// The file name of run `index`.
pub fn file_name(index: usize, kind: RunKind) -> String {
    format!("run-{index:05}-{}.mcap", kind.name())
}

/// Writes `run` as recording `index` of directory `dir`; returns its manifest entry.
pub fn write_run(
    dir: &Path,
    index: usize,
    run: &LabeledRun,
    period_ns: u64,
) -> Result<RunEntry, DatasetDirError> {
    let file = file_name(index, run.spec.kind);
    let path = dir.join(&file);
    let schema = sabir_schema();
    let mut w = RecordingWriter::create(&path, &schema, period_ns, false)?;
    w.add_truth_channel(&TRUTH_NAMES)?;
    for r in 0..run.trajectory.len() {
        let tick = run.first_tick + r as u64;
        w.write_state(tick, run.trajectory.row(r))?;
        w.write_truth(tick, &run.truth[r])?;
    }
    let entry = RunEntry {
        file,
        kind: run.spec.kind,
        seed: run.spec.seed,
        rows: run.trajectory.len(),
        first_tick: run.first_tick,
        onset_row: run.onset,
        end_row: run.end,
        onset_tick: run.onset.map(|o| run.first_tick + o as u64),
        motor: run.motor,
        completed: run.completed,
    };
    let mut md = BTreeMap::new();
    md.insert("kind".to_owned(), run.spec.kind.name().to_owned());
    md.insert("seed".to_owned(), run.spec.seed.to_string());
    let opt = |v: Option<usize>| v.map_or_else(|| "none".to_owned(), |v| v.to_string());
    md.insert("onset_row".to_owned(), opt(run.onset));
    md.insert("end_row".to_owned(), opt(run.end));
    md.insert("motor".to_owned(), opt(run.motor));
    md.insert("completed".to_owned(), run.completed.to_string());
    w.write_metadata("ground_truth", md)?;
    w.finish()?;
    Ok(entry)
}

/// Writes the manifest atomically (temporary file, then rename).
pub fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<(), DatasetDirError> {
    let path = dir.join("manifest.json");
    let tmp = dir.join("manifest.json.partial");
    let io = |source| DatasetDirError::Io {
        path: path.clone(),
        source,
    };
    let body = serde_json::to_vec_pretty(manifest).expect("a manifest serializes");
    std::fs::write(&tmp, body).map_err(io)?;
    std::fs::rename(&tmp, &path).map_err(io)
}

/// Reads `dir/manifest.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, DatasetDirError> {
    let path = dir.join("manifest.json");
    let bytes = std::fs::read(&path).map_err(|source| DatasetDirError::Io {
        path: path.clone(),
        source,
    })?;
    let m: Manifest = serde_json::from_slice(&bytes).map_err(|e| DatasetDirError::Manifest {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    if m.format != MANIFEST_FORMAT {
        return Err(DatasetDirError::Manifest {
            path,
            detail: format!(
                "format {} where this build reads {MANIFEST_FORMAT}",
                m.format
            ),
        });
    }
    let hash = format!("{:016x}", sabir_schema().hash());
    if m.schema_hash != hash {
        return Err(DatasetDirError::Manifest {
            path,
            detail: format!(
                "schema {} where this build has {hash}: recorded by another version",
                m.schema_hash
            ),
        });
    }
    Ok(m)
}

/// Reads one run of `dir`, checking it against the schema and its manifest entry.
pub fn read_run(dir: &Path, entry: &RunEntry) -> Result<Trajectory, DatasetDirError> {
    let path = dir.join(&entry.file);
    let rec = recording::read(&path)?;
    let mismatch = |detail: String| DatasetDirError::Mismatch {
        path: path.clone(),
        detail,
    };
    let schema = sabir_schema();
    if rec.schema != schema {
        return Err(mismatch(format!(
            "schema {:016x} is not this build's {:016x}",
            rec.schema.hash(),
            schema.hash()
        )));
    }
    if let Some((row, variable)) = rec.states.first_non_finite() {
        return Err(mismatch(format!(
            "non-finite value at row {row}, variable {variable}: not usable as training data"
        )));
    }
    if rec.states.len() != entry.rows {
        return Err(mismatch(format!(
            "{} rows where the manifest says {}",
            rec.states.len(),
            entry.rows
        )));
    }
    Ok(rec.states)
}

/// Which part of a directory's runs a role gets: a deterministic split by position in the
/// manifest so that training, tree pruning and held-out evaluation never share a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Positions `i % 10` in 0..=7, and every event run.
    Train,
    /// Normal runs at `i % 10 == 8` (tree pruning).
    Validation,
    /// Normal runs at `i % 10 == 9` (held-out r² and the threshold; never an event).
    HeldOut,
}

impl Split {
    /// The part the run at manifest position `i` belongs to.
    pub fn of(i: usize, kind: RunKind) -> Split {
        match (kind, i % 10) {
            (RunKind::Normal, 8) => Split::Validation,
            (RunKind::Normal, 9) => Split::HeldOut,
            _ => Split::Train,
        }
    }
}

/// The runs of `manifest` in part `which`: (manifest position, entry).
pub fn runs_in(manifest: &Manifest, which: Split) -> Vec<(usize, &RunEntry)> {
    manifest
        .runs
        .iter()
        .enumerate()
        .filter(|(i, e)| Split::of(*i, e.kind) == which)
        .collect()
}
