//! The configuration options every command of every daemon takes.

use std::path::PathBuf;

use sabir_config::LoadedConfig;

use crate::Failure;

/// `--config FILE` and `--prefix P`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ConfigArgs {
    /// Configuration file (TOML); the built-in defaults (config/sabir.toml) if not given.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Service-name prefix, overriding `ipc.prefix`.
    #[arg(long)]
    pub prefix: Option<String>,
}

impl ConfigArgs {
    /// Loads and validates the configuration these options name.
    pub fn load(&self) -> Result<LoadedConfig, Failure> {
        Ok(sabir_config::load_with_prefix(
            self.config.as_deref(),
            self.prefix.as_deref(),
        )?)
    }
}
