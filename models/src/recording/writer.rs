//! Writing a recording: the channels and schemas, one message per tick and channel, events and
//! metadata; to a temporary name, renamed when finished.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use super::log::{
    LOG_JSON_SCHEMA, LOG_MESSAGE_ENCODING, LOG_SCHEMA_ENCODING, LOG_SCHEMA_NAME, LogLevel,
    log_message,
};
use super::{CDR_HEADER, RecordingError, TICK_LINE, unix_now_ns};
use crate::schema::{Group, Schema};

fn group_name(g: Group) -> &'static str {
    match g {
        Group::Parameter => "parameter",
        Group::Software => "software",
        Group::Hardware => "hardware",
    }
}

fn ros2msg(names: impl Iterator<Item = String>) -> Vec<u8> {
    std::iter::once(format!("{TICK_LINE}\n"))
        .chain(names.map(|n| format!("float64 {n}\n")))
        .collect::<String>()
        .into_bytes()
}

/// Writes one recording file.
pub struct RecordingWriter {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    state: u16,
    nll: Option<u16>,
    events: u16,
    log: u16,
    truth: Option<(u16, usize)>,
    width: usize,
    period_ns: u64,
    /// A tick and its wall-clock time (Unix ns): every message's `log_time` follows from it.
    wall_anchor: Option<(u64, u64)>,
    buf: Vec<u8>,
    tmp: PathBuf,
    path: PathBuf,
}

