//! The files of a synthetic recording, the same for both renderers: the frames
//! (`frames/frame_NNNNNN.png`, rendered in parallel), `frames/timestamps.csv`, `config.toml`
//! (the config that fits the frames) and `truth.csv` (one row of ground truth per frame).

use std::path::{Path, PathBuf};

use image::DynamicImage;
use serde::Serialize;

use crate::io::SinkError;

/// A synthetic recording the writer can lay down: frames with their times and truth, and the
/// config that measures them.
pub trait SynthRecording: Sync {
    /// One row of `truth.csv`.
    type Truth: Serialize;

    /// Frames in the recording.
    fn frame_count(&self) -> usize;

    /// Capture time of frame `index`, s.
    fn frame_time_s(&self, index: usize) -> f64;

    /// Renders frame `index`.
    fn render_frame(&self, index: usize) -> DynamicImage;

    /// The ground truth of frame `index`.
    fn frame_truth(&self, index: usize) -> Self::Truth;

    /// The `config.toml` that fits the frames.
    fn config(&self) -> String;
}

/// File name of frame `index` in the frames folder.
pub fn frame_file_name(index: usize) -> String {
    format!("frame_{index:06}.png")
}

/// What [`write_frames_and_truth`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordingFiles<T> {
    /// The frames folder (with `timestamps.csv`).
    pub frames_dir: PathBuf,
    /// The config that fits the frames.
    pub config_path: PathBuf,
    /// The ground truth.
    pub truth_path: PathBuf,
    /// The truth rows, one per frame.
    pub truth: Vec<T>,
}

/// One row of `timestamps.csv`.
#[derive(Serialize)]
struct Stamp {
    file: String,
    time_s: f64,
}

/// Writes `recording` into `out_dir`: `frames/`, `frames/timestamps.csv`, `config.toml` and
/// `truth.csv`.
///
/// # Errors
/// [`SinkError`] if a file cannot be written.
pub fn write_frames_and_truth<R: SynthRecording>(
    recording: &R,
    out_dir: &Path,
) -> Result<RecordingFiles<R::Truth>, SinkError> {
    use rayon::prelude::*;
    let n = recording.frame_count();
    // 1. The frames, in parallel.
    let frames_dir = out_dir.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|source| SinkError::Io { path: frames_dir.clone(), source })?;
    (0..n).into_par_iter().try_for_each(|i| {
        let path = frames_dir.join(frame_file_name(i));
        recording.render_frame(i).save(&path).map_err(|source| SinkError::Image { path, source })
    })?;
    // 2. Their capture times.
    let stamps: Vec<Stamp> =
        (0..n).map(|i| Stamp { file: frame_file_name(i), time_s: recording.frame_time_s(i) }).collect();
    crate::io::sink::csv::write_all(&frames_dir.join(crate::io::source::TIMESTAMPS_FILE), &stamps)?;
    // 3. The truth.
    let truth: Vec<R::Truth> = (0..n).map(|i| recording.frame_truth(i)).collect();
    let truth_path = out_dir.join("truth.csv");
    crate::io::sink::csv::write_all(&truth_path, &truth)?;
    // 4. The config.
    let config_path = out_dir.join("config.toml");
    write_text(&config_path, &recording.config())?;
    Ok(RecordingFiles { frames_dir, config_path, truth_path, truth })
}

/// Writes `text` to `path`.
///
/// # Errors
/// [`SinkError::Io`] if the file cannot be written.
pub fn write_text(path: &Path, text: &str) -> Result<(), SinkError> {
    std::fs::write(path, text).map_err(|source| SinkError::Io { path: path.to_path_buf(), source })
}
