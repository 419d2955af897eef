//! The model file the monitor runs with: read, decoded for this robot's schema (refused with
//! its path and reason otherwise), and named by its path, hash and size in logs and files.

use models::DbnModel;

use super::DaemonError;
use crate::sabir_schema::sabir_schema;

/// The model the monitor runs with and where it came from.
pub struct LoadedModel {
    /// The model.
    pub model: DbnModel,
    /// Its file.
    pub path: std::path::PathBuf,
    /// Its identity for logs and files: path, hash and size.
    pub identity: String,
    /// Its hash (CRC-32 and length), for the status stream.
    pub hash: u64,
}

/// Reads and decodes a model file for this robot's schema; its identity and hash.
pub fn load_model(path: &std::path::Path) -> Result<LoadedModel, DaemonError> {
    let bytes = std::fs::read(path).map_err(|source| models::file::ModelFileError::Io {
        path: path.to_owned(),
        source,
    })?;
    let model = models::file::decode(&bytes, Some(&sabir_schema())).map_err(|e| {
        models::file::ModelFileError::InFile {
            path: path.to_owned(),
            source: Box::new(e),
        }
    })?;
    let hash = u64::from(models::file::crc32(&bytes)) << 32 | bytes.len() as u64;
    Ok(LoadedModel {
        model,
        path: path.to_owned(),
        identity: format!("{} {:016x} ({} bytes)", path.display(), hash, bytes.len()),
        hash,
    })
}
