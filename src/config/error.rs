//! Errors of the config: a file that cannot be read or parsed, a value outside its range.

use std::path::{Path, PathBuf};

use crate::base::check::Invalid;

/// A config file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The config file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("cannot write config {path}: {source}")]
    Write {
        /// The config file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown key, a missing key or a value of the wrong type.
    #[error("config {path}: {message}")]
    Parse {
        /// The config file.
        path: PathBuf,
        /// The parser's message: line, column and key.
        message: String,
    },
    /// A value of the right type outside its range.
    #[error("config {path}: key `{key}` = {value}: {reason}")]
    Invalid {
        /// The config file.
        path: PathBuf,
        /// Dotted key, e.g. `gaussian.kernel_size`.
        key: String,
        /// The value as written.
        value: String,
        /// What it must be.
        reason: String,
    },
}

impl ConfigError {
    /// A value of `table` in `path` that its table's check refused.
    pub fn invalid(path: &Path, table: &str, bad: Invalid) -> ConfigError {
        ConfigError::Invalid {
            path: path.to_path_buf(),
            key: format!("{table}.{}", bad.key),
            value: bad.value,
            reason: bad.reason,
        }
    }
}
