//! One frame as a source hands it out, not yet decoded: a file, encoded bytes (a compressed
//! image message), raw pixels (a decoded video frame, a raw image message), or the reason the
//! source could not deliver it. Decoding runs in the caller's workers, in parallel.

use std::io::Cursor;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use image::{DynamicImage, ImageBuffer, Luma, Rgb};

use crate::io::FrameError;

/// One frame, not yet decoded.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRef {
    /// 0-based index in recording order.
    pub index: usize,
    /// File name, or another label for sources without files (`frame_000123`).
    pub name: String,
    /// Capture time, s, from the recording's start (its own clock's origin).
    pub time_s: f64,
    /// The frame's pixels, as the source holds them.
    pub data: FrameData,
    /// When the frame became available (a live source: its file complete), for latency.
    pub ready: Option<Instant>,
}

/// A frame's pixels, as the source holds them.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameData {
    /// An image file (png, tiff, jpeg), read and decoded by the worker.
    File(PathBuf),
    /// An encoded image in memory (png, jpeg, tiff: told by its magic bytes).
    Encoded(Arc<[u8]>),
    /// Raw pixels.
    Raw(RawImage),
    /// The source holds the frame but cannot deliver its pixels: why.
    Unreadable(String),
    /// A frame whose header declares another size than the recording's: never decoded, its
    /// row says `size_mismatch`.
    OtherSize {
        /// Declared width, px.
        width: u32,
        /// Declared height, px.
        height: u32,
    },
}

/// Raw pixels in rows of `step` bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct RawImage {
    /// How the pixels are laid out.
    pub encoding: RawEncoding,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Bytes from one row's start to the next (≥ width × bytes per pixel).
    pub step: usize,
    /// `height` rows of `step` bytes (the last may stop after its pixels).
    pub data: Vec<u8>,
}

/// A raw pixel layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawEncoding {
    /// 8-bit gray.
    Mono8,
    /// 16-bit gray, in the byte order given.
    Mono16 {
        /// Most significant byte first.
        big_endian: bool,
    },
    /// 8-bit red, green, blue.
    Rgb8,
    /// 8-bit blue, green, red.
    Bgr8,
}

impl RawEncoding {
    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            RawEncoding::Mono8 => 1,
            RawEncoding::Mono16 { .. } => 2,
            RawEncoding::Rgb8 | RawEncoding::Bgr8 => 3,
        }
    }

    /// The name ROS gives the layout (`mono8`, `mono16`, `rgb8`, `bgr8`).
    pub fn ros_name(self) -> &'static str {
        match self {
            RawEncoding::Mono8 => "mono8",
            RawEncoding::Mono16 { .. } => "mono16",
            RawEncoding::Rgb8 => "rgb8",
            RawEncoding::Bgr8 => "bgr8",
        }
    }
}

/// The name of frame `index` of a source without files: `frame_000123`.
pub(crate) fn frame_label(index: usize) -> String {
    format!("frame_{index:06}")
}

impl FrameData {
    /// Whether the frame is a JPEG image (a lossy block codec's), by its magic bytes.
    pub fn is_jpeg(&self) -> bool {
        matches!(self, FrameData::Encoded(bytes) if bytes.starts_with(&[0xFF, 0xD8, 0xFF]))
    }
}

impl FrameRef {
    /// A frame not yet available to a live clock (`ready` unset).
    pub fn new(index: usize, name: String, time_s: f64, data: FrameData) -> FrameRef {
        FrameRef { index, name, time_s, data, ready: None }
    }

    /// Reads and decodes the frame.
    ///
    /// # Errors
    /// [`FrameError`] if the frame cannot be read or decoded.
    pub fn decode(&self) -> Result<DynamicImage, FrameError> {
        match &self.data {
            FrameData::File(path) => Ok(file_reader(path)?.decode()?),
            FrameData::Encoded(bytes) => Ok(bytes_reader(bytes)?.decode()?),
            FrameData::Raw(raw) => raw.to_image(),
            FrameData::Unreadable(reason) => Err(FrameError::Unreadable(reason.clone())),
            &FrameData::OtherSize { width, height } => Err(FrameError::SizeMismatch { width, height }),
        }
    }

