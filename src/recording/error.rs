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
    /// A run's own output that cannot be read back (to judge it against the spec).
    #[error(transparent)]
    Table(#[from] crate::base::table::TableError),
    /// The run was stopped from outside (Ctrl-C); its state is kept to be resumed.
    #[error("interrupted after {frames} frames; go on with the same command and --resume")]
    Interrupted {
        /// Frames done.
        frames: usize,
    },
    /// An interrupted run cannot be resumed.
    #[error("cannot resume the run in {out_dir}: {why}")]
    Resume {
        /// The output folder.
        out_dir: std::path::PathBuf,
        /// Why not.
        why: String,
    },
}
