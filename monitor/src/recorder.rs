//! The flight recorder: a ring buffer of the last seconds of full state and per-variable scores
//! (preallocated; recording a tick copies two rows and allocates nothing), and incident files.
//!
//! When an alarm is raised the recorder waits `incident-post-seconds` more ticks, then copies the
//! ring (the seconds before the alarm and those after it) and hands it to a writer thread, which
//! writes one MCAP incident file (`models::recording` layout: `/state`, `/nll`, `/events`, and an
//! `incident` metadata record with the alarm, the model's identity and the configuration) to a
//! temporary name and renames it when complete. Only the hand-off allocates, once per alarm, off
//! the per-tick path; the file is written on the writer thread.

use std::collections::BTreeMap;
use std::path::PathBuf;

use models::Schema;
use models::recording::RecordingWriter;
use models::recording::log::LogLevel;
use sabir_protocol::{AlarmState, Severity};
use tracing::{info, warn};

use crate::resident;
use crate::scorer::AlarmEvent;

/// A pending incident: the alarm and the tick its file closes at.
#[derive(Debug, Clone, Copy)]
struct Pending {
    alarm: AlarmEvent,
    close_at: u64,
}

/// What the writer thread gets.
#[derive(Debug)]
pub struct IncidentSnapshot {
    /// The alarm.
    pub alarm: AlarmEvent,
    /// Ticks, oldest first.
    pub ticks: Vec<u64>,
    /// States, row-major.
    pub states: Vec<f64>,
    /// Scores per tick: total, smoothed, then per variable.
    pub scores: Vec<f64>,
    /// Wall-clock time (ns since the Unix epoch) when the snapshot was taken, at its newest
    /// tick: the incident file's times are anchored there.
    pub taken_unix_ns: u64,
}

/// The ring buffer and the incidents waiting to close.
pub struct FlightRecorder {
    width: usize,
    capacity: usize,
    ticks: Vec<u64>,
    states: Vec<f64>,
    scores: Vec<f64>,
    next: usize,
    filled: usize,
    post_ticks: u64,
    pending: Option<Pending>,
}

impl FlightRecorder {
    /// A recorder of `before + after` ticks of `width` variables.
    pub fn new(width: usize, before: usize, after: usize) -> Self {
        let capacity = (before + after).max(1);
        Self {
            width,
            capacity,
            // Resident now, not page by page on the 2 kHz path; only `filled` rows are read.
            ticks: resident::filled(capacity, u64::MAX),
            states: resident::filled(capacity * width, f64::NAN),
            scores: resident::filled(capacity * (width + 2), f64::NAN),
            next: 0,
            filled: 0,
            post_ticks: after as u64,
            pending: None,
        }
    }

    /// Records one tick. No allocation.
    pub fn record(&mut self, tick: u64, state: &[f64], total: f64, smoothed: f64, per_var: &[f64]) {
        let i = self.next;
        let w = self.width;
        self.ticks[i] = tick;
        self.states[i * w..(i + 1) * w].copy_from_slice(state);
        let s = &mut self.scores[i * (w + 2)..(i + 1) * (w + 2)];
        s[0] = total;
        s[1] = smoothed;
        s[2..].copy_from_slice(per_var);
        self.next = (self.next + 1) % self.capacity;
        self.filled = (self.filled + 1).min(self.capacity);
    }

    /// Notes an alarm; its incident closes `incident-post-seconds` later. While one is pending, a
    /// newer alarm joins it (one file per burst).
    pub fn alarm(&mut self, alarm: &AlarmEvent) {
        if self.pending.is_none() {
            self.pending = Some(Pending {
                alarm: *alarm,
                close_at: alarm.tick + self.post_ticks,
            });
        }
    }

    /// If the pending incident is due at `tick`, the snapshot to write (allocates, once).
    pub fn due(&mut self, tick: u64) -> Option<IncidentSnapshot> {
        let p = self.pending?;
        if tick < p.close_at {
            return None;
        }
        self.pending = None;
        let w = self.width;
        let mut snap = IncidentSnapshot {
            alarm: p.alarm,
            ticks: Vec::with_capacity(self.filled),
            states: Vec::with_capacity(self.filled * w),
            scores: Vec::with_capacity(self.filled * (w + 2)),
            taken_unix_ns: models::recording::unix_now_ns(),
        };
        let start = (self.next + self.capacity - self.filled) % self.capacity;
        for k in 0..self.filled {
            let i = (start + k) % self.capacity;
            snap.ticks.push(self.ticks[i]);
            snap.states
                .extend_from_slice(&self.states[i * w..(i + 1) * w]);
            snap.scores
                .extend_from_slice(&self.scores[i * (w + 2)..(i + 1) * (w + 2)]);
        }
        Some(snap)
    }
}

/// Everything an incident file records besides the samples.
#[derive(Debug, Clone)]
pub struct IncidentContext {
    /// Where files go.
    pub dir: PathBuf,
    /// The schema of the states.
    pub schema: Schema,
    /// Control period.
    pub period_ns: u64,
    /// Identity of the model (hash) and its file.
    pub model: String,
    /// The effective configuration (TOML).
    pub config: String,
}

