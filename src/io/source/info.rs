//! What an input holds ([`crate::io::source::inspect`]): printed as text, or as JSON with
//! serde.

use std::fmt;
use std::path::PathBuf;

use serde::Serialize;

/// What an input holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum InputInfo {
    /// A folder of frames.
    Folder(FolderInfo),
    /// A video file.
    Video(VideoInfo),
    /// A ROS 1 bag or an MCAP file.
    Bag(BagInfo),
}

/// A frame folder.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FolderInfo {
    /// The folder.
    pub path: PathBuf,
    /// Frame files.
    pub frames: usize,
    /// Frames whose header cannot be read.
    pub unreadable: usize,
    /// The sizes and depths found, with how many frames have each.
    pub sizes: Vec<FrameSizeCount>,
    /// The first frame's time, s.
    pub first_time_s: f64,
    /// The last frame's time, s.
    pub last_time_s: f64,
    /// Where the times come from: `timestamps.csv` or a rate.
    pub timing: String,
}

/// Frames of one size and depth.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct FrameSizeCount {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Pixel type, as the image crate names it (`L8`, `L16`, `Rgb8`, …).
    pub depth: String,
    /// Frames.
    pub count: usize,
}

/// A video file, as ffprobe reads it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VideoInfo {
    /// The file.
    pub path: PathBuf,
    /// The container (`mov,mp4,m4a,3gp,3g2,mj2`, `matroska,webm`, …).
    pub container: String,
    /// The video stream's codec (`h264`, `ffv1`, …).
    pub codec: String,
    /// Its pixel format (`yuv420p`, `gray16le`, …).
    pub pixel_format: String,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Frames, counted from the stream where the container does not say.
    pub frames: Option<u64>,
    /// Average frame rate, frames/s.
    pub fps: Option<f64>,
    /// Duration, s.
    pub duration_s: Option<f64>,
    /// Whether frames are measured in 16 bits (`gray16le`) or 8.
    pub bits: u8,
}

/// A ROS 1 bag or an MCAP file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BagInfo {
    /// The file.
    pub path: PathBuf,
    /// `ros1` or `mcap`.
    pub format: String,
    /// Messages in all topics.
    pub messages: u64,
    /// The earliest message, s (the bag's clock).
    pub start_s: Option<f64>,
    /// The latest message, s.
    pub end_s: Option<f64>,
    /// Its topics, by name.
    pub topics: Vec<TopicInfo>,
}

/// One topic of a bag.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TopicInfo {
    /// The topic (`/camera/image_raw`).
    pub topic: String,
    /// The message type (`sensor_msgs/Image`, `sensor_msgs/msg/Image`).
    #[serde(rename = "type")]
    pub message_type: String,
    /// Messages.
    pub count: u64,
    /// The first message's time, s (the bag's clock: receive or log time).
    pub start_s: Option<f64>,
    /// The last message's time, s.
    pub end_s: Option<f64>,
}

/// `12.345 s` or `-`.
fn seconds(t: Option<f64>) -> String {
    t.map_or_else(|| "-".to_string(), |t| format!("{t:.3} s"))
}

impl fmt::Display for InputInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InputInfo::Folder(i) => {
                writeln!(f, "{}: frame folder, {} frames ({} unreadable)", i.path.display(), i.frames, i.unreadable)?;
                for s in &i.sizes {
                    writeln!(f, "  {}×{} {}: {} frames", s.width, s.height, s.depth, s.count)?;
                }
                writeln!(f, "  times {:.3}–{:.3} s from {}", i.first_time_s, i.last_time_s, i.timing)
            }
            InputInfo::Video(i) => {
                writeln!(
                    f,
                    "{}: video ({}), {} {} {}×{}",
                    i.path.display(),
                    i.container,
                    i.codec,
                    i.pixel_format,
                    i.width,
                    i.height
                )?;
                let frames = i.frames.map_or_else(|| "-".to_string(), |n| n.to_string());
                let fps = i.fps.map_or_else(|| "-".to_string(), |r| format!("{r:.3}"));
                writeln!(
                    f,
                    "  {frames} frames at {fps} frames/s, duration {}, measured in {} bits",
                    seconds(i.duration_s),
                    i.bits
                )
            }
            InputInfo::Bag(i) => {
                writeln!(
                    f,
                    "{}: {} bag, {} messages, {} to {}",
                    i.path.display(),
                    i.format,
                    i.messages,
                    seconds(i.start_s),
                    seconds(i.end_s)
                )?;
                for t in &i.topics {
                    writeln!(
                        f,
                        "  {} [{}]: {} messages, {} to {}",
                        t.topic,
                        t.message_type,
                        t.count,
                        seconds(t.start_s),
                        seconds(t.end_s)
                    )?;
                }
                Ok(())
            }
        }
    }
}
