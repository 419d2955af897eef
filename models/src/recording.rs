//! Recordings: per-tick state vectors with their schema and ground truth, as MCAP files that the
//! robotics tools (Foxglove) and Python's `mcap` package open.
//!
//! Channel layout (one file = one trajectory or one incident):
//!
//! | topic | message encoding | schema | content |
//! |---|---|---|---|
//! | `/state` | `cdr` | `ros2msg` `sabir_msgs/StateVector`: one `float64 <name>` line per variable | the state vector of a tick; `log_time` = tick × period (ns), `sequence` = tick |
//! | `/nll` | `cdr` | `ros2msg` `sabir_msgs/NllVector`: `float64 total`, `float64 smoothed`, then one line per variable | per-variable NLL terms (incident files) |
//! | `/schema` | `json` | none | once: `{"variables": [{"name", "group", "unit"}, …]}` |
//! | `/events` | `json` | none | alarms and other events, as JSON objects |
//! | `/truth` | `cdr` | `ros2msg` `sabir_msgs/GroundTruth`: one `float64 <name>` line per value | optional: what only a simulator knows, per tick (true tip, true joint angles, active faults) |
//!
//! Chunks are zstd-compressed (Python's `mcap` reads them; it depends on `zstandard`).
//! CDR payloads: the 4-byte little-endian encapsulation header `00 01 00 00`, then the values as
//! little-endian IEEE-754 doubles in schema order. Metadata records carry the ground truth and
//! provenance (`ground_truth`, `source`, `incident`, …) as string maps.
//!
//! Reading in Python:
//!
//! ```python
//! import json, struct
//! from mcap.reader import make_reader
//! with open("run.mcap", "rb") as f:
//!     reader = make_reader(f)
//!     names = None
//!     for schema, channel, message in reader.iter_messages():
//!         if channel.topic == "/schema":
//!             names = [v["name"] for v in json.loads(message.data)["variables"]]
//!         elif channel.topic == "/state":
//!             values = struct.unpack_from(f"<{len(names)}d", message.data, 4)
//!             print(message.sequence, dict(zip(names, values))["tip_x"])
//!     for m in reader.iter_metadata():
//!         print(m.name, m.metadata)
//! ```
//!
//! Files are written to a temporary name and renamed when complete, so a crash never leaves a
//! half-written file under the final name.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use crate::data::Trajectory;
use crate::schema::{Group, Schema, VariableSpec};

/// CDR encapsulation header (little-endian plain CDR).
const CDR_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// File system error.
    #[error("recording {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP layer refused the file or a record.
    #[error("recording {}: MCAP error: {detail}", path.display())]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The MCAP library's message.
        detail: String,
    },
    /// The file is valid MCAP but not a recording of ours.
    #[error("recording {}: {detail}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is missing or wrong.
        detail: String,
    },
}

fn group_name(g: Group) -> &'static str {
    match g {
        Group::Parameter => "parameter",
        Group::Software => "software",
        Group::Hardware => "hardware",
    }
}

fn ros2msg(names: impl Iterator<Item = String>) -> Vec<u8> {
    names
        .map(|n| format!("float64 {n}\n"))
        .collect::<String>()
        .into_bytes()
}

