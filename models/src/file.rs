//! Model files: a fixed header of our own, then the model as postcard.
//!
//! Layout (little-endian):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `SABIRDBN` |
//! | 8 | 2 | format version ([`FORMAT_VERSION`]) |
//! | 10 | 1 | model kind (0 HS, 1 HS10, 2 HWOnly) |
//! | 11 | 1 | reserved, 0 |
//! | 12 | 8 | schema hash ([`crate::Schema::hash`]) |
//! | 20 | 8 | body length in bytes |
//! | 28 | 4 | CRC-32 (IEEE) of the body |
//! | 32 | … | body: the [`DbnModel`] encoded with postcard |
//!
//! Loading checks each in turn and fails with its own error: too short, wrong magic, other
//! version, a non-zero reserved byte, body length (short or with trailing bytes), checksum,
//! decoding, header/body disagreement, the content's meaning ([`crate::validate`]: a body
//! changed and re-checksummed is still refused when it cannot score), and (when the caller gives
//! one) a schema other than expected. Saving writes a temporary file and renames it, so a crash
//! never leaves a half-written file under the final name.

use std::path::{Path, PathBuf};

use crate::model::{DbnModel, ModelKind};
use crate::schema::Schema;

/// The file's first eight bytes.
pub const MAGIC: &[u8; 8] = b"SABIRDBN";
/// The format version this build writes (2: the model carries its tick period; 3: and its
/// lookahead predictor; 5: and its training envelope; 6: and its per-group CUSUMs; 7: and its
/// rate checks; 8: and its relation checks). It also reads versions 4 (a model without an
/// envelope), 5 (without CUSUMs), 6 (without rate checks) and 7 (without relation checks);
/// older files are refused by name: retrain with `models train`.
pub const FORMAT_VERSION: u16 = 8;
/// The oldest format version this build still reads.
pub const OLDEST_READABLE_VERSION: u16 = 4;
/// Header length.
pub const HEADER_LEN: usize = 32;

/// Why a model file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// The file could not be read or written.
    #[error("model file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Shorter than its header or than the body length it announces.
    #[error("model file is truncated: {got} bytes where {expected} are needed")]
    Truncated {
        /// Bytes needed.
        expected: u64,
        /// Bytes present.
        got: u64,
    },
    /// Not a model file.
    #[error("not a SABiR model file (bad magic bytes)")]
    BadMagic,
    /// Written by another format version.
    #[error(
        "model file format version {got}; this build reads versions {} to {supported} (retrain with `models train`)",
        OLDEST_READABLE_VERSION
    )]
    UnsupportedVersion {
        /// Version in the file.
        got: u16,
        /// Version this build reads.
        supported: u16,
    },
    /// The body does not match its checksum (corrupted).
    #[error("model file is corrupt: checksum {computed:08x} where the header says {stored:08x}")]
    Checksum {
        /// Checksum in the header.
        stored: u32,
        /// Checksum of the body.
        computed: u32,
    },
    /// The body could not be decoded.
    #[error("model file body does not decode: {0}")]
    Decode(String),
    /// The body decodes as the header's format version with bytes left over: the version is
    /// damaged (the checksum covers the body, not the header), or the body is not that format.
    #[error(
        "model file body has {left} bytes its header's format version {version} does not use (a damaged version field?)"
    )]
    BodyNotConsumed {
        /// The format version the header names.
        version: u16,
        /// Bytes of the body left over.
        left: u64,
    },
    /// The body decodes but its content is not meaningful (see [`crate::validate`]).
    #[error("model file content is invalid: {0}")]
    Invalid(crate::validate::ModelInvalid),
    /// Header and body disagree.
    #[error("model file header and body disagree about the {0}")]
    Inconsistent(&'static str),
    /// The header's reserved byte is not 0 (the header is damaged).
    #[error("model file header is corrupt: reserved byte {0:#04x} where 0 is written")]
    Reserved(u8),
    /// Bytes after the body the header announces.
    #[error("model file has {0} bytes after its body (damaged or concatenated)")]
    TrailingBytes(u64),
    /// Any of the above, in a named file.
    #[error("model file {}: {source}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: Box<ModelFileError>,
    },
    /// Trained on another schema than the caller's.
    #[error("the model was trained on schema {got:016x}, but the data has schema {expected:016x}")]
    SchemaMismatch {
        /// The caller's schema hash.
        expected: u64,
        /// The model's schema hash.
        got: u64,
    },
}

