//! Session recordings: every state the monitor scored, its scores, the plans it was given and
//! the alarms it decided, for the whole run, as one MCAP file (`models::recording` layout:
//! `/state`, `/nll`, `/events` with `{"type": "plan", …}` and `{"type": "alarm", …}` objects, and
//! a `session` metadata record with the model's identity and the configuration).
//! `monitor replay` reads them back through the same scoring path ([`crate::analysis`]).
//!
//! The real-time side fills preallocated chunks of [`CHUNK_TICKS`] ticks and hands each full one
//! to a writer thread, which writes it and gives it back; after start-up nothing allocates.
//! When the writer falls behind and no empty chunk is left, ticks are dropped and counted (the
//! file's metadata says how many), never waited for.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use models::Schema;
use models::recording::{RecordingError, RecordingWriter};
use sabir_protocol::{MessageHeader, POSE_DIM, PayloadKind, PlannedMotion};
use tracing::{info, warn};

use crate::mailbox::Mailbox;
use crate::recorder::alarm_json;
use crate::resident;
use crate::scorer::AlarmEvent;

/// The `type` of the event that marks a state whose plant held an earlier motor command.
pub const HELD_COMMAND_EVENT: &str = "held_command";

/// Ticks per chunk (half a second at 2 kHz).
pub const CHUNK_TICKS: usize = 1000;
/// Chunks in the pool: the writer may fall this many chunks (seconds at 2 kHz) behind.
const POOL: usize = 8;
/// Alarms and plans a chunk holds; more in one chunk are dropped and counted.
const CHUNK_EVENTS: usize = 256;

/// Something that happened at a tick besides the state: a plan put in force, an alarm decided.
#[derive(Debug, Clone, Copy)]
enum Event {
    Plan(u64, PlannedMotion),
    Alarm(AlarmEvent),
    /// The plant held an earlier motor command over the period before this tick's state.
    HeldCommand(u64),
}

/// A chunk of ticks, reused.
struct Chunk {
    width: usize,
    ticks: Vec<u64>,
    states: Vec<f64>,
    /// Per tick: total, smoothed, then per variable.
    scores: Vec<f64>,
    events: Vec<Event>,
    /// Wall clock (Unix ns) at the first tick.
    first_unix_ns: u64,
}

impl Chunk {
    fn new(width: usize) -> Self {
        Self {
            width,
            // Resident now: a chunk's first use must not fault its pages in on the 2 kHz path.
            ticks: resident::reserved(CHUNK_TICKS, u64::MAX),
            states: resident::reserved(CHUNK_TICKS * width, f64::NAN),
            scores: resident::reserved(CHUNK_TICKS * (width + 2), f64::NAN),
            events: Vec::with_capacity(CHUNK_EVENTS),
            first_unix_ns: 0,
        }
    }

    fn is_full(&self) -> bool {
        self.ticks.len() == CHUNK_TICKS
    }

    fn clear(&mut self) {
        self.ticks.clear();
        self.states.clear();
        self.scores.clear();
        self.events.clear();
    }
}

/// The real-time side of a session recording.
pub struct SessionRecorder {
    current: Option<Chunk>,
    /// A full chunk the writer's mailbox did not take yet.
    unsent: Option<Chunk>,
    full: Arc<Mailbox<Chunk>>,
    empty: Arc<Mailbox<Chunk>>,
    dropped_ticks: Arc<AtomicU64>,
    dropped_events: Arc<AtomicU64>,
    writer: Option<std::thread::JoinHandle<Result<PathBuf, RecordingError>>>,
    path: PathBuf,
}

/// What a session file records besides the samples.
#[derive(Debug, Clone)]
pub struct SessionContext {
    /// The schema of the states.
    pub schema: Schema,
    /// Control period, ns.
    pub period_ns: u64,
    /// Identity of the model (its path and hash).
    pub model: String,
    /// The model file's path, for `monitor replay` without `--model`.
    pub model_path: PathBuf,
    /// The effective configuration (TOML).
    pub config: String,
}

