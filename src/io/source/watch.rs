//! A folder the camera software is still writing into: each frame is handed out once its
//! file is complete. (Being written.)

use std::path::PathBuf;

/// A watched folder that cannot be followed.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    /// Watching is not built yet.
    #[error("{path}: watching a folder is not available in this build")]
    Unsupported {
        /// The folder.
        path: PathBuf,
    },
}