/// A model as format 4 stored it: every field of [`DbnModel`] up to the lookahead, in order
/// (no envelope, CUSUMs or rate checks).
#[derive(serde::Deserialize)]
struct ModelV4 {
    kind: ModelKind,
    schema: Schema,
    cpds: Vec<Option<crate::model::Cpd>>,
    candidates: Vec<Vec<u16>>,
    rounds: Vec<crate::model::RoundRecord>,
    training_transitions: u64,
    manifest: crate::model::TrainingManifest,
    calibration: Option<crate::calibrated::Calibration>,
    tick_period_ns: u64,
    lookahead: Option<crate::lookahead::Lookahead>,
}

/// A model as format 5 stored it: format 4's fields, then the envelope. Postcard writes a
/// struct as its fields one after the other, so the nesting reads the same bytes.
#[derive(serde::Deserialize)]
struct ModelV5 {
    v4: ModelV4,
    envelope: Option<crate::envelope::Envelope>,
}

/// A model as format 6 stored it: format 5's fields, then the group CUSUMs.
#[derive(serde::Deserialize)]
struct ModelV6 {
    v5: ModelV5,
    group_cusum: Option<crate::group_cusum::GroupCusum>,
}

/// A model as format 7 stored it: format 6's fields, then the rate checks.
#[derive(serde::Deserialize)]
struct ModelV7 {
    v6: ModelV6,
    rate_check: Option<crate::rate_check::RateCheck>,
}

impl From<ModelV7> for DbnModel {
    fn from(m: ModelV7) -> Self {
        Self {
            rate_check: m.rate_check,
            ..m.v6.into()
        }
    }
}

impl From<ModelV6> for DbnModel {
    fn from(m: ModelV6) -> Self {
        Self {
            group_cusum: m.group_cusum,
            ..m.v5.into()
        }
    }
}

impl From<ModelV5> for DbnModel {
    fn from(m: ModelV5) -> Self {
        Self {
            envelope: m.envelope,
            ..m.v4.into()
        }
    }
}

impl From<ModelV4> for DbnModel {
    fn from(m: ModelV4) -> Self {
        Self {
            kind: m.kind,
            schema: m.schema,
            cpds: m.cpds,
            candidates: m.candidates,
            rounds: m.rounds,
            training_transitions: m.training_transitions,
            manifest: m.manifest,
            calibration: m.calibration,
            tick_period_ns: m.tick_period_ns,
            lookahead: m.lookahead,
            envelope: None,
            group_cusum: None,
            rate_check: None,
            relation_check: None,
        }
    }
}

/// CRC-32 (IEEE 802.3) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

fn kind_code(kind: ModelKind) -> u8 {
    match kind {
        ModelKind::Hs => 0,
        ModelKind::Hs10 => 1,
        ModelKind::HwOnly => 2,
    }
}

