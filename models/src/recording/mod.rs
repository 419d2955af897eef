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
//! | `/log` | `json` | `jsonschema` `foxglove.Log` | alarms as log lines (timestamp, level, message, name), for a viewer's Log panel ([`log`]) |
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

//! `writer.rs` writes recordings, `reader.rs` reads them back, `log.rs` shapes the `/log` lines.

use std::path::PathBuf;

pub mod log;
mod reader;
mod writer;

pub use reader::{Recording, read};

/// Nanoseconds since the Unix epoch now (0 if the clock is before it): the wall clock that
/// recordings' log times and Foxglove timestamps are in.
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}
pub use writer::RecordingWriter;

/// Largest uncompressed chunk a recording may announce (the writer makes 1 MiB chunks).
const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// CDR encapsulation header (little-endian plain CDR).
const CDR_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The first line of every CDR schema: the tick, before the values.
const TICK_LINE: &str = "uint64 tick";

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