    /// Reads and decodes the frame within the decode budget shared by every worker
    /// ([`DECODE_BUDGET_BYTES`]): the decoded size its header declares is reserved before
    /// decoding and held while the returned [`Decoded`] lives, so that the workers together
    /// never hold more decoded pixels than the budget, whatever their number. A frame that
    /// alone declares more than the budget is refused without decoding.
    ///
    /// # Errors
    /// As [`FrameRef::decode`], and [`FrameError::OverBudget`].
    pub fn decode_within_budget(&self) -> Result<Decoded, FrameError> {
        let from_decoder = |decoder: Box<dyn image::ImageDecoder + '_>| -> Result<Decoded, FrameError> {
            let (w, h) = decoder.dimensions();
            let declared = u64::from(w) * u64::from(h) * u64::from(decoder.color_type().bytes_per_pixel());
            let permit = DECODE_BUDGET.reserve(declared)?;
            let image = DynamicImage::from_decoder(decoder)?;
            Ok(Decoded { image, _permit: permit })
        };
        match &self.data {
            FrameData::File(path) => from_decoder(Box::new(file_reader(path)?.into_decoder()?)),
            FrameData::Encoded(bytes) => from_decoder(Box::new(bytes_reader(bytes)?.into_decoder()?)),
            FrameData::Raw(raw) => {
                let declared = u64::from(raw.width) * u64::from(raw.height) * raw.encoding.bytes_per_pixel() as u64;
                let permit = DECODE_BUDGET.reserve(declared)?;
                Ok(Decoded { image: raw.to_image()?, _permit: permit })
            }
            FrameData::Unreadable(reason) => Err(FrameError::Unreadable(reason.clone())),
            &FrameData::OtherSize { width, height } => Err(FrameError::SizeMismatch { width, height }),
        }
    }

    /// The frame's size, px, from its header where it has one, without decoding it.
    ///
    /// # Errors
    /// As [`FrameRef::decode`].
    pub fn dimensions(&self) -> Result<(u32, u32), FrameError> {
        match &self.data {
            FrameData::File(path) => Ok(file_reader(path)?.into_dimensions()?),
            FrameData::Encoded(bytes) => Ok(bytes_reader(bytes)?.into_dimensions()?),
            FrameData::Raw(raw) => Ok((raw.width, raw.height)),
            FrameData::Unreadable(reason) => Err(FrameError::Unreadable(reason.clone())),
            &FrameData::OtherSize { width, height } => Ok((width, height)),
        }
    }
}

/// The decoded pixels all workers may hold at once, bytes (512 MiB): also the most one frame
/// may declare.
pub const DECODE_BUDGET_BYTES: u64 = 512 * 1024 * 1024;

/// The budget every decoding worker draws from.
static DECODE_BUDGET: DecodeBudget = DecodeBudget::new(DECODE_BUDGET_BYTES);

/// A decoded frame, holding its share of the decode budget until it is dropped.
#[derive(Debug)]
pub struct Decoded {
    /// The pixels.
    pub image: DynamicImage,
    _permit: Permit<'static>,
}

impl Decoded {
    /// The pixels, giving the budget back (for a frame kept beyond its measurement).
    pub fn into_image(self) -> DynamicImage {
        self.image
    }
}

/// Bytes of decoded pixels shared by threads: a reservation waits until what others hold
/// leaves room for it (a lone reservation always proceeds, so none waits forever).
#[derive(Debug)]
pub(crate) struct DecodeBudget {
    limit: u64,
    held: std::sync::Mutex<u64>,
    freed: std::sync::Condvar,
}

/// A share of a [`DecodeBudget`], given back when dropped.
#[derive(Debug)]
pub(crate) struct Permit<'a> {
    budget: &'a DecodeBudget,
    bytes: u64,
}

impl DecodeBudget {
    pub(crate) const fn new(limit: u64) -> DecodeBudget {
        DecodeBudget { limit, held: std::sync::Mutex::new(0), freed: std::sync::Condvar::new() }
    }

