//! Recordings: per-tick state vectors with their schema and ground truth, as MCAP files that the
//! robotics tools (Foxglove) and Python's `mcap` package open.
//!
//! Channel layout (one file = one trajectory or one incident):
//!
//! | topic | message encoding | schema | content |
//! |---|---|---|---|
//! | `/state` | `cdr` | `ros2msg` `sabir_msgs/StateVector`: `uint64 tick`, then one `float64 <name>` line per variable | the state vector of a tick |
//! | `/nll` | `cdr` | `ros2msg` `sabir_msgs/NllVector`: `uint64 tick`, `float64 total`, `float64 smoothed`, then one line per variable | per-variable NLL terms (incident files) |
//! | `/schema` | `json` | none | once: `{"variables": [{"name", "group", "unit"}, …], "hash", "period_ns"}` |
//! | `/events` | `json` | none | alarms and other events, as JSON objects with a `"tick"` |
//! | `/truth` | `cdr` | `ros2msg` `sabir_msgs/GroundTruth`: `uint64 tick`, then one `float64 <name>` line per value | optional: what only a simulator knows, per tick (true tip, true joint angles, active faults) |
//!
//! Chunks are zstd-compressed (Python's `mcap` reads them; it depends on `zstandard`).
//! CDR payloads: the 4-byte little-endian encapsulation header `00 01 00 00`, the tick as a
//! little-endian u64, then the values as little-endian IEEE-754 doubles in schema order.
//! Metadata records carry the ground truth and provenance (`ground_truth`, `source`,
//! `incident`, …) as string maps.
//!
//! Times: the tick is the 64-bit value in the payload (a service beside a robot runs for months:
//! at 2 kHz a 32-bit tick wraps after 24.8 days). MCAP's `log_time` and `publish_time` are
//! wall-clock nanoseconds since the Unix epoch, so viewers show when it happened: the tick
//! anchored to the wall clock ([`RecordingWriter::anchor_wall_clock`], or the clock when the first
//! message is written) plus the ticks since × the period. MCAP's 32-bit `sequence` holds the
//! tick's low 32 bits, for viewers only: the reader takes ticks from the payload. Recordings of
//! the earlier layout (no `uint64 tick` line; the tick in `sequence`) are still read.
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
//!             (tick,) = struct.unpack_from("<Q", message.data, 4)
//!             values = struct.unpack_from(f"<{len(names)}d", message.data, 12)
//!             print(tick, message.log_time, dict(zip(names, values))["tip_x"])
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

/// Largest uncompressed chunk a recording may announce (the writer makes 1 MiB chunks).
const MAX_CHUNK_BYTES: u64 = 256 << 20;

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

/// The first line of every CDR schema: the tick, before the values.
const TICK_LINE: &str = "uint64 tick";

fn ros2msg(names: impl Iterator<Item = String>) -> Vec<u8> {
    std::iter::once(format!("{TICK_LINE}\n"))
        .chain(names.map(|n| format!("float64 {n}\n")))
        .collect::<String>()
        .into_bytes()
}

/// Nanoseconds since the Unix epoch now (0 if the clock is before it).
fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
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
    /// The tick period, ns (`None` in recordings written before it was stored; those were all
    /// made at 2 kHz).
    pub period_ns: Option<u64>,
    /// The state vectors, in file order, with their ticks.
    pub ticks: Vec<u64>,
    /// The states as a trajectory; an incident's may hold the non-finite values of the invalid
    /// samples it recorded ([`Trajectory::first_non_finite`]).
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

