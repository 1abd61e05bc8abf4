//! Typed errors of the library, one enum per domain. Messages name the file, the row, the
//! frame or the key, and the bad value.

use std::path::PathBuf;

use crate::pipeline::roi::RoiParams;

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
}

/// A config that does not fit the frames.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// The ROI leaves the frame or is too small.
    #[error("[roi] x = {}, y = {}, width = {}, height = {} does not fit in the {frame_width}×{frame_height} frame (at least 8×8 inside it)", roi.x, roi.y, roi.width, roi.height)]
    RoiOutsideFrame {
        /// The configured ROI.
        roi: RoiParams,
        /// Frame width, px.
        frame_width: u32,
        /// Frame height, px.
        frame_height: u32,
    },
    /// C0 is not inside the ROI.
    #[error("[measure] c0_px = [{}, {}] lies outside the ROI (u {}..{}, v {}..{})", c0[0], c0[1], roi.x, roi.x + roi.width - 1, roi.y, roi.y + roi.height - 1)]
    C0OutsideRoi {
        /// The configured C0, frame px.
        c0: [f64; 2],
        /// The configured ROI.
        roi: RoiParams,
    },
}

/// A frame folder that cannot be read as a recording.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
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

/// An output that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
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
    /// An image could not be encoded.
    #[error("cannot write {path}: {source}")]
    Image {
        /// The output file.
        path: PathBuf,
        /// The encoder error.
        source: image::ImageError,
    },
}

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

/// A robot model that cannot be built or evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// Not one of the presets.
    #[error("unknown robot `{name}`: presets are kr90_r2700, kr90_r2900, hp20d (or give a .urdf file or a [[robot.dh]] table)")]
    UnknownPreset {
        /// The name given.
        name: String,
    },
    /// None or several of `preset`, `urdf`, `dh`.
    #[error("[robot] needs exactly one of `preset`, `urdf` or `dh` ({given} given), or --robot")]
    Ambiguous {
        /// How many were given.
        given: usize,
    },
    /// A URDF that cannot be used.
    #[error("URDF {path}: {message}")]
    Urdf {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the link or joint.
        message: String,
    },
    /// Not one angle per joint.
    #[error("robot `{model}` has {expected} joints, {got} angles given")]
    JointCount {
        /// Model name.
        model: String,
        /// Joints of the model.
        expected: usize,
        /// Angles given.
        got: usize,
    },
    /// A NaN or infinite joint angle.
    #[error("joint {index} is {value}")]
    NonFiniteJoint {
        /// 1-based joint index.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// A joint log that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum JointLogError {
    /// The file could not be opened or read.
    #[error("cannot read joint log {path}: {source}")]
    Read {
        /// The log.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A header, row or cell that does not parse.
    #[error("joint log {path}, {place}: {message}")]
    Parse {
        /// The log.
        path: PathBuf,
        /// `header` or `row N` (1-based data row, the header not counted) and the column.
        place: String,
        /// What is wrong.
        message: String,
    },
    /// A plain log without a declared unit.
    #[error("joint log {path}: the unit of the plain `time_s,j1,…` layout is not given: pass --joint-unit deg|rad or set [joints] unit")]
    UnitMissing {
        /// The log.
        path: PathBuf,
    },
    /// Configured joint names the log does not have.
    #[error("joint log {path}: no joint named {missing:?} (the log has {present:?})")]
    UnknownNames {
        /// The log.
        path: PathBuf,
        /// Names not found.
        missing: Vec<String>,
        /// Names the log has.
        present: Vec<String>,
    },
    /// Fewer joint columns than the robot has joints.
    #[error("joint log {path}: {found} joints, the robot has {needed}")]
    TooFewJoints {
        /// The log.
        path: PathBuf,
        /// Joints in the log.
        found: usize,
        /// Joints the robot needs.
        needed: usize,
    },
    /// No usable sample.
    #[error("joint log {path} holds no sample with a finite time and joints")]
    Empty {
        /// The log.
        path: PathBuf,
    },
}
