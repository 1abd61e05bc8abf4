//! The ROS 1 serialization: little-endian, no padding; a string or an array is a `uint32`
//! count followed by its bytes or elements; `time` is `uint32 secs, uint32 nsecs`; a
//! `std_msgs/Header` is `uint32 seq, time stamp, string frame_id`.

use super::messages::Header;
use super::wire::{check_seq, utf8, Cursor, Wire, WireError};

/// A ROS 1 message being read.
#[derive(Clone, Debug)]
pub struct Ros1Reader<'a> {
    cur: Cursor<'a>,
}

impl<'a> Ros1Reader<'a> {
    /// A reader of the message `data`.
    pub fn new(data: &'a [u8]) -> Ros1Reader<'a> {
        Ros1Reader { cur: Cursor::new(data) }
    }
}

impl<'a> Wire<'a> for Ros1Reader<'a> {
    fn u8(&mut self, field: &'static str) -> Result<u8, WireError> {
        Ok(self.cur.array::<1>(field)?[0])
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.cur.array(field)?))
    }

    fn i32(&mut self, field: &'static str) -> Result<i32, WireError> {
        Ok(i32::from_le_bytes(self.cur.array(field)?))
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, WireError> {
        Ok(f64::from_le_bytes(self.cur.array(field)?))
    }

    fn string(&mut self, field: &'static str) -> Result<&'a str, WireError> {
        let offset = self.cur.pos();
        let bytes = self.bytes(field)?;
        utf8(bytes, field, offset)
    }

    fn seq_len(&mut self, field: &'static str, min_elem_bytes: u64) -> Result<usize, WireError> {
        let offset = self.cur.pos();
        let n = self.u32(field)?;
        check_seq(n, min_elem_bytes, self.cur.left(), field, offset)
    }

    fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], WireError> {
        let n = self.u32(field)?;
        self.cur.take(u64::from(n), field)
    }

    fn header(&mut self) -> Result<Header<'a>, WireError> {
        let _seq = self.u32("header.seq")?;
        let secs = self.u32("header.stamp.secs")?;
        let nsecs = self.u32("header.stamp.nsecs")?;
        let frame_id = self.string("header.frame_id")?;
        Ok(Header::new(i64::from(secs), nsecs, frame_id))
    }
}

#[cfg(test)]
mod tests {
    use super::super::messages::{CompressedImage, Image, JointState};
    use super::*;

    /// A ROS 1 message built field by field.
    #[derive(Default)]
    struct Msg(Vec<u8>);

    impl Msg {
        fn u32(mut self, v: u32) -> Msg {
            self.0.extend(v.to_le_bytes());
            self
        }
        fn u8(mut self, v: u8) -> Msg {
            self.0.push(v);
            self
        }
        fn str(self, s: &str) -> Msg {
            let mut m = self.u32(s.len() as u32);
            m.0.extend(s.as_bytes());
            m
        }
        fn bytes(self, b: &[u8]) -> Msg {
            let mut m = self.u32(b.len() as u32);
            m.0.extend(b);
            m
        }
        fn f64s(self, v: &[f64]) -> Msg {
            let mut m = self.u32(v.len() as u32);
            for x in v {
                m.0.extend(x.to_le_bytes());
            }
            m
        }
        fn header(self, secs: u32, nsecs: u32) -> Msg {
            self.u32(7).u32(secs).u32(nsecs).str("cam")
        }
    }

    fn image_msg() -> Vec<u8> {
        Msg::default()
            .header(12, 500)
            .u32(2)
            .u32(3)
            .str("mono16")
            .u8(1)
            .u32(6)
            .bytes(&[0, 1, 0, 2, 0, 3, 0, 4, 0, 5, 0, 6])
            .0
    }

    #[test]
    fn image_fields_in_order() {
        let bytes = image_msg();
        let img = Image::decode(&mut Ros1Reader::new(&bytes)).unwrap();
        assert_eq!(img.header.stamp_ns, Some(12_000_000_500));
        assert_eq!(img.header.frame_id, "cam");
        assert_eq!((img.height, img.width, img.encoding, img.is_bigendian, img.step), (2, 3, "mono16", true, 6));
        assert_eq!(img.data.len(), 12);
    }

    #[test]
    fn zero_stamp_is_no_stamp() {
        let bytes = Msg::default().header(0, 0).str("png").bytes(&[1, 2, 3]).0;
        let img = CompressedImage::decode(&mut Ros1Reader::new(&bytes)).unwrap();
        assert_eq!(img.header.stamp_ns, None);
        assert_eq!((img.format, img.data), ("png", &[1u8, 2, 3][..]));
    }

    #[test]
    fn joint_state_names_and_positions() {
        let bytes = Msg::default()
            .header(1, 2)
            .u32(2)
            .str("joint_a2")
            .str("joint_a1")
            .f64s(&[0.5, -1.25])
            .f64s(&[])
            .f64s(&[0.0, 0.0])
            .0;
        let js = JointState::decode(&mut Ros1Reader::new(&bytes)).unwrap();
        assert_eq!(js.name, vec!["joint_a2", "joint_a1"]);
        assert_eq!(js.position, vec![0.5, -1.25]);
    }

    #[test]
    fn every_truncation_is_an_error() {
        let bytes = image_msg();
        for n in 0..bytes.len() {
            let e = Image::decode(&mut Ros1Reader::new(&bytes[..n]));
            assert!(matches!(e, Err(WireError::Short { .. })), "cut at {n}: {e:?}");
        }
    }

    #[test]
    fn a_huge_count_is_refused_before_allocating() {
        let bytes = Msg::default().header(1, 2).u32(u32::MAX).0;
        let e = JointState::decode(&mut Ros1Reader::new(&bytes)).unwrap_err();
        assert!(
            matches!(e, WireError::Short { field: "name", needed, .. } if needed == 4 * u64::from(u32::MAX)),
            "{e}"
        );
        let bytes = Msg::default().header(1, 2).u32(0).u32(0x2000_0000).0;
        let e = JointState::decode(&mut Ros1Reader::new(&bytes)).unwrap_err();
        assert!(matches!(e, WireError::Short { field: "position", .. }), "{e}");
    }

    #[test]
    fn bad_utf8_is_named() {
        let bytes = Msg::default().header(1, 2).bytes(&[0xff, 0xfe]).bytes(&[]).0;
        let e = CompressedImage::decode(&mut Ros1Reader::new(&bytes)).unwrap_err();
        assert!(matches!(e, WireError::BadString { field: "format", .. }), "{e}");
    }
}
