//! A video file, decoded by the `ffmpeg` program in a child process.
//! (Being written: this placeholder refuses every video.)

use std::path::{Path, PathBuf};

use crate::io::source::{FrameRef, FrameSource, InputOptions, VideoInfo};
use crate::io::SourceError;

/// A video that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// Video input is not built yet.
    #[error("{path}: video input is not available in this build")]
    Unsupported {
        /// The file.
        path: PathBuf,
    },
}

/// Frames of a video file, streamed from ffmpeg.
#[derive(Debug)]
pub struct VideoSource {
    size: (u32, u32),
}

impl VideoSource {
    /// Opens `path` with ffprobe and starts ffmpeg.
    ///
    /// # Errors
    /// [`VideoError`] when the file is not a video ffmpeg reads.
    pub fn open(path: &Path, _options: &InputOptions) -> Result<VideoSource, SourceError> {
        Err(VideoError::Unsupported { path: path.to_path_buf() }.into())
    }
}

impl FrameSource for VideoSource {
    fn len_hint(&self) -> Option<usize> {
        None
    }

    fn frame_size(&self) -> (u32, u32) {
        self.size
    }

    fn next_batch(&mut self, _max: usize) -> Result<Vec<FrameRef>, SourceError> {
        Ok(Vec::new())
    }
}

/// What the video holds, from ffprobe.
///
/// # Errors
/// [`VideoError`] when the file is not a video ffprobe reads.
pub fn inspect(path: &Path) -> Result<VideoInfo, SourceError> {
    Err(VideoError::Unsupported { path: path.to_path_buf() }.into())
}
