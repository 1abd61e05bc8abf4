//! The messages beadscope reads from bags, decoded from either serialization (ROS 1 or CDR):
//! `sensor_msgs/Image`, `sensor_msgs/CompressedImage` and `sensor_msgs/JointState` (ROS 2
//! names them `sensor_msgs/msg/Image` …). Fields after the last one needed are not read.

use super::wire::{Wire, WireError};
use crate::io::source::{FrameData, RawEncoding, RawImage};

/// `std_msgs/Header`, as far as beadscope uses it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header<'a> {
    /// The stamp, ns since the epoch; `None` when the publisher left it zero.
    pub stamp_ns: Option<i64>,
    /// The frame id.
    pub frame_id: &'a str,
}

impl<'a> Header<'a> {
    /// A header from its stamp's seconds and nanoseconds (0 and 0: no stamp).
    pub fn new(sec: i64, nanosec: u32, frame_id: &'a str) -> Header<'a> {
        let stamp_ns = (sec != 0 || nanosec != 0).then(|| sec * 1_000_000_000 + i64::from(nanosec));
        Header { stamp_ns, frame_id }
    }
}

/// `sensor_msgs/Image`.
#[derive(Clone, Debug, PartialEq)]
pub struct Image<'a> {
    /// Its header.
    pub header: Header<'a>,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// The pixel layout's name (`mono8`, `mono16`, `bgr8`, …).
    pub encoding: &'a str,
    /// Multi-byte pixels are big-endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: &'a [u8],
}

/// `sensor_msgs/CompressedImage`.
#[derive(Clone, Debug, PartialEq)]
pub struct CompressedImage<'a> {
    /// Its header.
    pub header: Header<'a>,
    /// `png`, `jpeg`, or image_transport's `mono16; png compressed` …
    pub format: &'a str,
    /// The encoded image.
    pub data: &'a [u8],
}

/// `sensor_msgs/JointState`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointState<'a> {
    /// Its header.
    pub header: Header<'a>,
    /// Joint names (may be empty).
    pub name: Vec<&'a str>,
    /// Angles, rad (revolute joints).
    pub position: Vec<f64>,
    /// Velocities, rad/s (often empty).
    pub velocity: Vec<f64>,
    /// Efforts (often empty).
    pub effort: Vec<f64>,
}