impl SessionRecorder {
    /// Starts a session file in `dir` (`session-<unix seconds>-<pid>.mcap`; the directory is
    /// created) and its writer thread. Refused when the file cannot be created.
    pub fn start(dir: &Path, ctx: SessionContext) -> Result<Self, RecordingError> {
        std::fs::create_dir_all(dir).map_err(|source| RecordingError::Io {
            path: dir.to_owned(),
            source,
        })?;
        let name = format!(
            "session-{}-{}.mcap",
            models::recording::unix_now_ns() / 1_000_000_000,
            std::process::id()
        );
        let path = dir.join(name);
        let writer = RecordingWriter::create(&path, &ctx.schema, ctx.period_ns, true)?;
        let width = ctx.schema.len();
        let full = Arc::new(Mailbox::new(POOL));
        let empty = Arc::new(Mailbox::new(POOL));
        for _ in 1..POOL {
            empty.put(Chunk::new(width));
        }
        let dropped_ticks = Arc::new(AtomicU64::new(0));
        let dropped_events = Arc::new(AtomicU64::new(0));
        let handle = {
            let (full, empty) = (Arc::clone(&full), Arc::clone(&empty));
            let (dt, de) = (Arc::clone(&dropped_ticks), Arc::clone(&dropped_events));
            std::thread::Builder::new()
                .name("session-writer".into())
                .spawn(move || write_session(writer, &ctx, &full, &empty, &dt, &de))
                .map_err(|source| RecordingError::Io {
                    path: path.clone(),
                    source,
                })?
        };
        Ok(Self {
            current: Some(Chunk::new(width)),
            unsent: None,
            full,
            empty,
            dropped_ticks,
            dropped_events,
            writer: Some(handle),
            path,
        })
    }

    /// The file being written (under this name once finished).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Hands a full chunk over if one waits; takes an empty one if none is in use.
    fn flow(&mut self) {
        if let Some(chunk) = self.unsent.take()
            && let Err(chunk) = self.full.try_put(chunk)
        {
            self.unsent = Some(chunk);
        }
        if self.current.is_none() {
            self.current = self.empty.try_take();
        }
    }

    /// Records the state of `tick` and its scores. No allocation.
    pub fn record(&mut self, tick: u64, state: &[f64], total: f64, smoothed: f64, per_var: &[f64]) {
        self.flow();
        // A full chunk that found the unsent slot taken waits here for it; it never grows.
        if self.unsent.is_none() && self.current.as_ref().is_some_and(Chunk::is_full) {
            self.unsent = self.current.take();
            self.flow();
        }
        let Some(c) = self.current.as_mut().filter(|c| !c.is_full()) else {
            self.dropped_ticks.fetch_add(1, Ordering::Relaxed);
            return;
        };
        if c.ticks.is_empty() {
            c.first_unix_ns = models::recording::unix_now_ns();
        }
        debug_assert_eq!(state.len(), c.width);
        c.ticks.push(tick);
        c.states.extend_from_slice(state);
        c.scores.push(total);
        c.scores.push(smoothed);
        c.scores.extend_from_slice(per_var);
        if c.is_full() && self.unsent.is_none() {
            self.unsent = self.current.take();
            self.flow();
        }
    }

