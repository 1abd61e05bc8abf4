//! ROS 1 bags and ROS 2 MCAP files: the frames of an image topic ([`BagSource`]), the joint
//! states of another ([`joint_log`]), and what topics a file holds ([`inspect`]).
//!
//! The containers are read by the `rosbag` (`ros1.rs`) and `mcap` (`mcap.rs`) crates; the
//! messages in them are decoded here, from the ROS 1 serialization (`ros1_wire.rs`) or from
//! CDR (`cdr.rs`), into [`messages`].
//!
//! Clocks: a message's time is its header stamp, or, where the publisher left the stamp
//! zero, the time the bag recorded it (ROS 1 receive time, MCAP log time). Frame times count
//! from the first image message's time, so the first frame is at 0 s, and the joint states
//! are put on the very same origin: both topics share the bag's clock and no clock offset is
//! needed (the config's `[joints] clock_offset_s` still applies when set).

mod cdr;
mod joint_topic;
mod mcap;
pub mod messages;
mod ros1;
mod ros1_wire;
mod wire;

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use messages::{CompressedImage, Image, JointState, MessageKind};
pub use wire::WireError;

use crate::io::source::{BagInfo, FrameData, FrameRef, FrameSource, InputKind, InputOptions, TopicInfo};
use crate::io::SourceError;
use crate::kinematics::joints::{JointLog, JointParams};

/// A bag that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The container is damaged or not what it claims.
    #[error("{path}{}: {reason}", offset.map_or(String::new(), |o| format!(", at byte {o}")))]
    Container {
        /// The file.
        path: PathBuf,
        /// Where, bytes from the file's start, when known.
        offset: Option<u64>,
        /// What is wrong.
        reason: String,
    },
    /// A bag whose index lies beyond its end.
    #[error("{path}: truncated: {len} bytes, but its index starts at byte {expected} (reindex or re-record it)")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Its length, bytes.
        len: u64,
        /// Where its index section should start.
        expected: u64,
    },
    /// No topic of that name.
    #[error("{path}: no topic {topic}; the topics are: {topics}")]
    NoTopic {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The topics there are, with their types.
        topics: String,
    },
    /// A topic of another type than asked for.
    #[error("{path}: topic {topic} is {type_name}, not {wanted}")]
    WrongType {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its type.
        type_name: String,
        /// The types wanted.
        wanted: &'static str,
    },
    /// No image topic, or several, and none named.
    #[error("{path}: {reason}; give the topic with --image-topic (the topics are: {topics})")]
    ImageTopic {
        /// The file.
        path: PathBuf,
        /// `no image topic` or `3 image topics`.
        reason: String,
        /// The topics there are, with their types.
        topics: String,
    },
    /// A topic without a usable message.
    #[error("{path}: topic {topic} has no {what}")]
    Empty {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What is missing (`messages`, `decodable image`).
        what: String,
    },
    /// A topic's messages in a serialization beadscope does not read.
    #[error("{path}: topic {topic}: message encoding `{encoding}` is not supported (cdr or ros1)")]
    MessageEncoding {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its encoding.
        encoding: String,
    },
    /// The first image's encoding is not read.
    #[error("{path}: topic {topic}: {reason}")]
    ImageEncoding {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Which encoding, and which are read.
        reason: String,
    },
    /// A message that does not decode where the whole topic depends on it.
    #[error("{path}: topic {topic}, message {index}: {source}")]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// 0-based message on the topic.
        index: usize,
        /// What is wrong.
        source: WireError,
    },
    /// Joint states that cannot become a joint log.
    #[error("{path}: topic {topic}: {source}")]
    JointLog {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Why.
        source: Box<crate::kinematics::JointLogError>,
    },
    /// A reader crate panicked on this file (caught).
    #[error("{path}: the reader failed while {during} (the file is damaged)")]
    Panicked {
        /// The file.
        path: PathBuf,
        /// What was being read.
        during: &'static str,
    },
}

