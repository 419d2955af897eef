//! Configuration errors: each names the file and, for invalid values, every offending key.

use std::fmt;
use std::path::PathBuf;

/// One invalid setting: the dotted key (as written in the file) and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Dotted key, e.g. `plant.drive.resistance-ohm`.
    pub key: String,
    /// What is wrong, with the offending value.
    pub reason: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: {}", self.key, self.reason)
    }
}

/// Why a configuration could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {}: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML, has an unknown key, or a value of the wrong type.
    #[error("config file {}: {message}", file.display())]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message (it names the key, line and column).
        message: String,
    },
    /// The file parsed but some values are out of range or inconsistent.
    #[error("config file {}: {} invalid setting(s):\n  {}", file.display(), problems.len(),
        problems.iter().map(|p| p.to_string()).collect::<Vec<_>>().join("\n  "))]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Every problem found, in file order.
        problems: Vec<Problem>,
    },
}

/// Collects validation problems so that all of them are reported at once.
#[derive(Debug, Default)]
pub(crate) struct Problems(pub(crate) Vec<Problem>);

impl Problems {
    /// Records a problem with `key`.
    pub(crate) fn add(&mut self, key: impl Into<String>, reason: impl Into<String>) {
        self.0.push(Problem {
            key: key.into(),
            reason: reason.into(),
        });
    }

    /// Requires a finite value in `lo..=hi`: the plausible range of a physical parameter (a value
    /// outside it is a typo or a unit error, and would make the simulation or the controller
    /// meaningless).
    pub(crate) fn within(&mut self, key: &str, value: f64, lo: f64, hi: f64) -> f64 {
        if !(value.is_finite() && value >= lo && value <= hi) {
            self.add(
                key,
                format!("must be a number in [{lo:e}, {hi:e}] (its plausible range), got {value}"),
            );
        }
        value
    }

    /// Requires a finite value.
    pub(crate) fn finite(&mut self, key: &str, value: f64) -> f64 {
        if !value.is_finite() {
            self.add(key, format!("must be a finite number, got {value}"));
        }
        value
    }

    /// Requires an integer in `lo..=hi`, returned as `usize` (clamped when invalid, so that
    /// validation can continue and report every problem).
    pub(crate) fn int_in(&mut self, key: &str, value: i64, lo: i64, hi: i64) -> usize {
        if value < lo || value > hi {
            self.add(
                key,
                format!("must be an integer in {lo}..={hi}, got {value}"),
            );
        }
        value.clamp(lo, hi) as usize
    }
}
