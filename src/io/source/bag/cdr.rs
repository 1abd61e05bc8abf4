//! The ROS 2 serialization in MCAP (`message_encoding = "cdr"`): OMG CDR (XCDR1) after a
//! 4-byte encapsulation header (`00 01` little-endian or `00 00` big-endian, then two option
//! bytes). Each primitive is aligned to its own size (a `float64` to 8) counted from the end
//! of that header; a string is a `uint32` length that counts its terminating NUL, then the
//! bytes and the NUL; a sequence is a `uint32` count then its elements;
//! `builtin_interfaces/Time` is `int32 sec, uint32 nanosec`; `std_msgs/Header` is
//! `Time stamp, string frame_id` (no sequence number).

use super::messages::Header;
use super::wire::{check_seq, utf8, Cursor, Wire, WireError};

/// Where the CDR body starts: after the encapsulation header.
const ORIGIN: usize = 4;

/// A CDR message being read.
#[derive(Clone, Debug)]
pub struct CdrReader<'a> {
    cur: Cursor<'a>,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    /// A reader of the message `data`, its encapsulation header checked.
    ///
    /// # Errors
    /// [`WireError`] for fewer than 4 bytes or an encapsulation other than plain CDR.
    pub fn new(data: &'a [u8]) -> Result<CdrReader<'a>, WireError> {
        let mut cur = Cursor::new(data);
        let head = cur.array::<4>("encapsulation header")?;
        let big_endian = match (head[0], head[1]) {
            (0x00, 0x01) => false,
            (0x00, 0x00) => true,
            (a, b) => return Err(WireError::Encapsulation(a, b)),
        };
        Ok(CdrReader { cur, big_endian })
    }

    /// The next `N` bytes, aligned to `N`, in the message's byte order as little-endian.
    fn prim<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], WireError> {
        self.cur.align(ORIGIN, N, field)?;
        let mut b = self.cur.array::<N>(field)?;
        if self.big_endian {
            b.reverse();
        }
        Ok(b)
    }
}

impl<'a> Wire<'a> for CdrReader<'a> {
    fn u8(&mut self, field: &'static str) -> Result<u8, WireError> {
        Ok(self.cur.array::<1>(field)?[0])
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, WireError> {
        Ok(u32::from_le_bytes(self.prim(field)?))
    }

    fn i32(&mut self, field: &'static str) -> Result<i32, WireError> {
        Ok(i32::from_le_bytes(self.prim(field)?))
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, WireError> {
        Ok(f64::from_le_bytes(self.prim(field)?))
    }

    fn string(&mut self, field: &'static str) -> Result<&'a str, WireError> {
        let n = self.u32(field)?;
        let offset = self.cur.pos();
        let bytes = self.cur.take(u64::from(n), field)?;
        // Some writers send an empty string as length 0, without the NUL.
        let Some((&last, text)) = bytes.split_last() else { return Ok("") };
        if last != 0 {
            return Err(WireError::BadString { field, offset, reason: "no terminating NUL" });
        }
        utf8(text, field, offset)
    }

    fn seq_len(&mut self, field: &'static str, min_elem_bytes: u64) -> Result<usize, WireError> {
        let n = self.u32(field)?;
        check_seq(n, min_elem_bytes, self.cur.left(), field, self.cur.pos())
    }

    fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], WireError> {
        let n = self.u32(field)?;
        self.cur.take(u64::from(n), field)
    }

    fn header(&mut self) -> Result<Header<'a>, WireError> {
        let sec = self.i32("header.stamp.sec")?;
        let nanosec = self.u32("header.stamp.nanosec")?;
        let frame_id = self.string("header.frame_id")?;
        Ok(Header::new(i64::from(sec), nanosec, frame_id))
    }
}

#[cfg(test)]
mod tests {
    use super::super::messages::{CompressedImage, Image, JointState};
    use super::*;

    /// A little-endian CDR message built field by field, with CDR's padding.
    struct Msg(Vec<u8>);

