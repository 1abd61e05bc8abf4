//! Errors of sources and sinks: an input that cannot be read as a recording, a frame that
//! cannot be decoded, an output that cannot be written.

use std::path::PathBuf;

pub use crate::io::source::bag::BagError;
pub use crate::io::source::video::VideoError;
pub use crate::io::source::watch::WatchError;

/// An input that cannot be read as a recording.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The input path does not exist or cannot be read.
    #[error("cannot open input {path}: {source}")]
    Open {
        /// The path given.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A video file that cannot be read.
    #[error(transparent)]
    Video(#[from] VideoError),
    /// A ROS 1 bag or MCAP file that cannot be read.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A watched folder that cannot be followed.
    #[error(transparent)]
    Watch(#[from] WatchError),
    /// The folder does not exist or is not a folder.
    #[error("frames folder {path}: {reason}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// Why it cannot be used.
        reason: String,
    },
    /// The folder has no png or tiff files.
    #[error("frames folder {0} holds no .png, .tif or .tiff frames")]
    NoFrames(PathBuf),
    /// No frame's header could be read, so the frame size is unknown.
    #[error("none of the {count} frames in {path} could be read; first failure: {first}")]
    NoReadableFrame {
        /// The folder.
        path: PathBuf,
        /// Frames tried.
        count: usize,
        /// The first file's error.
        first: String,
    },
    /// Frames of different sizes in one recording.
    #[error("frame {file} is {width}×{height} but {first_file} is {first_width}×{first_height}: all frames of a recording must have one size")]
    SizeMismatch {
        /// The odd frame.
        file: String,
        /// Its width, px.
        width: u32,
        /// Its height, px.
        height: u32,
        /// The first frame.
        first_file: String,
        /// Its width, px.
        first_width: u32,
        /// Its height, px.
        first_height: u32,
    },
    /// A bad `timestamps.csv`.
    #[error("{path}, row {row}: {reason}")]
    Timestamps {
        /// The timestamps file.
        path: PathBuf,
        /// 1-based row in the file.
        row: usize,
        /// What is wrong.
        reason: String,
    },
    /// `timestamps.csv` has no time for a frame.
    #[error("{path} has no time for frame {file}; add it, or remove the file and give a frame rate")]
    MissingTimestamp {
        /// The timestamps file.
        path: PathBuf,
        /// The frame without a time.
        file: String,
    },
    /// Any other I/O failure.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// One frame that cannot be read or decoded: its row says why.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The image file or bytes cannot be read or decoded.
    #[error(transparent)]
    Image(#[from] image::ImageError),
    /// Raw pixels that do not fill the size they claim.
    #[error("raw {encoding} image {width}×{height} with rows of {step} bytes does not fit in {found} bytes")]
    RawLayout {
        /// The pixel layout.
        encoding: &'static str,
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// Bytes per row.
        step: usize,
        /// Bytes there are.
        found: usize,
    },
    /// The source holds the frame but cannot deliver it.
    #[error("{0}")]
    Unreadable(String),
    /// The frame's header declares another size than the recording's.
    #[error("declared {width}×{height}, not the recording's size")]
    SizeMismatch {
        /// Declared width, px.
        width: u32,
        /// Declared height, px.
        height: u32,
    },
    /// The frame alone declares more decoded bytes than all workers may hold together.
    #[error("declares {declared} decoded bytes, over the decode budget of {budget} bytes")]
    OverBudget {
        /// Bytes its header declares (width × height × bytes per pixel).
        declared: u64,
        /// The budget, bytes.
        budget: u64,
    },
}

/// An output that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// The output folder cannot be created.
    #[error("cannot create output folder {path}: {source}")]
    CreateFolder {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// I/O on the output file.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The output file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The CSV writer failed.
    #[error("cannot write {path}: {source}")]
    Csv {
        /// The output file.
        path: PathBuf,
        /// The CSV error.
        source: csv::Error,
    },
    /// Another process is writing the output folder.
    #[error("{out_dir} is being written by another beadscope run (its .beadscope-lock is held): wait for it, or use another --out")]
    Busy {
        /// The output folder.
        out_dir: PathBuf,
    },
    /// An image could not be encoded.
    #[error("cannot write {path}: {source}")]
    Image {
        /// The output file.
        path: PathBuf,
        /// The encoder error.
        source: image::ImageError,
    },
}

/// A run's output set cannot be trusted or read.
#[derive(Debug, thiserror::Error)]
pub enum SetError {
    /// The folder holds no manifest: no complete run wrote it.
    #[error(
        "{out_dir} holds no run.json: it is not the complete output of a run (measure the recording into it again)"
    )]
    NoManifest {
        /// The output folder.
        out_dir: PathBuf,
    },
    /// The manifest cannot be parsed.
    #[error("{path}: not a beadscope manifest: {why}")]
    Manifest {
        /// `run.json`.
        path: PathBuf,
        /// The parser's message.
        why: String,
    },
    /// A file the manifest names is missing or differs from what it says.
    #[error("{path} is missing or changed since its run wrote it ({manifest} says otherwise): measure again")]
    Changed {
        /// The file.
        path: PathBuf,
        /// `run.json`.
        manifest: PathBuf,
    },
    /// An input or output file cannot be read.
    #[error("cannot read {path}: {source}")]
    Input {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An interrupted commit cannot be finished.
    #[error("cannot finish the interrupted commit in {out_dir}: {source}")]
    Commit {
        /// The output folder.
        out_dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}
