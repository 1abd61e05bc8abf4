//! The failure of a whole run: config, setup, source or sink.

use crate::config::ConfigError;
use crate::io::{SinkError, SourceError};
use crate::vision::SetupError;

/// Any failure of a whole run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad config.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Config that does not fit the frames.
    #[error("{0}")]
    Setup(#[from] SetupError),
    /// Bad frame folder.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// Output failure.
    #[error(transparent)]
    Sink(#[from] SinkError),
}