/// Runs a call into a container crate, turning a panic into [`BagError::Panicked`]. The
/// inputs are validated first where the crates' limits are known (`ros1.rs`, `mcap.rs`); this
/// guard is for what validation misses on a damaged file.
fn guard<T>(path: &Path, during: &'static str, f: impl FnOnce() -> T) -> Result<T, BagError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
        .map_err(|_| BagError::Panicked { path: path.to_path_buf(), during })
}

/// One topic of a file as the container says.
#[derive(Clone, Debug)]
struct TopicEntry {
    topic: String,
    type_name: String,
    /// `ros1` or `cdr` (MCAP channels may carry either).
    encoding: String,
    /// ROS 1 connection ids.
    conns: Vec<u32>,
    count: u64,
    start_ns: Option<u64>,
    end_ns: Option<u64>,
}

impl TopicEntry {
    fn new(topic: &str, type_name: &str, encoding: &str) -> TopicEntry {
        TopicEntry {
            topic: topic.to_string(),
            type_name: type_name.to_string(),
            encoding: encoding.to_string(),
            conns: Vec::new(),
            count: 0,
            start_ns: None,
            end_ns: None,
        }
    }

    fn widen(&mut self, t_ns: u64) {
        self.start_ns = Some(self.start_ns.map_or(t_ns, |s| s.min(t_ns)));
        self.end_ns = Some(self.end_ns.map_or(t_ns, |e| e.max(t_ns)));
    }

    fn kind(&self) -> Option<MessageKind> {
        MessageKind::of(&self.type_name)
    }
}

/// A file's topics.
#[derive(Clone, Debug)]
struct Catalog {
    topics: Vec<TopicEntry>,
}

impl Catalog {
    /// `"/a [sensor_msgs/Image], /b [sensor_msgs/JointState]"`, or `none`.
    fn listing(&self) -> String {
        if self.topics.is_empty() {
            return "none".into();
        }
        self.topics.iter().map(|t| format!("{} [{}]", t.topic, t.type_name)).collect::<Vec<_>>().join(", ")
    }

    fn find(&self, path: &Path, topic: &str) -> Result<&TopicEntry, BagError> {
        self.topics.iter().find(|t| t.topic == topic).ok_or_else(|| BagError::NoTopic {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            topics: self.listing(),
        })
    }

    /// The image topic: the one named, or the only one there is.
    fn image_topic(&self, path: &Path, name: Option<&str>) -> Result<&TopicEntry, BagError> {
        let t = match name {
            Some(name) => self.find(path, name)?,
            None => {
                let images: Vec<&TopicEntry> =
                    self.topics.iter().filter(|t| t.kind().is_some_and(MessageKind::is_image)).collect();
                match images.as_slice() {
                    [one] => *one,
                    [] => return Err(self.image_topic_error(path, "no image topic".into())),
                    many => return Err(self.image_topic_error(path, format!("{} image topics", many.len()))),
                }
            }
        };
        match t.kind() {
            Some(k) if k.is_image() => Ok(t),
            _ => Err(BagError::WrongType {
                path: path.to_path_buf(),
                topic: t.topic.clone(),
                type_name: t.type_name.clone(),
                wanted: "sensor_msgs/Image or sensor_msgs/CompressedImage",
            }),
        }
    }

    fn image_topic_error(&self, path: &Path, reason: String) -> BagError {
        BagError::ImageTopic { path: path.to_path_buf(), reason, topics: self.listing() }
    }
}

/// Messages of one topic, in the file's order, a few at a time.
trait MessageStream {
    /// Reads on and hands each message of the topic to `out` (receive or log time, ns since
    /// the epoch; the serialized message) until at least one was handed, or the file ends:
    /// false then.
    fn pump(&mut self, out: &mut dyn FnMut(u64, &[u8])) -> Result<bool, BagError>;
}

/// How a topic's messages are serialized.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Serialization {
    Ros1,
    Cdr,
}

impl Serialization {
    fn of(path: &Path, topic: &TopicEntry) -> Result<Serialization, BagError> {
        match topic.encoding.as_str() {
            "ros1" => Ok(Serialization::Ros1),
            "cdr" => Ok(Serialization::Cdr),
            other => Err(BagError::MessageEncoding {
                path: path.to_path_buf(),
                topic: topic.topic.clone(),
                encoding: other.to_string(),
            }),
        }
    }
}

