//! The primitives both message serializations are read with: a bounds-checked cursor over
//! one message's bytes and the [`Wire`] trait that [`super::ros1_wire`] (ROS 1) and
//! [`super::cdr`] (ROS 2 CDR) implement. Every read checks the bytes left first, and every
//! sequence length is checked against them before anything is allocated, so a short or
//! garbled message is a [`WireError`], never a panic or a huge allocation.

/// A message that does not decode.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The message ends before a field does.
    #[error("field `{field}` at byte {offset} needs {needed} bytes, {left} left")]
    Short {
        /// The field.
        field: &'static str,
        /// Its offset in the message, bytes.
        offset: usize,
        /// Bytes it needs.
        needed: u64,
        /// Bytes left.
        left: usize,
    },
    /// A string that is not UTF-8 or lacks CDR's terminating NUL.
    #[error("field `{field}` at byte {offset}: {reason}")]
    BadString {
        /// The field.
        field: &'static str,
        /// Its offset in the message, bytes.
        offset: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// A CDR message whose 4-byte encapsulation header is not plain CDR.
    #[error("CDR encapsulation {0:02x} {1:02x} is not plain CDR (00 00 big-endian or 00 01 little-endian)")]
    Encapsulation(u8, u8),
}

/// A message's bytes and the read position.
#[derive(Clone, Debug)]
pub struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    /// A cursor at the start of `data`.
    pub fn new(data: &'a [u8]) -> Cursor<'a> {
        Cursor { data, pos: 0 }
    }

    /// The read position, bytes from the start.
    pub fn pos(&self) -> usize {
        self.pos
    }

    /// Bytes left.
    pub fn left(&self) -> usize {
        self.data.len() - self.pos
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: u64, field: &'static str) -> Result<&'a [u8], WireError> {
        let short = || WireError::Short { field, offset: self.pos, needed: n, left: self.left() };
        let n_usize = usize::try_from(n).map_err(|_| short())?;
        if n_usize > self.left() {
            return Err(short());
        }
        let bytes = &self.data[self.pos..self.pos + n_usize];
        self.pos += n_usize;
        Ok(bytes)
    }

    /// The next `N` bytes as an array.
    pub fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], WireError> {
        let bytes = self.take(N as u64, field)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    /// Skips to the next multiple of `n` bytes from `origin` (CDR alignment).
    pub fn align(&mut self, origin: usize, n: usize, field: &'static str) -> Result<(), WireError> {
        let rel = self.pos - origin;
        let pad = (n - rel % n) % n;
        self.take(pad as u64, field).map(|_| ())
    }
}

/// A serialization's primitives, in the order a message's fields come.
pub trait Wire<'a> {
    /// An unsigned byte.
    fn u8(&mut self, field: &'static str) -> Result<u8, WireError>;
    /// A 32-bit unsigned integer.
    fn u32(&mut self, field: &'static str) -> Result<u32, WireError>;
    /// A 32-bit signed integer.
    fn i32(&mut self, field: &'static str) -> Result<i32, WireError>;
    /// A 64-bit float.
    fn f64(&mut self, field: &'static str) -> Result<f64, WireError>;
    /// A string.
    fn string(&mut self, field: &'static str) -> Result<&'a str, WireError>;
    /// A sequence's length, checked to fit in the bytes left at `min_elem_bytes` each.
    fn seq_len(&mut self, field: &'static str, min_elem_bytes: u64) -> Result<usize, WireError>;
    /// `uint8[]`: the bytes themselves, not copied.
    fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], WireError>;
    /// `float64[]`.
    fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, WireError> {
        let n = self.seq_len(field, 8)?;
        (0..n).map(|_| self.f64(field)).collect()
    }
    /// `string[]`.
    fn string_seq(&mut self, field: &'static str) -> Result<Vec<&'a str>, WireError> {
        let n = self.seq_len(field, 4)?;
        (0..n).map(|_| self.string(field)).collect()
    }
    /// `std_msgs/Header`: ROS 1 has a sequence number before the stamp, ROS 2 not.
    fn header(&mut self) -> Result<super::messages::Header<'a>, WireError>;
}

/// Checks that `n` elements of at least `min_elem_bytes` fit in `left` bytes.
pub fn check_seq(
    n: u32,
    min_elem_bytes: u64,
    left: usize,
    field: &'static str,
    offset: usize,
) -> Result<usize, WireError> {
    let needed = u64::from(n) * min_elem_bytes;
    if needed > left as u64 {
        return Err(WireError::Short { field, offset, needed, left });
    }
    Ok(n as usize)
}

/// UTF-8 text of a string field.
pub fn utf8<'a>(bytes: &'a [u8], field: &'static str, offset: usize) -> Result<&'a str, WireError> {
    std::str::from_utf8(bytes).map_err(|_| WireError::BadString { field, offset, reason: "not UTF-8" })
}