/// The tick and `n` doubles of a CDR payload; with `has_tick` false (the earlier layout) the
/// tick is `sequence`'s.
fn decode_cdr(data: &[u8], n: usize, has_tick: bool, sequence: u64) -> Option<(u64, Vec<f64>)> {
    let start = if has_tick { 12 } else { 4 };
    if data.len() != start + 8 * n || data[..4] != CDR_HEADER {
        return None;
    }
    let tick = if has_tick {
        u64::from_le_bytes(data[4..12].try_into().expect("8 bytes"))
    } else {
        sequence
    };
    let values = data[start..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    Some((tick, values))
}

/// What the reader collects from the records, in file order.
#[derive(Default)]
struct Collected {
    schema: Option<Schema>,
    period_ns: Option<u64>,
    channels: BTreeMap<u16, (String, u16)>,
    schemas: BTreeMap<u16, Vec<u8>>,
    ticks: Vec<u64>,
    rows: Vec<Vec<f64>>,
    nll: Vec<(u64, f64, f64, Vec<f64>)>,
    events: Vec<serde_json::Value>,
    truth_names: Vec<String>,
    truth: Vec<(u64, Vec<f64>)>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
}

impl Collected {
    fn record(&mut self, record: mcap::records::Record<'_>) -> Result<(), String> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(header.id, data.into_owned());
            }
            Record::Channel(c) => {
                self.channels.insert(c.id, (c.topic, c.schema_id));
            }
            Record::Metadata(md) => {
                self.metadata.insert(md.name, md.metadata);
            }
            Record::Message { header, data } => {
                let Some((topic, schema_id)) = self.channels.get(&header.channel_id).cloned()
                else {
                    return Err(format!(
                        "a message on unknown channel {}",
                        header.channel_id
                    ));
                };
                self.message(&topic, schema_id, u64::from(header.sequence), &data)?;
            }
            _ => {}
        }
        Ok(())
    }

    /// Whether the schema `schema_id` starts with the tick (every schema this writer makes).
    fn has_tick(&self, schema_id: u16) -> bool {
        self.schemas
            .get(&schema_id)
            .is_some_and(|d| d.starts_with(TICK_LINE.as_bytes()))
    }

    fn message(
        &mut self,
        topic: &str,
        schema_id: u16,
        sequence: u64,
        data: &[u8],
    ) -> Result<(), String> {
        let has_tick = self.has_tick(schema_id);
        match topic {
            "/schema" => {
                let v: serde_json::Value = serde_json::from_slice(data)
                    .map_err(|e| format!("bad /schema message: {e}"))?;
                let vars = v["variables"]
                    .as_array()
                    .ok_or_else(|| "/schema has no variables".to_owned())?
                    .iter()
                    .map(|x| {
                        let group = match x["group"].as_str() {
                            Some("parameter") => Group::Parameter,
                            Some("software") => Group::Software,
                            Some("hardware") => Group::Hardware,
                            other => return Err(format!("unknown variable group {other:?}")),
                        };
                        Ok(VariableSpec {
                            name: x["name"].as_str().unwrap_or_default().to_owned(),
                            group,
                            unit: x["unit"].as_str().unwrap_or_default().to_owned(),
                        })
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                self.schema = Some(Schema::new(vars));
                self.period_ns = v["period_ns"].as_u64().filter(|&p| p > 0);
            }
            "/state" => {
                let n = self.width("/state")?;
                let (tick, values) = decode_cdr(data, n, has_tick, sequence)
                    .ok_or_else(|| format!("a /state message is not a tick and {n} CDR doubles"))?;
                self.ticks.push(tick);
                self.rows.push(values);
            }
            "/nll" => {
                let n = self.width("/nll")?;
                let (tick, v) = decode_cdr(data, n + 2, has_tick, sequence)
                    .ok_or_else(|| "a /nll message has the wrong length".to_owned())?;
                self.nll.push((tick, v[0], v[1], v[2..].to_vec()));
            }
            "/truth" => {
                if self.truth_names.is_empty() {
                    let text = self
                        .schemas
                        .get(&schema_id)
                        .map(|d| String::from_utf8_lossy(d).into_owned())
                        .unwrap_or_default();
                    self.truth_names = text
                        .lines()
                        .filter_map(|l| l.strip_prefix("float64 "))
                        .map(str::to_owned)
                        .collect();
                }
                let (tick, v) = decode_cdr(data, self.truth_names.len(), has_tick, sequence)
                    .ok_or_else(|| "a /truth message does not match its schema".to_owned())?;
                self.truth.push((tick, v));
            }
            "/events" => self
                .events
                .push(serde_json::from_slice(data).map_err(|e| format!("bad event: {e}"))?),
            _ => {}
        }
        Ok(())
    }

    fn width(&self, topic: &str) -> Result<usize, String> {
        self.schema
            .as_ref()
            .map(Schema::len)
            .ok_or_else(|| format!("{topic} before /schema"))
    }
}

/// Reads a recording file.
///
/// The records are walked here and chunks decompressed here, bounded: a damaged chunk header
/// or record length could otherwise make the MCAP reader allocate whatever it announces (found
/// by the property tests: an abort, not an error).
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
    let mut c = Collected::default();
    for record in mcap::read::LinearReader::new(&bytes).map_err(mcap_err)? {
        match record.map_err(mcap_err)? {
            mcap::records::Record::Chunk { header, data } => {
                let plausible = (data.len() as u64).saturating_mul(1000).max(1 << 20);
                if header.uncompressed_size > plausible.min(MAX_CHUNK_BYTES) {
                    return Err(format(format!(
                        "a chunk announces {} uncompressed bytes from {} compressed: damaged",
                        header.uncompressed_size,
                        data.len()
                    )));
                }
                let raw = match header.compression.as_str() {
                    "zstd" => zstd::bulk::decompress(&data, header.uncompressed_size as usize)
                        .map_err(|e| format(format!("a chunk does not decompress: {e}")))?,
                    "" => data.into_owned(),
                    other => {
                        return Err(format(format!("chunk compression {other:?} unsupported")));
                    }
                };
                if raw.len() as u64 != header.uncompressed_size {
                    return Err(format("a chunk is shorter than its header says".into()));
                }
                if header.uncompressed_crc != 0
                    && crate::file::crc32(&raw) != header.uncompressed_crc
                {
                    return Err(format("a chunk fails its checksum: damaged".into()));
                }
                for inner in mcap::read::LinearReader::sans_magic(&raw) {
                    c.record(inner.map_err(mcap_err)?).map_err(format)?;
                }
            }
            other => c.record(other).map_err(format)?,
        }
    }
    let Collected {
        schema,
        period_ns,
        ticks,
        rows,
        nll,
        events,
        truth_names,
        truth,
        metadata,
        ..
    } = c;
    let schema = schema.ok_or_else(|| format("no /schema message".into()))?;
    // Rows may hold NaN: an incident records the invalid sample that raised it.
    let states = Trajectory::from_raw(schema.len(), rows.concat())
        .map_err(|e| format(format!("bad state rows: {e}")))?;
    Ok(Recording {
        schema,
        period_ns,
        ticks,
        states,
        nll,
        events,
        metadata,
        truth_names,
        truth,
    })
}