impl RecordingWriter {
    /// Starts a recording of `schema` at `path` (written to a temporary file first). With
    /// `with_nll`, a `/nll` channel for per-variable scores is added.
    pub fn create(
        path: &Path,
        schema: &Schema,
        period_ns: u64,
        with_nll: bool,
    ) -> Result<Self, RecordingError> {
        let tmp = path.with_extension("mcap.partial");
        let io = |source| RecordingError::Io {
            path: path.to_owned(),
            source,
        };
        let mcap_err = |e: mcap::McapError| RecordingError::Mcap {
            path: path.to_owned(),
            detail: e.to_string(),
        };
        let file = std::fs::File::create(&tmp).map_err(io)?;
        // zstd chunks, compressed on the calling thread (the writers run on worker threads of
        // their own: the monitor's recorder, the dataset generator's pool).
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let names = || schema.variables.iter().map(|v| v.name.clone());
        let state_schema = writer
            .add_schema("sabir_msgs/StateVector", "ros2msg", &ros2msg(names()))
            .map_err(mcap_err)?;
        let state = writer
            .add_channel(state_schema, "/state", "cdr", &BTreeMap::new())
            .map_err(mcap_err)?;
        let nll = if with_nll {
            let lines = ["total".to_owned(), "smoothed".to_owned()]
                .into_iter()
                .chain(names());
            let s = writer
                .add_schema("sabir_msgs/NllVector", "ros2msg", &ros2msg(lines))
                .map_err(mcap_err)?;
            Some(
                writer
                    .add_channel(s, "/nll", "cdr", &BTreeMap::new())
                    .map_err(mcap_err)?,
            )
        } else {
            None
        };
        let schema_channel = writer
            .add_channel(0, "/schema", "json", &BTreeMap::new())
            .map_err(mcap_err)?;
        let events = writer
            .add_channel(0, "/events", "json", &BTreeMap::new())
            .map_err(mcap_err)?;
        let log_schema = writer
            .add_schema(
                LOG_SCHEMA_NAME,
                LOG_SCHEMA_ENCODING,
                LOG_JSON_SCHEMA.as_bytes(),
            )
            .map_err(mcap_err)?;
        let log = writer
            .add_channel(log_schema, "/log", LOG_MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(mcap_err)?;
        let vars: Vec<serde_json::Value> = schema
            .variables
            .iter()
            .map(|v| serde_json::json!({"name": v.name, "group": group_name(v.group), "unit": v.unit}))
            .collect();
        let body = serde_json::to_vec(&serde_json::json!({
            "variables": vars,
            "hash": format!("{:016x}", schema.hash()),
            "period_ns": period_ns,
        }))
        .expect("JSON encodes");
        writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: schema_channel,
                    sequence: 0,
                    log_time: unix_now_ns(),
                    publish_time: unix_now_ns(),
                },
                &body,
            )
            .map_err(mcap_err)?;
        Ok(Self {
            writer,
            state,
            nll,
            events,
            log,
            truth: None,
            width: schema.len(),
            period_ns,
            wall_anchor: None,
            buf: Vec::with_capacity(12 + 8 * (schema.len() + 2)),
            tmp,
            path: path.to_owned(),
        })
    }

    fn mcap_err(&self, e: mcap::McapError) -> RecordingError {
        RecordingError::Mcap {
            path: self.path.clone(),
            detail: e.to_string(),
        }
    }

    /// Ties `tick` to the wall-clock time `unix_ns` (ns since the Unix epoch): messages are
    /// logged at that time plus (their tick − `tick`) × the period. Without it, the first
    /// message written is tied to the clock at the moment it is written.
    pub fn anchor_wall_clock(&mut self, tick: u64, unix_ns: u64) {
        self.wall_anchor = Some((tick, unix_ns));
    }

    /// The MCAP header of a message of `tick` on `channel`.
    fn header(&mut self, channel: u16, tick: u64) -> MessageHeader {
        let (anchor_tick, anchor_ns) = *self
            .wall_anchor
            .get_or_insert_with(|| (tick, unix_now_ns()));
        let offset = (i128::from(tick) - i128::from(anchor_tick)) * i128::from(self.period_ns);
        let time = (i128::from(anchor_ns) + offset).clamp(0, i128::from(u64::MAX)) as u64;
        MessageHeader {
            channel_id: channel,
            // Low 32 bits, for viewers; the reader takes the tick from the payload.
            sequence: tick as u32,
            log_time: time,
            publish_time: time,
        }
    }

    fn write_cdr(
        &mut self,
        channel: u16,
        tick: u64,
        values: &[&[f64]],
    ) -> Result<(), RecordingError> {
        self.buf.clear();
        self.buf.extend_from_slice(&CDR_HEADER);
        self.buf.extend_from_slice(&tick.to_le_bytes());
        for part in values {
            for v in *part {
                self.buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        let header = self.header(channel, tick);
        let buf = std::mem::take(&mut self.buf);
        let r = self.writer.write_to_known_channel(&header, &buf);
        self.buf = buf;
        r.map_err(|e| self.mcap_err(e))
    }

    /// Appends the state vector of `tick`.
    pub fn write_state(&mut self, tick: u64, state: &[f64]) -> Result<(), RecordingError> {
        debug_assert_eq!(state.len(), self.width);
        self.write_cdr(self.state, tick, &[state])
    }

    /// Appends the scores of `tick` (needs `with_nll`).
    pub fn write_nll(
        &mut self,
        tick: u64,
        total: f64,
        smoothed: f64,
        per_variable: &[f64],
    ) -> Result<(), RecordingError> {
        let Some(ch) = self.nll else {
            return Ok(());
        };
        self.write_cdr(ch, tick, &[&[total, smoothed], per_variable])
    }

    /// Adds the `/truth` channel: per-tick ground-truth values named `names` (simulations
    /// only; a real robot's recordings have none).
    pub fn add_truth_channel(&mut self, names: &[&str]) -> Result<(), RecordingError> {
        let schema = self
            .writer
            .add_schema(
                "sabir_msgs/GroundTruth",
                "ros2msg",
                &ros2msg(names.iter().map(|n| (*n).to_owned())),
            )
            .map_err(|e| self.mcap_err(e))?;
        let channel = self
            .writer
            .add_channel(schema, "/truth", "cdr", &BTreeMap::new())
            .map_err(|e| self.mcap_err(e))?;
        self.truth = Some((channel, names.len()));
        Ok(())
    }

    /// Appends the ground truth of `tick` (after [`Self::add_truth_channel`]).
    pub fn write_truth(&mut self, tick: u64, values: &[f64]) -> Result<(), RecordingError> {
        let (channel, n) = self.truth.ok_or_else(|| RecordingError::Format {
            path: self.path.clone(),
            detail: "write_truth without a /truth channel".into(),
        })?;
        debug_assert_eq!(values.len(), n);
        self.write_cdr(channel, tick, &[values])
    }

    /// Appends an event (a JSON object) at `tick`.
    pub fn write_event(
        &mut self,
        tick: u64,
        event: &serde_json::Value,
    ) -> Result<(), RecordingError> {
        let mut event = event.clone();
        if let Some(object) = event.as_object_mut() {
            object.insert("tick".to_owned(), tick.into());
        }
        let body = serde_json::to_vec(&event).expect("JSON encodes");
        let header = self.header(self.events, tick);
        self.writer
            .write_to_known_channel(&header, &body)
            .map_err(|e| self.mcap_err(e))
    }

    /// Appends a `foxglove.Log` line at `tick` (logged at the tick's wall-clock time) from
    /// `name`.
    pub fn write_log(
        &mut self,
        tick: u64,
        level: LogLevel,
        name: &str,
        message: &str,
    ) -> Result<(), RecordingError> {
        let header = self.header(self.log, tick);
        let body = log_message(header.log_time, level, name, message);
        self.writer
            .write_to_known_channel(&header, &body)
            .map_err(|e| self.mcap_err(e))
    }

    /// Adds a metadata record (ground truth, provenance, configuration).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordingError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_owned(),
                metadata: entries,
            })
            .map_err(|e| self.mcap_err(e))
    }

    /// Finishes the file and moves it to its final name.
    pub fn finish(mut self) -> Result<PathBuf, RecordingError> {
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        drop(self.writer);
        std::fs::rename(&self.tmp, &self.path).map_err(|source| RecordingError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.path)
    }
}