    /// Waits until `bytes` fit beside what is held, and holds them.
    ///
    /// # Errors
    /// [`FrameError::OverBudget`] when `bytes` alone exceed the limit.
    pub(crate) fn reserve(&self, bytes: u64) -> Result<Permit<'_>, FrameError> {
        if bytes > self.limit {
            return Err(FrameError::OverBudget { declared: bytes, budget: self.limit });
        }
        let mut held = self.held.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        while *held > 0 && *held + bytes > self.limit {
            held = self.freed.wait(held).unwrap_or_else(std::sync::PoisonError::into_inner);
        }
        *held += bytes;
        Ok(Permit { budget: self, bytes })
    }

    /// Bytes held now.
    #[cfg(test)]
    fn held(&self) -> u64 {
        *self.held.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl Drop for Permit<'_> {
    fn drop(&mut self) {
        let mut held = self.budget.held.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        *held = held.saturating_sub(self.bytes);
        self.budget.freed.notify_all();
    }
}

/// A reader of an image file, its format told by its content.
fn file_reader(
    path: &std::path::Path,
) -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>, image::ImageError> {
    Ok(image::ImageReader::open(path)?.with_guessed_format()?)
}

/// A reader of an encoded image in memory, its format told by its magic bytes.
fn bytes_reader(bytes: &[u8]) -> Result<image::ImageReader<Cursor<&[u8]>>, image::ImageError> {
    Ok(image::ImageReader::new(Cursor::new(bytes)).with_guessed_format()?)
}

impl RawImage {
    /// Whether the pixels fit the declared layout: a size of at least 1×1, rows of at least
    /// `width × bytes per pixel`, and data for `height` of them.
    ///
    /// # Errors
    /// [`FrameError::RawLayout`] when they do not.
    pub fn check_layout(&self) -> Result<(), FrameError> {
        let row = (self.width as usize).checked_mul(self.encoding.bytes_per_pixel());
        let needed = match (self.height as usize, row) {
            (0, _) => Some(0),
            (h, Some(row)) => self.step.checked_mul(h - 1).and_then(|n| n.checked_add(row)),
            (_, None) => None,
        };
        let fits = row.is_some_and(|row| self.step >= row) && needed.is_some_and(|n| self.data.len() >= n);
        if !fits || self.width == 0 || self.height == 0 {
            return Err(FrameError::RawLayout {
                encoding: self.encoding.ros_name(),
                width: self.width,
                height: self.height,
                step: self.step,
                found: self.data.len(),
            });
        }
        Ok(())
    }