/// Decodes one message of type `T` in either serialization.
macro_rules! decode_as {
    ($ty:ident, $ser:expr, $data:expr) => {
        match $ser {
            Serialization::Ros1 => $ty::decode(&mut ros1_wire::Ros1Reader::new($data)),
            Serialization::Cdr => cdr::CdrReader::new($data).and_then(|mut r| $ty::decode(&mut r)),
        }
    };
}

/// A message's time, ns since the epoch: its header stamp, else the receive or log time.
fn message_time_ns(ser: Serialization, receive_ns: u64, data: &[u8]) -> i64 {
    use wire::Wire;
    let stamp = match ser {
        Serialization::Ros1 => ros1_wire::Ros1Reader::new(data).header().ok(),
        Serialization::Cdr => cdr::CdrReader::new(data).and_then(|mut r| r.header()).ok(),
    }
    .and_then(|h| h.stamp_ns);
    stamp.unwrap_or(i64::try_from(receive_ns).unwrap_or(i64::MAX))
}

/// An open file's stream of one topic.
struct Opened {
    stream: Box<dyn MessageStream>,
}

/// Opens `path` and streams the topic `pick` chooses from its catalog.
fn open_topic(
    path: &Path,
    kind: InputKind,
    pick: impl FnOnce(&Catalog) -> Result<TopicEntry, BagError>,
) -> Result<(Opened, TopicEntry), BagError> {
    match kind {
        InputKind::Mcap => {
            let catalog = mcap::catalog(path, false)?;
            let topic = pick(&catalog)?;
            let stream = mcap::McapStream::open(path, Some(&topic.topic))?;
            Ok((Opened { stream: Box::new(stream) }, topic))
        }
        _ => {
            let mut bag = ros1::Ros1Bag::open(path)?;
            let catalog = bag.catalog(false)?;
            let topic = pick(&catalog)?;
            let stream = bag.stream(topic.conns.clone());
            Ok((Opened { stream: Box::new(stream) }, topic))
        }
    }
}

/// Turns image messages into frames.
#[derive(Clone, Debug)]
struct FrameMaker {
    topic: String,
    kind: MessageKind,
    ser: Serialization,
    /// The first image's time, ns.
    origin_ns: Option<i64>,
    fps: Option<f64>,
    /// The recording's frame size, once known.
    size: Option<(u32, u32)>,
    next_index: usize,
    /// The first frame's encoding, when it is not one beadscope reads.
    first_encoding_error: Option<String>,
}

impl FrameMaker {
    fn frame(&mut self, receive_ns: u64, data: &[u8]) -> FrameRef {
        let index = self.next_index;
        self.next_index += 1;
        let t_ns = message_time_ns(self.ser, receive_ns, data);
        let origin = *self.origin_ns.get_or_insert(t_ns);
        let time_s = match self.fps {
            Some(fps) => index as f64 / fps,
            None => t_ns.saturating_sub(origin) as f64 / 1e9,
        };
        let data = self.frame_data(index, data);
        FrameRef::new(index, crate::io::source::frame_label(index), time_s, data)
    }

    fn frame_data(&mut self, index: usize, data: &[u8]) -> FrameData {
        let unreadable = |e: WireError| FrameData::Unreadable(format!("message {index} on {}: {e}", self.topic));
        let frame = match self.kind {
            MessageKind::Image => match decode_as!(Image, self.ser, data) {
                Ok(img) => {
                    if index == 0 && img.raw_encoding().is_none() {
                        self.first_encoding_error = Some(messages::unsupported_encoding(img.encoding));
                    }
                    img.frame_data()
                }
                Err(e) => return unreadable(e),
            },
            _ => match decode_as!(CompressedImage, self.ser, data) {
                Ok(img) => FrameData::Encoded(img.data.into()),
                Err(e) => return unreadable(e),
            },
        };
        // A frame of another size than the recording's keeps its row, with the reason.
        let probe = FrameRef::new(index, String::new(), 0.0, frame);
        match (probe.dimensions(), self.size) {
            (Ok(s), None) => self.size = Some(s),
            (Ok(s), Some(size)) if s != size => {
                return FrameData::Unreadable(format!(
                    "frame is {}×{} but the recording's frames are {}×{}",
                    s.0, s.1, size.0, size.1
                ))
            }
            _ => {}
        }
        probe.data
    }
}

