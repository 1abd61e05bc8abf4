//! Errors of the config: a file that cannot be read or parsed, a value outside its range.

use std::path::PathBuf;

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
    /// An `[ekf]` covariance that is not one.
    #[error("config {path}: key `{key}` = {value}: {source}")]
    Covariance {
        /// The config file.
        path: PathBuf,
        /// Dotted key, e.g. `ekf.process_covariance`.
        key: &'static str,
        /// The matrix as read.
        value: String,
        /// What is wrong with it.
        source: crate::estimation::CovarianceError,
    },
}