    fn event(&mut self, e: Event) {
        match self.current.as_mut() {
            Some(c) if c.events.len() < CHUNK_EVENTS => c.events.push(e),
            _ => {
                self.dropped_events.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Records `plan`, in force from `from_tick` on. No allocation.
    pub fn plan(&mut self, from_tick: u64, plan: &PlannedMotion) {
        self.event(Event::Plan(from_tick, *plan));
    }

    /// Records that the plant held an earlier motor command over the period before `tick`'s
    /// state (a late command: `monitor replay` tells the drive checks the same). No allocation.
    pub fn held_command(&mut self, tick: u64) {
        self.event(Event::HeldCommand(tick));
    }

    /// Records an alarm decision. No allocation.
    pub fn alarm(&mut self, alarm: &AlarmEvent) {
        self.event(Event::Alarm(*alarm));
    }

    /// Writes what is left and finishes the file (waits for the writer: call it when stopping).
    pub fn finish(mut self) -> Result<PathBuf, RecordingError> {
        // Whatever is unsent goes first, then the current chunk; the mailbox has room for the
        // whole pool, so the worker-side put keeps both.
        for chunk in [self.unsent.take(), self.current.take()]
            .into_iter()
            .flatten()
        {
            if !chunk.ticks.is_empty() || !chunk.events.is_empty() {
                self.full.put(chunk);
            }
        }
        self.full.close();
        let handle = self.writer.take().expect("the writer runs until finish");
        handle.join().unwrap_or_else(|_| {
            Err(RecordingError::Format {
                path: self.path.clone(),
                detail: "the session writer panicked".into(),
            })
        })
    }
}

/// The writer thread: writes every chunk handed over and gives it back, then the metadata.
fn write_session(
    mut w: RecordingWriter,
    ctx: &SessionContext,
    full: &Mailbox<Chunk>,
    empty: &Mailbox<Chunk>,
    dropped_ticks: &AtomicU64,
    dropped_events: &AtomicU64,
) -> Result<PathBuf, RecordingError> {
    let mut anchored = false;
    let mut written = 0u64;
    let mut failure = None;
    while let Some(mut chunk) = full.take() {
        if failure.is_none()
            && let Err(e) = write_chunk(&mut w, ctx, &chunk, &mut anchored)
        {
            // Keep taking chunks (the real-time side must get them back), write no more.
            warn!("session recording stopped: {e}");
            failure = Some(e);
        }
        written += chunk.ticks.len() as u64;
        chunk.clear();
        empty.put(chunk);
    }
    if let Some(e) = failure {
        return Err(e);
    }
    let ticks_dropped = dropped_ticks.load(Ordering::Relaxed);
    let events_dropped = dropped_events.load(Ordering::Relaxed);
    if ticks_dropped > 0 || events_dropped > 0 {
        warn!(
            ticks_dropped,
            events_dropped, "the session writer fell behind: not everything was recorded"
        );
    }
    let mut md = BTreeMap::new();
    md.insert("model".to_owned(), ctx.model.clone());
    md.insert(
        "model_path".to_owned(),
        ctx.model_path.display().to_string(),
    );
    md.insert("config".to_owned(), ctx.config.clone());
    md.insert("ticks".to_owned(), written.to_string());
    md.insert("dropped_ticks".to_owned(), ticks_dropped.to_string());
    md.insert("dropped_events".to_owned(), events_dropped.to_string());
    w.write_metadata("session", md)?;
    let path = w.finish()?;
    info!(path = %path.display(), ticks = written, "session recording written");
    Ok(path)
}

fn write_chunk(
    w: &mut RecordingWriter,
    ctx: &SessionContext,
    chunk: &Chunk,
    anchored: &mut bool,
) -> Result<(), RecordingError> {
    let width = chunk.width;
    if !*anchored && let Some(&first) = chunk.ticks.first() {
        w.anchor_wall_clock(first, chunk.first_unix_ns);
        *anchored = true;
    }
    for (k, &tick) in chunk.ticks.iter().enumerate() {
        w.write_state(tick, &chunk.states[k * width..(k + 1) * width])?;
        let s = &chunk.scores[k * (width + 2)..(k + 1) * (width + 2)];
        w.write_nll(tick, s[0], s[1], &s[2..])?;
    }
    for e in &chunk.events {
        match e {
            Event::Plan(from_tick, p) => w.write_event(*from_tick, &plan_json(p))?,
            Event::Alarm(a) => {
                w.write_event(a.tick, &alarm_json(a, &ctx.schema))?;
                crate::recorder::write_alarm_log(w, a)?;
            }
            Event::HeldCommand(tick) => w.write_event(*tick, &held_command_json())?,
        }
    }
    Ok(())
}

/// The event marking a state whose plant held an earlier motor command (`"type":
/// "held_command"`; the event's `tick` is the state's).
pub fn held_command_json() -> serde_json::Value {
    serde_json::json!({ "type": HELD_COMMAND_EVENT })
}

/// A plan as the JSON object session files carry (`"type": "plan"`; the event's `tick` is the
/// first tick it was in force at).
pub fn plan_json(p: &PlannedMotion) -> serde_json::Value {
    serde_json::json!({
        "type": "plan",
        "published_tick": p.header.tick,
        "task_id": p.task_id,
        "motion_index": p.motion_index,
        "motion_kind": p.motion_kind,
        "start_tick": p.start_tick,
        "start_pose": p.start_pose,
        "end_pose": p.end_pose,
        "max_speed": p.max_speed,
        "max_accel": p.max_accel,
        "max_angular_speed": p.max_angular_speed,
        "duration_s": p.duration_s,
    })
}

/// Why a plan event of a recording cannot be read back.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("plan event at tick {tick}: field `{field}` is missing or not a number")]
pub struct PlanEventError {
    /// The event's tick (0 if it has none).
    pub tick: u64,
    /// The field.
    pub field: &'static str,
}

/// A plan event of a session file read back: the tick it is in force from, and the plan.
pub fn plan_from_json(v: &serde_json::Value) -> Result<(u64, PlannedMotion), PlanEventError> {
    let tick = v["tick"].as_u64().unwrap_or(0);
    let err = |field| PlanEventError { tick, field };
    let u = |field: &'static str| v[field].as_u64().ok_or_else(|| err(field));
    let f = |field: &'static str| v[field].as_f64().ok_or_else(|| err(field));
    let pose = |field: &'static str| -> Result<[f64; POSE_DIM], PlanEventError> {
        let a = v[field].as_array().ok_or_else(|| err(field))?;
        if a.len() != POSE_DIM {
            return Err(err(field));
        }
        let mut out = [0.0; POSE_DIM];
        for (o, x) in out.iter_mut().zip(a) {
            *o = x.as_f64().ok_or_else(|| err(field))?;
        }
        Ok(out)
    };
    let plan = PlannedMotion {
        header: MessageHeader::new(PayloadKind::Plan, u("published_tick")?, 0, 0),
        task_id: u("task_id")?,
        motion_index: u("motion_index")? as u32,
        motion_kind: u("motion_kind")? as u32,
        start_tick: u("start_tick")?,
        start_pose: pose("start_pose")?,
        end_pose: pose("end_pose")?,
        max_speed: f("max_speed")?,
        max_accel: f("max_accel")?,
        max_angular_speed: f("max_angular_speed")?,
        duration_s: f("duration_s")?,
    };
    Ok((tick, plan))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_survives_its_json_exactly() {
        let p = PlannedMotion {
            header: MessageHeader::new(PayloadKind::Plan, 77, 0, 0),
            task_id: 3,
            motion_index: 1,
            motion_kind: 2,
            start_tick: 80,
            start_pose: [0.1, -0.2, 1.0 / 3.0, 4.5e-7, 0.0],
            end_pose: [95.0, 1.25, -3.0, 0.05, -0.07],
            max_speed: 5.0,
            max_accel: 50.0,
            max_angular_speed: 0.2,
            duration_s: 2.345678901234567,
        };
        let mut v = plan_json(&p);
        v["tick"] = 81.into();
        let (from, back) = plan_from_json(&v).unwrap();
        assert_eq!(from, 81);
        assert_eq!(back.task_id, p.task_id);
        assert_eq!(back.start_pose, p.start_pose);
        assert_eq!(back.end_pose, p.end_pose);
        assert_eq!(back.duration_s.to_bits(), p.duration_s.to_bits());
        assert_eq!(back.header.tick, 77);
        v["end_pose"] = serde_json::json!([1.0, 2.0]);
        assert_eq!(
            plan_from_json(&v).unwrap_err(),
            PlanEventError {
                tick: 81,
                field: "end_pose"
            }
        );
    }

    #[test]
    fn a_session_file_holds_every_tick_plan_and_alarm_in_order() {
        use sabir_protocol::{AlarmKind, AlarmState, Cause, Severity};
        let schema = crate::sabir_schema::sabir_schema();
        let width = schema.len();
        let dir = std::env::temp_dir().join(format!("session-test-{}", std::process::id()));
        let ctx = SessionContext {
            schema: schema.clone(),
            period_ns: 500_000,
            model: "m.dbn 0 (1 bytes)".into(),
            model_path: "m.dbn".into(),
            config: "[monitor]".into(),
        };
        let mut rec = SessionRecorder::start(&dir, ctx).unwrap();
        let plan = PlannedMotion {
            header: MessageHeader::new(PayloadKind::Plan, 9, 0, 0),
            task_id: 1,
            motion_index: 0,
            motion_kind: 1,
            start_tick: 10,
            start_pose: [0.0; POSE_DIM],
            end_pose: [1.0; POSE_DIM],
            max_speed: 5.0,
            max_accel: 50.0,
            max_angular_speed: 0.2,
            duration_s: 1.0,
        };
        let alarm = AlarmEvent {
            alarm_id: 7,
            kind: AlarmKind::Detection,
            severity: Severity::Critical,
            state: AlarmState::Raised,
            tick: 2100,
            onset_tick: 2100,
            score: 12.0,
            threshold: 10.0,
            contributors: [(0, 0.0); sabir_protocol::ALARM_CONTRIBUTORS],
            contributor_count: 0,
            cause: Cause::Unexplained,
            horizon_ticks: 0,
            lead_time_s: f64::NAN,
            predicted_deviation_mm: f64::NAN,
        };
        let ticks = 2 * CHUNK_TICKS as u64 + 321;
        let per_var = vec![0.25; width];
        for tick in 1..=ticks {
            if tick == 10 {
                rec.plan(tick, &plan);
            }
            let state = vec![tick as f64; width];
            rec.record(tick, &state, tick as f64 * 0.5, 1.0, &per_var);
            if tick == 2100 {
                rec.alarm(&alarm);
            }
            // Give the writer a chance, as the 2 kHz loop does between ticks.
            if tick % 200 == 0 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        let path = rec.finish().unwrap();
        let back = models::recording::read(&path).unwrap();
        assert_eq!(back.ticks, (1..=ticks).collect::<Vec<_>>());
        assert_eq!(back.states.row(41)[3], 42.0);
        assert_eq!(back.nll.len(), ticks as usize);
        assert_eq!(back.nll[99].1, 50.0);
        let plans: Vec<_> = back.events.iter().filter(|e| e["type"] == "plan").collect();
        assert_eq!(plans.len(), 1);
        assert_eq!(plan_from_json(plans[0]).unwrap().0, 10);
        let alarms: Vec<_> = back
            .events
            .iter()
            .filter(|e| e["type"] == "alarm")
            .collect();
        assert_eq!(alarms.len(), 1);
        assert_eq!(alarms[0]["tick"], 2100);
        let md = &back.metadata["session"];
        assert_eq!(md["ticks"], ticks.to_string());
        assert_eq!(md["dropped_ticks"], "0");
        assert_eq!(md["model_path"], "m.dbn");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