    impl Msg {
        fn new() -> Msg {
            Msg(vec![0x00, 0x01, 0x00, 0x00])
        }
        fn pad(mut self, n: usize) -> Msg {
            while !(self.0.len() - 4).is_multiple_of(n) {
                self.0.push(0xAA); // padding bytes are never read
            }
            self
        }
        fn u32(self, v: u32) -> Msg {
            let mut m = self.pad(4);
            m.0.extend(v.to_le_bytes());
            m
        }
        fn u8(mut self, v: u8) -> Msg {
            self.0.push(v);
            self
        }
        fn str(self, s: &str) -> Msg {
            let mut m = self.u32(s.len() as u32 + 1);
            m.0.extend(s.as_bytes());
            m.0.push(0);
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
                m = m.pad(8);
                m.0.extend(x.to_le_bytes());
            }
            m
        }
        fn header(self, sec: u32, nanosec: u32, frame: &str) -> Msg {
            self.u32(sec).u32(nanosec).str(frame)
        }
    }

    fn image_msg() -> Vec<u8> {
        // frame_id "c" (2 bytes with its NUL) leaves the height unaligned: padding follows.
        Msg::new().header(3, 4, "c").u32(1).u32(2).str("bgr8").u8(0).u32(6).bytes(&[1, 2, 3, 4, 5, 6]).0
    }

    #[test]
    fn image_with_padding() {
        let bytes = image_msg();
        let img = Image::decode(&mut CdrReader::new(&bytes).unwrap()).unwrap();
        assert_eq!(img.header.stamp_ns, Some(3_000_000_004));
        assert_eq!((img.height, img.width, img.encoding, img.is_bigendian, img.step), (1, 2, "bgr8", false, 6));
        assert_eq!(img.data, &[1, 2, 3, 4, 5, 6]);
    }

    #[test]
    fn doubles_are_aligned_to_eight() {
        // Header "ab" ends at byte 15 of the body; the names' count at 16, "j123456" with its
        // NUL at 24..32, the positions' count at 32..36: the first double is padded to 40.
        let bytes = Msg::new().header(1, 0, "ab").u32(1).str("j123456").f64s(&[1.5, -2.0]).f64s(&[0.25]).f64s(&[]).0;
        let js = JointState::decode(&mut CdrReader::new(&bytes).unwrap()).unwrap();
        assert_eq!(js.name, vec!["j123456"]);
        assert_eq!(js.position, vec![1.5, -2.0]);
        assert_eq!(js.velocity, vec![0.25]);
        assert!(js.effort.is_empty());
    }

    #[test]
    fn big_endian_cdr() {
        let mut bytes = vec![0x00, 0x00, 0x00, 0x00];
        for v in [5u32, 6, 2] {
            bytes.extend(v.to_be_bytes());
        }
        bytes.extend(b"x\0");
        bytes.extend([0, 0]); // to 4
        bytes.extend(4u32.to_be_bytes());
        bytes.extend(b"png\0");
        bytes.extend(2u32.to_be_bytes());
        bytes.extend([9, 8]);
        let img = CompressedImage::decode(&mut CdrReader::new(&bytes).unwrap()).unwrap();
        assert_eq!(img.header.stamp_ns, Some(5_000_000_006));
        assert_eq!((img.header.frame_id, img.format, img.data), ("x", "png", &[9u8, 8][..]));
    }

    #[test]
    fn every_truncation_is_an_error() {
        let bytes = image_msg();
        for n in 0..bytes.len() {
            let r = CdrReader::new(&bytes[..n]).and_then(|mut r| Image::decode(&mut r));
            assert!(matches!(r, Err(WireError::Short { .. })), "cut at {n}: {r:?}");
        }
    }

    #[test]
    fn garbled_headers_and_strings_are_errors() {
        assert_eq!(CdrReader::new(&[0x00, 0x03, 0, 0]).unwrap_err(), WireError::Encapsulation(0, 3));
        let mut bytes = Msg::new().header(1, 0, "ab").0;
        let last = bytes.len() - 1;
        bytes[last] = b'c'; // the NUL overwritten
        let e = CompressedImage::decode(&mut CdrReader::new(&bytes).unwrap()).unwrap_err();
        assert!(matches!(e, WireError::BadString { field: "header.frame_id", .. }), "{e}");
        let bytes = Msg::new().header(1, 0, "").u32(u32::MAX).0;
        let e = JointState::decode(&mut CdrReader::new(&bytes).unwrap()).unwrap_err();
        assert!(matches!(e, WireError::Short { field: "name", .. }), "{e}");
    }
}