/// Writes one recording file.
pub struct RecordingWriter {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    state: u16,
    nll: Option<u16>,
    events: u16,
    truth: Option<(u16, usize)>,
    width: usize,
    period_ns: u64,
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
        let vars: Vec<serde_json::Value> = schema
            .variables
            .iter()
            .map(|v| serde_json::json!({"name": v.name, "group": group_name(v.group), "unit": v.unit}))
            .collect();
        let body = serde_json::to_vec(
            &serde_json::json!({ "variables": vars, "hash": format!("{:016x}", schema.hash()) }),
        )
        .expect("JSON encodes");
        writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: schema_channel,
                    sequence: 0,
                    log_time: 0,
                    publish_time: 0,
                },
                &body,
            )
            .map_err(mcap_err)?;
        Ok(Self {
            writer,
            state,
            nll,
            events,
            truth: None,
            width: schema.len(),
            period_ns,
            buf: Vec::with_capacity(4 + 8 * (schema.len() + 2)),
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

    fn write_cdr(
        &mut self,
        channel: u16,
        tick: u64,
        values: &[&[f64]],
    ) -> Result<(), RecordingError> {
        self.buf.clear();
        self.buf.extend_from_slice(&CDR_HEADER);
        for part in values {
            for v in *part {
                self.buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        let header = MessageHeader {
            channel_id: channel,
            sequence: tick as u32,
            log_time: tick * self.period_ns,
            publish_time: tick * self.period_ns,
        };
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
        let body = serde_json::to_vec(event).expect("JSON encodes");
        let header = MessageHeader {
            channel_id: self.events,
            sequence: tick as u32,
            log_time: tick * self.period_ns,
            publish_time: tick * self.period_ns,
        };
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

/// A recording read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The schema stored in the file.
    pub schema: Schema,
    /// The state vectors, in file order, with their ticks.
    pub ticks: Vec<u64>,
    /// The states as a trajectory.
    pub states: Trajectory,
    /// Per-tick scores (`/nll`), if recorded: (tick, total, smoothed, per-variable).
    pub nll: Vec<(u64, f64, f64, Vec<f64>)>,
    /// Events as JSON.
    pub events: Vec<serde_json::Value>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Names of the `/truth` values (empty without a `/truth` channel).
    pub truth_names: Vec<String>,
    /// Ground truth per tick: (tick, values).
    pub truth: Vec<(u64, Vec<f64>)>,
}

fn decode_cdr(data: &[u8], n: usize) -> Option<Vec<f64>> {
    if data.len() != 4 + 8 * n || data[..4] != CDR_HEADER {
        return None;
    }
    Some(
        data[4..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect(),
    )
}

/// Reads a recording file.
pub fn read(path: &Path) -> Result<Recording, RecordingError> {
    let bytes = std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mcap_err = |e: mcap::McapError| RecordingError::Mcap {
        path: path.to_owned(),
        detail: e.to_string(),
    };
    let format = |detail: String| RecordingError::Format {
        path: path.to_owned(),
        detail,
    };
    let mut schema: Option<Schema> = None;
    let mut ticks = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut nll = Vec::new();
    let mut events = Vec::new();
    let mut truth_names: Vec<String> = Vec::new();
    let mut truth = Vec::new();
    for message in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
        let m = message.map_err(mcap_err)?;
        match m.channel.topic.as_str() {
            "/schema" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data)
                    .map_err(|e| format(format!("bad /schema message: {e}")))?;
                let vars = v["variables"]
                    .as_array()
                    .ok_or_else(|| format("/schema has no variables".into()))?
                    .iter()
                    .map(|x| {
                        let group = match x["group"].as_str() {
                            Some("parameter") => Group::Parameter,
                            Some("software") => Group::Software,
                            Some("hardware") => Group::Hardware,
                            other => {
                                return Err(format(format!("unknown variable group {other:?}")));
                            }
                        };
                        Ok(VariableSpec {
                            name: x["name"].as_str().unwrap_or_default().to_owned(),
                            group,
                            unit: x["unit"].as_str().unwrap_or_default().to_owned(),
                        })
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                schema = Some(Schema::new(vars));
            }
            "/state" => {
                let n = schema
                    .as_ref()
                    .ok_or_else(|| format("/state before /schema".into()))?
                    .len();
                let values = decode_cdr(&m.data, n)
                    .ok_or_else(|| format(format!("a /state message is not {n} CDR doubles")))?;
                ticks.push(u64::from(m.sequence));
                rows.push(values);
            }
            "/nll" => {
                let n = schema
                    .as_ref()
                    .ok_or_else(|| format("/nll before /schema".into()))?
                    .len();
                let v = decode_cdr(&m.data, n + 2)
                    .ok_or_else(|| format("a /nll message has the wrong length".into()))?;
                nll.push((u64::from(m.sequence), v[0], v[1], v[2..].to_vec()));
            }
            "/truth" => {
                if truth_names.is_empty() {
                    let text = m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| String::from_utf8_lossy(&s.data).into_owned())
                        .unwrap_or_default();
                    truth_names = text
                        .lines()
                        .filter_map(|l| l.strip_prefix("float64 "))
                        .map(str::to_owned)
                        .collect();
                }
                let v = decode_cdr(&m.data, truth_names.len())
                    .ok_or_else(|| format("a /truth message does not match its schema".into()))?;
                truth.push((u64::from(m.sequence), v));
            }
            "/events" => events.push(
                serde_json::from_slice(&m.data).map_err(|e| format(format!("bad event: {e}")))?,
            ),
            _ => {}
        }
    }
    let schema = schema.ok_or_else(|| format("no /schema message".into()))?;
    let mut states = Trajectory::new(schema.len());
    for r in &rows {
        states
            .push(r)
            .map_err(|e| format(format!("bad state row: {e}")))?;
    }
    let mut metadata = BTreeMap::new();
    if let Ok(summary) = mcap::Summary::read(&bytes)
        && let Some(summary) = summary
    {
        for idx in &summary.metadata_indexes {
            if let Ok(md) = mcap::read::metadata(&bytes, idx) {
                metadata.insert(md.name.clone(), md.metadata.clone());
            }
        }
    }
    Ok(Recording {
        schema,
        ticks,
        states,
        nll,
        events,
        metadata,
        truth_names,
        truth,
    })
}