/// The frames of one image topic of a bag, read a chunk (ROS 1) or a message (MCAP) at a
/// time.
pub struct BagSource {
    stream: Box<dyn MessageStream>,
    maker: FrameMaker,
    pending: VecDeque<FrameRef>,
    count: Option<usize>,
    size: (u32, u32),
    ended: bool,
}

impl std::fmt::Debug for BagSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagSource").field("maker", &self.maker).field("count", &self.count).finish_non_exhaustive()
    }
}

/// How many frames are read ahead at most to find the recording's frame size.
const SIZE_PROBE_FRAMES: usize = 64;

impl BagSource {
    /// Opens `path` (a ROS 1 bag or an MCAP file, as `kind` says) for `options.image_topic`,
    /// or for its only image topic, and reads its first frames for their size.
    ///
    /// # Errors
    /// [`BagError`] when the file or the topic cannot be read, the topic is missing (the
    /// error lists the topics there are) or is not an image topic, or its first frame's
    /// encoding is not supported.
    pub fn open(path: &Path, kind: InputKind, options: &InputOptions) -> Result<BagSource, SourceError> {
        let (opened, topic) = open_topic(path, kind, |c| c.image_topic(path, options.image_topic.as_deref()).cloned())?;
        let ser = Serialization::of(path, &topic)?;
        let maker = FrameMaker {
            topic: topic.topic.clone(),
            kind: topic.kind().unwrap_or(MessageKind::Image),
            ser,
            origin_ns: None,
            fps: options.fps,
            size: None,
            next_index: 0,
            first_encoding_error: None,
        };
        let mut source = BagSource {
            stream: opened.stream,
            maker,
            pending: VecDeque::new(),
            count: usize::try_from(topic.count).ok().filter(|&n| n > 0),
            size: (0, 0),
            ended: false,
        };
        source.fill(1)?;
        if let Some(reason) = source.maker.first_encoding_error.take() {
            return Err(BagError::ImageEncoding { path: path.to_path_buf(), topic: topic.topic, reason }.into());
        }
        while source.maker.size.is_none() && !source.ended && source.pending.len() < SIZE_PROBE_FRAMES {
            let n = source.pending.len() + 1;
            source.fill(n)?;
        }
        match source.maker.size {
            Some(size) => source.size = size,
            None => {
                let what = match source.pending.front() {
                    None => "messages".to_string(),
                    Some(f) => format!(
                        "decodable image in its first {} messages; the first: {}",
                        source.pending.len(),
                        f.decode().err().map_or_else(String::new, |e| e.to_string())
                    ),
                };
                return Err(BagError::Empty { path: path.to_path_buf(), topic: topic.topic, what }.into());
            }
        }
        Ok(source)
    }

    /// Reads on until `n` frames are pending or the topic ends.
    fn fill(&mut self, n: usize) -> Result<(), BagError> {
        let (maker, pending) = (&mut self.maker, &mut self.pending);
        while pending.len() < n && !self.ended {
            self.ended = !self.stream.pump(&mut |t, d| pending.push_back(maker.frame(t, d)))?;
        }
        Ok(())
    }
}

impl FrameSource for BagSource {
    fn len_hint(&self) -> Option<usize> {
        self.count
    }

    fn frame_size(&self) -> (u32, u32) {
        self.size
    }

    fn next_batch(&mut self, max: usize) -> Result<Vec<FrameRef>, SourceError> {
        let max = max.max(1);
        self.fill(max)?;
        let n = max.min(self.pending.len());
        Ok(self.pending.drain(..n).collect())
    }
}