/// Encodes a model as file bytes.
pub fn encode(model: &DbnModel) -> Vec<u8> {
    let body = postcard::to_allocvec(model).expect("a model always encodes");
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.push(kind_code(model.kind));
    out.push(0);
    out.extend_from_slice(&model.schema.hash().to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32(&body).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// Decodes file bytes, checking the schema when `expected` is given.
pub fn decode(bytes: &[u8], expected: Option<&Schema>) -> Result<DbnModel, ModelFileError> {
    if bytes.len() < HEADER_LEN {
        return Err(ModelFileError::Truncated {
            expected: HEADER_LEN as u64,
            got: bytes.len() as u64,
        });
    }
    if &bytes[..8] != MAGIC {
        return Err(ModelFileError::BadMagic);
    }
    let u16_at = |o: usize| u16::from_le_bytes([bytes[o], bytes[o + 1]]);
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().expect("4 bytes"));
    let u64_at = |o: usize| u64::from_le_bytes(bytes[o..o + 8].try_into().expect("8 bytes"));
    let version = u16_at(8);
    if !(OLDEST_READABLE_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(ModelFileError::UnsupportedVersion {
            got: version,
            supported: FORMAT_VERSION,
        });
    }
    if bytes[11] != 0 {
        return Err(ModelFileError::Reserved(bytes[11]));
    }
    let (kind, schema_hash, body_len, stored) = (bytes[10], u64_at(12), u64_at(20), u32_at(28));
    let end = (HEADER_LEN as u64).saturating_add(body_len);
    if (bytes.len() as u64) < end {
        return Err(ModelFileError::Truncated {
            expected: end,
            got: bytes.len() as u64,
        });
    }
    if (bytes.len() as u64) > end {
        return Err(ModelFileError::TrailingBytes(bytes.len() as u64 - end));
    }
    let body = &bytes[HEADER_LEN..end as usize];
    let computed = crc32(body);
    if computed != stored {
        return Err(ModelFileError::Checksum { stored, computed });
    }
    // Each format is the one before plus fields at the end, so a body must be consumed to its
    // last byte: a version field damaged into an older readable one would otherwise read a
    // newer body as the older format and silently drop what the newer one added.
    fn exactly<'a, T: serde::Deserialize<'a>>(
        body: &'a [u8],
        version: u16,
    ) -> Result<T, ModelFileError> {
        let (value, left) = postcard::take_from_bytes::<T>(body)
            .map_err(|e| ModelFileError::Decode(e.to_string()))?;
        if !left.is_empty() {
            return Err(ModelFileError::BodyNotConsumed {
                version,
                left: left.len() as u64,
            });
        }
        Ok(value)
    }
    let model: DbnModel = match version {
        4 => exactly::<ModelV4>(body, version)?.into(),
        5 => exactly::<ModelV5>(body, version)?.into(),
        6 => exactly::<ModelV6>(body, version)?.into(),
        7 => exactly::<ModelV7>(body, version)?.into(),
        _ => exactly(body, version)?,
    };
    if kind_code(model.kind) != kind {
        return Err(ModelFileError::Inconsistent("model kind"));
    }
    if model.schema.hash() != schema_hash {
        return Err(ModelFileError::Inconsistent("schema"));
    }
    if model.cpds.len() != model.schema.len() {
        return Err(ModelFileError::Inconsistent("number of variables"));
    }
    crate::validate::validate(&model).map_err(ModelFileError::Invalid)?;
    if let Some(s) = expected
        && s.hash() != schema_hash
    {
        return Err(ModelFileError::SchemaMismatch {
            expected: s.hash(),
            got: schema_hash,
        });
    }
    Ok(model)
}

/// Writes a model file atomically (a temporary file in the same directory, then a rename).
pub fn save(model: &DbnModel, path: &Path) -> Result<(), ModelFileError> {
    let io = |source| ModelFileError::Io {
        path: path.to_owned(),
        source,
    };
    let tmp = path.with_extension("tmp-write");
    std::fs::write(&tmp, encode(model)).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a model file, checking the schema when `expected` is given.
pub fn load(path: &Path, expected: Option<&Schema>) -> Result<DbnModel, ModelFileError> {
    let bytes = std::fs::read(path).map_err(|source| ModelFileError::Io {
        path: path.to_owned(),
        source,
    })?;
    decode(&bytes, expected).map_err(|e| ModelFileError::InFile {
        path: path.to_owned(),
        source: Box::new(e),
    })
}
