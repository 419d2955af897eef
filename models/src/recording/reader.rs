//! Reading a recording back, bounded against damaged files: the schema, the states with their
//! 64-bit ticks, scores, events, ground truth and metadata.

use std::collections::BTreeMap;
use std::path::Path;

use super::{CDR_HEADER, MAX_CHUNK_BYTES, RecordingError, TICK_LINE};
use crate::data::Trajectory;
use crate::schema::{Group, Schema, VariableSpec};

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
    /// The `/log` channel's `foxglove.Log` messages as JSON (timestamp, level, message, name).
    pub logs: Vec<serde_json::Value>,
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
    logs: Vec<serde_json::Value>,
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
            "/log" => self
                .logs
                .push(serde_json::from_slice(data).map_err(|e| format!("bad log line: {e}"))?),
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
        logs,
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
        logs,
        metadata,
        truth_names,
        truth,
    })
}