/// The bag's topics with their types, message counts and time ranges (every message's
/// receive or log time, s since the epoch).
///
/// # Errors
/// [`BagError`] when the file cannot be read.
pub fn inspect(path: &Path, kind: InputKind) -> Result<BagInfo, SourceError> {
    let (catalog, format) = match kind {
        InputKind::Mcap => (mcap::catalog(path, true)?, "mcap"),
        _ => (ros1::Ros1Bag::open(path)?.catalog(true)?, "ros1"),
    };
    let s = |t: Option<u64>| t.map(|t| t as f64 * 1e-9);
    let topics: Vec<TopicInfo> = catalog
        .topics
        .iter()
        .map(|t| TopicInfo {
            topic: t.topic.clone(),
            message_type: t.type_name.clone(),
            count: t.count,
            start_s: s(t.start_ns),
            end_s: s(t.end_ns),
        })
        .collect();
    Ok(BagInfo {
        path: path.to_path_buf(),
        format: format.to_string(),
        messages: catalog.topics.iter().map(|t| t.count).sum(),
        start_s: s(catalog.topics.iter().filter_map(|t| t.start_ns).min()),
        end_s: s(catalog.topics.iter().filter_map(|t| t.end_ns).max()),
        topics,
    })
}

/// The joint states of `joint_topic` as a joint log on the images' clock: the same time origin
/// as [`BagSource`]'s frames of `options.image_topic`, so `clock_offset_s` is 0 unless the config
/// says otherwise. Joints are matched to `chain_joints` (the robot's joint names, chain order)
/// by name where the messages carry names, else taken in `params.names` or message order.
///
/// # Errors
/// [`BagError`] when the topic is missing, of another type, or holds no usable sample.
pub fn joint_log(
    path: &Path,
    kind: InputKind,
    options: &InputOptions,
    joint_topic: &str,
    params: &JointParams,
    chain_joints: &[&str],
) -> Result<JointLog, SourceError> {
    // 1. The time origin: the first image's time, as the frames have it.
    let origin_ns = image_origin_ns(path, kind, options)?;
    // 2. The joint topic.
    let (mut opened, topic) = open_topic(path, kind, |c| c.find(path, joint_topic).cloned())?;
    if topic.kind() != Some(MessageKind::JointState) {
        return Err(BagError::WrongType {
            path: path.to_path_buf(),
            topic: topic.topic,
            type_name: topic.type_name,
            wanted: "sensor_msgs/JointState",
        }
        .into());
    }
    let ser = Serialization::of(path, &topic)?;
    // 3. Every message, matched to the chain's joints by name.
    let mut matcher = joint_topic::JointMatcher::new(params, chain_joints);
    let mut index = 0usize;
    while opened.stream.pump(&mut |receive_ns, data| {
        let t_s = message_time_ns(ser, receive_ns, data).saturating_sub(origin_ns) as f64 / 1e9;
        match decode_as!(JointState, ser, data) {
            Ok(js) => matcher.push(index, t_s, &js),
            Err(_) => matcher.push_bad(index, Some(t_s)),
        }
        index += 1;
    })? {}
    if index == 0 {
        return Err(BagError::Empty { path: path.to_path_buf(), topic: topic.topic, what: "messages".into() }.into());
    }
    let label = PathBuf::from(format!("{}:{}", path.display(), topic.topic));
    matcher
        .into_log(&label, params)
        .map_err(|e| BagError::JointLog { path: path.to_path_buf(), topic: topic.topic, source: Box::new(e) }.into())
}

/// The time of the first message of the image topic, ns since the epoch.
fn image_origin_ns(path: &Path, kind: InputKind, options: &InputOptions) -> Result<i64, BagError> {
    let (mut opened, topic) = open_topic(path, kind, |c| c.image_topic(path, options.image_topic.as_deref()).cloned())?;
    let ser = Serialization::of(path, &topic)?;
    let mut origin = None;
    while origin.is_none()
        && opened.stream.pump(&mut |t, d| {
            origin.get_or_insert(message_time_ns(ser, t, d));
        })?
    {}
    origin.ok_or(BagError::Empty { path: path.to_path_buf(), topic: topic.topic, what: "messages".into() })
}