/// Writes one incident file; returns its path.
pub fn write_incident(
    ctx: &IncidentContext,
    snap: &IncidentSnapshot,
) -> Result<PathBuf, models::recording::RecordingError> {
    let a = &snap.alarm;
    let name = format!("incident-{:?}-tick{}-{}.mcap", a.kind, a.tick, a.alarm_id).to_lowercase();
    let path = ctx.dir.join(name);
    // The directory may have been removed since start-up; recreate it rather than lose the file.
    std::fs::create_dir_all(&ctx.dir).map_err(|source| models::recording::RecordingError::Io {
        path: path.clone(),
        source,
    })?;
    let w = ctx.schema.len();
    let mut rec = RecordingWriter::create(&path, &ctx.schema, ctx.period_ns, true)?;
    if let Some(&newest) = snap.ticks.last() {
        rec.anchor_wall_clock(newest, snap.taken_unix_ns);
    }
    for (k, &tick) in snap.ticks.iter().enumerate() {
        rec.write_state(tick, &snap.states[k * w..(k + 1) * w])?;
        let s = &snap.scores[k * (w + 2)..(k + 1) * (w + 2)];
        rec.write_nll(tick, s[0], s[1], &s[2..])?;
    }
    let event = alarm_json(a, &ctx.schema);
    rec.write_event(a.tick, &event)?;
    write_alarm_log(&mut rec, a)?;
    let mut md = BTreeMap::new();
    md.insert("alarm".to_owned(), event.to_string());
    md.insert("model".to_owned(), ctx.model.clone());
    md.insert("config".to_owned(), ctx.config.clone());
    md.insert(
        "first_tick".to_owned(),
        snap.ticks.first().copied().unwrap_or(0).to_string(),
    );
    md.insert(
        "last_tick".to_owned(),
        snap.ticks.last().copied().unwrap_or(0).to_string(),
    );
    rec.write_metadata("incident", md)?;
    rec.finish()
}

/// An alarm as the JSON object recordings carry on `/events` (incident and session files):
/// its id, kind, severity, state, ticks, score and threshold, prediction fields, cause and
/// contributing variables by name.
pub fn alarm_json(a: &AlarmEvent, schema: &Schema) -> serde_json::Value {
    let contributors: Vec<serde_json::Value> = a.contributors[..a.contributor_count]
        .iter()
        .map(|(i, v)| {
            let name = schema
                .variables
                .get(*i as usize)
                .map_or("?", |s| s.name.as_str());
            serde_json::json!({"index": i, "name": name, "nll": v})
        })
        .collect();
    serde_json::json!({
        "type": "alarm",
        "alarm_id": a.alarm_id,
        "kind": format!("{:?}", a.kind),
        "severity": format!("{:?}", a.severity),
        "state": format!("{:?}", a.state),
        "tick": a.tick,
        "onset_tick": a.onset_tick,
        "score": a.score,
        "threshold": a.threshold,
        "horizon_ticks": a.horizon_ticks,
        "lead_time_s": a.lead_time_s,
        "cause": format!("{:?}", a.cause),
        "cause_described": a.cause.describe(),
        "contributors": contributors,
    })
}

/// Appends an alarm to a recording's `/log` channel: the line `monitor watch` prints, at its
/// [`LogLevel::for_alarm`], so a viewer's Log panel lists the alarms of a file as it lists a live
/// rig's (the bridge's Foxglove server sends the same shape).
pub fn write_alarm_log(
    w: &mut RecordingWriter,
    a: &AlarmEvent,
) -> Result<(), models::recording::RecordingError> {
    let line =
        crate::daemon::watch::describe_alarm(&crate::daemon::alarm_stream::alarm_payload(a, 0));
    let level = LogLevel::for_alarm(
        a.severity == Severity::Critical,
        a.state == AlarmState::Cleared,
    );
    w.write_log(a.tick, level, LOG_NAME, &line)
}

/// Who the alarms' log lines come from.
pub const LOG_NAME: &str = "sabir.monitor";

/// Removes `*.partial` files (recordings a killed writer never finished) from `dir`; returns how
/// many. Finished files are never touched: they only ever appear under their final name whole.
pub fn remove_partial_files(dir: &std::path::Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

/// Starts the incident writer thread: it first removes unfinished files of an earlier run, then
/// writes every snapshot handed to it (the scoring loop never waits on it, see
/// [`crate::mailbox::Mailbox`]), and stops when the mailbox is closed.
pub fn spawn_writer(
    ctx: IncidentContext,
) -> (
    std::sync::Arc<crate::mailbox::Mailbox<IncidentSnapshot>>,
    std::thread::JoinHandle<()>,
) {
    let tx = std::sync::Arc::new(crate::mailbox::Mailbox::<IncidentSnapshot>::new(4));
    let rx = std::sync::Arc::clone(&tx);
    let handle = std::thread::Builder::new()
        .name("incident-writer".into())
        .spawn(move || {
            if let Err(e) = std::fs::create_dir_all(&ctx.dir) {
                warn!(dir = %ctx.dir.display(), "cannot create the incident directory: {e}");
            }
            let removed = remove_partial_files(&ctx.dir);
            if removed > 0 {
                warn!(
                    dir = %ctx.dir.display(),
                    removed,
                    "removed incident files a previous monitor left unfinished (it was killed while writing)"
                );
            }
            while let Some(snap) = rx.take() {
                match write_incident(&ctx, &snap) {
                    Ok(path) => info!(path = %path.display(), ticks = snap.ticks.len(), "incident file written"),
                    Err(e) => warn!("incident file not written: {e}"),
                }
            }
        })
        .expect("the incident writer starts");
    (tx, handle)
}