    /// The pixels as an image: gray stays gray (8 or 16 bits), colour becomes RGB.
    ///
    /// # Errors
    /// [`FrameError::RawLayout`] when `step` or the data are too short for the size.
    pub fn to_image(&self) -> Result<DynamicImage, FrameError> {
        self.check_layout()?;
        let row = self.width as usize * self.encoding.bytes_per_pixel();
        let (w, h) = (self.width, self.height);
        // Row by row into buffers of the exact size: a decoded video frame passes here on every
        // frame, so no per-byte iterator chain.
        let rows = || self.data.chunks(self.step).take(h as usize).map(|r| &r[..row]);
        let copy_rows = || {
            let mut px = Vec::with_capacity(row * h as usize);
            rows().for_each(|r| px.extend_from_slice(r));
            px
        };
        let image = match self.encoding {
            RawEncoding::Mono8 => ImageBuffer::<Luma<u8>, _>::from_raw(w, h, copy_rows()).map(DynamicImage::ImageLuma8),
            RawEncoding::Mono16 { big_endian } => {
                let mut px = vec![0u16; w as usize * h as usize];
                for (out, r) in px.chunks_exact_mut(w as usize).zip(rows()) {
                    for (v, b) in out.iter_mut().zip(r.chunks_exact(2)) {
                        *v = if big_endian {
                            u16::from_be_bytes([b[0], b[1]])
                        } else {
                            u16::from_le_bytes([b[0], b[1]])
                        };
                    }
                }
                ImageBuffer::<Luma<u16>, _>::from_raw(w, h, px).map(DynamicImage::ImageLuma16)
            }
            RawEncoding::Rgb8 => ImageBuffer::<Rgb<u8>, _>::from_raw(w, h, copy_rows()).map(DynamicImage::ImageRgb8),
            RawEncoding::Bgr8 => {
                let mut px = copy_rows();
                px.chunks_exact_mut(3).for_each(|p| p.swap(0, 2));
                ImageBuffer::<Rgb<u8>, _>::from_raw(w, h, px).map(DynamicImage::ImageRgb8)
            }
        };
        // The lengths were checked above, so the buffer always fits.
        image.ok_or(FrameError::RawLayout {
            encoding: self.encoding.ros_name(),
            width: w,
            height: h,
            step: self.step,
            found: self.data.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(encoding: RawEncoding, width: u32, height: u32, step: usize, data: Vec<u8>) -> RawImage {
        RawImage { encoding, width, height, step, data }
    }

    #[test]
    fn the_budget_bounds_what_threads_hold_together() {
        let budget = std::sync::Arc::new(DecodeBudget::new(100));
        let peak = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let threads: Vec<_> = (0..4)
            .map(|_| {
                let (budget, peak) = (budget.clone(), peak.clone());
                std::thread::spawn(move || {
                    for _ in 0..50 {
                        let _p = budget.reserve(40).unwrap();
                        peak.fetch_max(budget.held(), std::sync::atomic::Ordering::SeqCst);
                        std::thread::yield_now();
                    }
                })
            })
            .collect();
        threads.into_iter().for_each(|t| t.join().unwrap());
        let peak = peak.load(std::sync::atomic::Ordering::SeqCst);
        assert!((40..=100).contains(&peak), "peak {peak}");
        assert_eq!(budget.held(), 0);
        assert!(matches!(budget.reserve(101), Err(FrameError::OverBudget { declared: 101, budget: 100 })));
        let _whole = budget.reserve(100).unwrap();
    }

    #[test]
    fn a_frame_of_another_size_is_not_decoded() {
        let f = FrameRef::new(0, "a.png".into(), 0.0, FrameData::OtherSize { width: 100_000, height: 100_000 });
        assert!(matches!(f.decode_within_budget(), Err(FrameError::SizeMismatch { width: 100_000, .. })));
        assert_eq!(f.dimensions().unwrap(), (100_000, 100_000));
    }

    #[test]
    fn padded_rows_are_skipped() {
        let img = raw(RawEncoding::Mono8, 2, 2, 3, vec![1, 2, 99, 3, 4]).to_image().unwrap();
        assert_eq!(img.to_luma8().into_raw(), vec![1, 2, 3, 4]);
    }

    #[test]
    fn mono16_byte_orders() {
        let le = raw(RawEncoding::Mono16 { big_endian: false }, 1, 1, 2, vec![0x34, 0x12]).to_image().unwrap();
        let be = raw(RawEncoding::Mono16 { big_endian: true }, 1, 1, 2, vec![0x12, 0x34]).to_image().unwrap();
        assert_eq!(le.to_luma16().into_raw(), vec![0x1234]);
        assert_eq!(be.to_luma16().into_raw(), vec![0x1234]);
    }

    #[test]
    fn bgr_becomes_rgb() {
        let img = raw(RawEncoding::Bgr8, 1, 1, 3, vec![1, 2, 3]).to_image().unwrap();
        assert_eq!(img.to_rgb8().into_raw(), vec![3, 2, 1]);
    }

    #[test]
    fn short_data_is_an_error_not_a_panic() {
        for (step, len) in [(1, 4), (4, 3), (4, 7)] {
            let r = raw(RawEncoding::Mono8, 4, 2, step, vec![0; len]).to_image();
            assert!(matches!(r, Err(FrameError::RawLayout { .. })), "step {step} len {len}");
        }
        assert!(raw(RawEncoding::Mono8, 0, 2, 0, vec![]).to_image().is_err());
    }
}