impl<'a> Image<'a> {
    /// Decodes an image message.
    ///
    /// # Errors
    /// [`WireError`] for a short or garbled message.
    pub fn decode(w: &mut impl Wire<'a>) -> Result<Image<'a>, WireError> {
        Ok(Image {
            header: w.header()?,
            height: w.u32("height")?,
            width: w.u32("width")?,
            encoding: w.string("encoding")?,
            is_bigendian: w.u8("is_bigendian")? != 0,
            step: w.u32("step")?,
            data: w.bytes("data")?,
        })
    }

    /// The pixels as a frame; `None` for an encoding beadscope does not read.
    pub fn raw_encoding(&self) -> Option<RawEncoding> {
        Some(match self.encoding {
            "mono8" | "8UC1" => RawEncoding::Mono8,
            "mono16" | "16UC1" => RawEncoding::Mono16 { big_endian: self.is_bigendian },
            "rgb8" => RawEncoding::Rgb8,
            "bgr8" => RawEncoding::Bgr8,
            _ => return None,
        })
    }

    /// The frame's pixels (copied out of the message), or why they cannot be used.
    pub fn frame_data(&self) -> FrameData {
        let Some(encoding) = self.raw_encoding() else {
            return FrameData::Unreadable(unsupported_encoding(self.encoding));
        };
        // Checked here, not only when decoded: the source takes the recording's frame size from
        // the first frame that has one, which must be a frame that can be decoded.
        let raw = RawImage {
            encoding,
            width: self.width,
            height: self.height,
            step: self.step as usize,
            data: self.data.to_vec(),
        };
        match raw.check_layout() {
            Ok(()) => FrameData::Raw(raw),
            Err(e) => FrameData::Unreadable(e.to_string()),
        }
    }
}

/// The encodings [`Image::raw_encoding`] reads, for messages.
pub const SUPPORTED_ENCODINGS: &str = "mono8, mono16, 8UC1, 16UC1, rgb8, bgr8";

/// Why a frame of `encoding` has no pixels.
pub fn unsupported_encoding(encoding: &str) -> String {
    format!("image encoding `{encoding}` is not supported (supported: {SUPPORTED_ENCODINGS})")
}

impl<'a> CompressedImage<'a> {
    /// Decodes a compressed image message.
    ///
    /// # Errors
    /// [`WireError`] for a short or garbled message.
    pub fn decode(w: &mut impl Wire<'a>) -> Result<CompressedImage<'a>, WireError> {
        Ok(CompressedImage { header: w.header()?, format: w.string("format")?, data: w.bytes("data")? })
    }
}

impl<'a> JointState<'a> {
    /// Decodes a joint state message.
    ///
    /// # Errors
    /// [`WireError`] for a short or garbled message.
    pub fn decode(w: &mut impl Wire<'a>) -> Result<JointState<'a>, WireError> {
        Ok(JointState {
            header: w.header()?,
            name: w.string_seq("name")?,
            position: w.f64_seq("position")?,
            velocity: w.f64_seq("velocity")?,
            effort: w.f64_seq("effort")?,
        })
    }
}

/// The message types beadscope reads, by the names ROS 1 and ROS 2 give them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MessageKind {
    /// `sensor_msgs/Image`.
    Image,
    /// `sensor_msgs/CompressedImage`.
    CompressedImage,
    /// `sensor_msgs/JointState`.
    JointState,
}

impl MessageKind {
    /// The kind of the type named `name` (`sensor_msgs/Image`, `sensor_msgs/msg/Image`).
    pub fn of(name: &str) -> Option<MessageKind> {
        match name {
            "sensor_msgs/Image" | "sensor_msgs/msg/Image" => Some(MessageKind::Image),
            "sensor_msgs/CompressedImage" | "sensor_msgs/msg/CompressedImage" => Some(MessageKind::CompressedImage),
            "sensor_msgs/JointState" | "sensor_msgs/msg/JointState" => Some(MessageKind::JointState),
            _ => None,
        }
    }

    /// An image type.
    pub fn is_image(self) -> bool {
        matches!(self, MessageKind::Image | MessageKind::CompressedImage)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_and_kinds() {
        let img = |encoding, is_bigendian| Image {
            header: Header::new(1, 0, ""),
            height: 1,
            width: 1,
            encoding,
            is_bigendian,
            step: 2,
            data: &[1, 2],
        };
        assert_eq!(img("16UC1", true).raw_encoding(), Some(RawEncoding::Mono16 { big_endian: true }));
        assert_eq!(img("mono8", false).raw_encoding(), Some(RawEncoding::Mono8));
        match img("bayer_rggb8", false).frame_data() {
            FrameData::Unreadable(r) => assert!(r.contains("bayer_rggb8"), "{r}"),
            other => panic!("{other:?}"),
        }
        // A layout the data cannot fill is unreadable at once, so it never sets the frame size
        // (an MCAP image declaring 0×268435468 px once did).
        for (width, height, step) in [(0, 268_435_468, 0), (1, 2, 2), (2, 1, 1)] {
            let raw = Image { width, height, step, ..img("mono8", false) };
            match raw.frame_data() {
                FrameData::Unreadable(r) => assert!(r.contains(&format!("{width}×{height}")), "{r}"),
                other => panic!("{width}×{height}: {other:?}"),
            }
        }
        assert!(matches!(img("mono8", false).frame_data(), FrameData::Raw(_)));
        assert_eq!(MessageKind::of("sensor_msgs/msg/CompressedImage"), Some(MessageKind::CompressedImage));
        assert_eq!(MessageKind::of("std_msgs/String"), None);
        assert_eq!(Header::new(0, 0, "").stamp_ns, None);
        assert_eq!(Header::new(-1, 500_000_000, "").stamp_ns, Some(-500_000_000));
    }
}
