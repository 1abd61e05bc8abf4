//! Where frames come from. A [`FrameSource`] hands out frames in order, in batches; decoding
//! is left to the caller's workers so it runs in parallel with the pipeline. One module per
//! kind of input: a folder of png or tiff frames ([`folder`]), a video file decoded by ffmpeg
//! ([`video`]), a ROS 1 bag or a ROS 2 MCAP file ([`bag`]), and a folder the camera is still
//! writing into ([`watch`]). [`InputKind::detect`] tells the first three apart by their
//! content, [`open`] opens any of them, [`inspect`] says what one holds.

pub mod bag;
pub mod folder;
mod frame;
mod info;
pub mod video;
pub mod watch;

use std::io::Read;
use std::path::Path;

pub use folder::{FolderSource, FrameTiming, TIMESTAMPS_FILE};
pub(crate) use frame::frame_label;
pub use frame::{Decoded, FrameData, FrameRef, RawEncoding, RawImage, DECODE_BUDGET_BYTES};
pub use info::{BagInfo, FolderInfo, FrameSizeCount, InputInfo, TopicInfo, VideoInfo};

use crate::io::SourceError;

/// A recording's frames, in order.
pub trait FrameSource {
    /// Total frames, when known in advance.
    fn len_hint(&self) -> Option<usize>;
    /// Frame size `(width, height)`, px, fixed for the recording.
    fn frame_size(&self) -> (u32, u32);
    /// Up to `max` next frames; empty when the recording has ended.
    ///
    /// # Errors
    /// [`SourceError`] when the source itself fails (not a single bad frame).
    fn next_batch(&mut self, max: usize) -> Result<Vec<FrameRef>, SourceError>;
    /// Whether every frame went through a lossy codec (a video's H.264): their edges carry an
    /// error their own fit does not show. Frame folders (PNG, TIFF), raw images and lossless
    /// videos (FFV1) are not; a bag's JPEG images are lossy frame by frame
    /// ([`FrameData::is_jpeg`]).
    fn lossy(&self) -> bool {
        false
    }
}

/// What an input path holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputKind {
    /// A folder of frames.
    Folder,
    /// A video file (anything ffmpeg reads).
    Video,
    /// A ROS 1 bag (`#ROSBAG V2.0`).
    Ros1Bag,
    /// A ROS 2 MCAP file (`\x89MCAP0\r\n`).
    Mcap,
}

/// The first bytes of a ROS 1 bag.
const ROS1_MAGIC: &[u8] = b"#ROSBAG V2.0\n";
/// The first bytes of an MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

impl InputKind {
    /// Tells a folder, a ROS 1 bag and an MCAP file apart by their content (the magic bytes,
    /// whatever the extension); any other file is taken for a video, which ffmpeg then reads
    /// or refuses.
    ///
    /// # Errors
    /// [`SourceError::Open`] when the path does not exist or cannot be read.
    pub fn detect(path: &Path) -> Result<InputKind, SourceError> {
        let meta = std::fs::metadata(path).map_err(|source| SourceError::Open { path: path.to_path_buf(), source })?;
        if meta.is_dir() {
            return Ok(InputKind::Folder);
        }
        let mut head = [0u8; 16];
        let mut file =
            std::fs::File::open(path).map_err(|source| SourceError::Open { path: path.to_path_buf(), source })?;
        let mut n = 0;
        while n < head.len() {
            match file.read(&mut head[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(source) => return Err(SourceError::Open { path: path.to_path_buf(), source }),
            }
        }
        let head = &head[..n];
        Ok(if head.starts_with(ROS1_MAGIC) {
            InputKind::Ros1Bag
        } else if head.starts_with(MCAP_MAGIC) {
            InputKind::Mcap
        } else {
            InputKind::Video
        })
    }

    /// The kind's name in messages and in `inspect`.
    pub fn name(self) -> &'static str {
        match self {
            InputKind::Folder => "frame folder",
            InputKind::Video => "video",
            InputKind::Ros1Bag => "ROS 1 bag",
            InputKind::Mcap => "MCAP file",
        }
    }
}

/// How an input is read.
#[derive(Clone, Debug, PartialEq)]
pub struct InputOptions {
    /// A frame rate that overrides the input's own times, frames/s (`--fps`).
    pub fps: Option<f64>,
    /// The rate of a frame folder without `timestamps.csv`, frames/s.
    pub folder_fps: f64,
    /// The bag topic of the images (`sensor_msgs/Image` or `CompressedImage`).
    pub image_topic: Option<String>,
}

impl Default for InputOptions {
    fn default() -> Self {
        InputOptions { fps: None, folder_fps: 55.0, image_topic: None }
    }
}

impl InputOptions {
    /// The folder's timing rule.
    fn folder_timing(&self) -> FrameTiming {
        match self.fps {
            Some(fps) => FrameTiming::Fps(fps),
            None => FrameTiming::TimestampsOr(self.folder_fps),
        }
    }
}

/// Opens `path` as the kind it is.
///
/// # Errors
/// [`SourceError`] when the input cannot be opened or holds no frames.
pub fn open(path: &Path, options: &InputOptions) -> Result<Box<dyn FrameSource>, SourceError> {
    Ok(match InputKind::detect(path)? {
        InputKind::Folder => Box::new(FolderSource::open(path, options.folder_timing())?),
        InputKind::Video => Box::new(video::VideoSource::open(path, options)?),
        kind @ (InputKind::Ros1Bag | InputKind::Mcap) => Box::new(bag::BagSource::open(path, kind, options)?),
    })
}

/// What `path` holds, without measuring it.
///
/// # Errors
/// [`SourceError`] when the input cannot be read.
pub fn inspect(path: &Path, options: &InputOptions) -> Result<InputInfo, SourceError> {
    Ok(match InputKind::detect(path)? {
        InputKind::Folder => InputInfo::Folder(folder::inspect(path, options.folder_timing())?),
        InputKind::Video => InputInfo::Video(video::inspect(path)?),
        kind @ (InputKind::Ros1Bag | InputKind::Mcap) => InputInfo::Bag(bag::inspect(path, kind)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_by_content_not_extension() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, bytes: &[u8]| {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        };
        assert_eq!(InputKind::detect(dir.path()).unwrap(), InputKind::Folder);
        assert_eq!(InputKind::detect(&write("a.mp4", b"#ROSBAG V2.0\nrest")).unwrap(), InputKind::Ros1Bag);
        assert_eq!(InputKind::detect(&write("a.bag", b"\x89MCAP0\r\nrest")).unwrap(), InputKind::Mcap);
        assert_eq!(InputKind::detect(&write("a.mcap", b"")).unwrap(), InputKind::Video);
        assert!(matches!(InputKind::detect(&dir.path().join("missing")), Err(SourceError::Open { .. })));
    }
}
