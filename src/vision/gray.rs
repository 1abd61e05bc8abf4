//! Step 1 of Figure 5.2: gray conversion of the ROI into a working plane.
//!
//! The working range is 0 to 255 in `f32`, whatever the sensor depth:
//! - 8-bit gray is taken as is;
//! - RGB is converted to luma, `Y = 0.299 R + 0.587 G + 0.114 B` (as OpenCV's `COLOR_RGB2GRAY`);
//! - 16-bit gray (IR cameras: 12- or 14-bit counts in 16-bit words) goes through a declared
//!   mapping: a per-frame percentile stretch of the ROI (`[p_low, p_high]` → `[0, 255]`), or a
//!   fixed linear range. Never a bare `>> 8`, which turns 12-bit data black.
//!
//! The stage also counts saturated pixels (raw value ≥ `saturation_level`), so that
//! short-circuit flashes (Figure 7.13) are rejected instead of measured.

use image::DynamicImage;
use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::Plane;
use crate::base::simd::kernel;
use crate::vision::roi::RoiRect;

/// How 16-bit samples map onto the 0 to 255 working range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GrayMapping {
    /// 8-bit frames as they are; 16-bit frames by percentile stretch.
    Auto,
    /// `[percentile_low, percentile_high]` of the ROI, per frame, stretched to 0 to 255.
    Percentile,
    /// `[linear_range[0], linear_range[1]]` raw counts mapped to 0 to 255 (clamped).
    Linear,
}

/// The `[gray]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GrayParams {
    /// Mapping of raw samples to the working range.
    pub mapping: GrayMapping,
    /// Percentiles (0 to 100) for `percentile` mapping: `[low, high]`.
    pub percentile: [f64; 2],
    /// Raw counts for `linear` mapping: `[black, white]`.
    pub linear_range: [f64; 2],
    /// Raw value at and above which a pixel counts as saturated. Default: the largest value of
    /// the sample type (255 or 65535); set it for 12- or 14-bit sensors (4095, 16383).
    pub saturation_level: Option<u32>,
}

impl GrayParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let [lo, hi] = self.percentile;
        let ok = 0.0 <= lo && lo < hi && hi <= 100.0;
        check::require(ok, "percentile", format!("[{lo}, {hi}]"), "must be [low, high] with 0 ≤ low < high ≤ 100")?;
        let [lo, hi] = self.linear_range;
        let ok = lo < hi && lo.is_finite() && hi.is_finite();
        check::require(ok, "linear_range", format!("[{lo}, {hi}]"), "must be [black, white] with black < white")?;
        Ok(())
    }
}

impl Default for GrayParams {
    fn default() -> Self {
        GrayParams {
            mapping: GrayMapping::Auto,
            percentile: [0.5, 99.5],
            linear_range: [0.0, 65535.0],
            saturation_level: None,
        }
    }
}

/// The ROI converted to the working range.
#[derive(Clone, Debug, PartialEq)]
pub struct GrayRoi {
    /// ROI intensities, 0 to 255.
    pub plane: Plane,
    /// Share of ROI pixels at or above the saturation level, 0 to 1.
    pub saturated_fraction: f64,
    /// Mean raw brightness of the ROI (every fourth row) on a 0–255 scale of the raw full
    /// scale (255 for 8-bit; `saturation_level`, else 65535, for 16-bit), before any stretch:
    /// how bright the arc makes the scene. Beads are told apart by it.
    pub raw_level: f64,
}

/// Why a frame could not be converted.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GrayError {
    /// Float or otherwise unsupported pixel layouts.
    #[error("unsupported pixel format {0}")]
    UnsupportedFormat(String),
}

/// Converts the `roi` of `frame` to a working plane (Figure 5.2, step 1 and 2).
///
/// # Errors
/// [`GrayError::UnsupportedFormat`] for floating-point frames.
///
/// # Panics
/// If `roi` does not lie inside `frame` (check it with [`crate::vision::roi::resolve_roi`]).
pub fn to_gray(frame: &DynamicImage, roi: &RoiRect, params: &GrayParams) -> Result<GrayRoi, GrayError> {
    to_gray_reusing(frame, roi, params, Vec::new())
}

/// [`to_gray`] building its plane in `buf`, the storage of an earlier plane (no allocation
/// once it is large enough).
///
/// # Errors
/// As [`to_gray`].
///
/// # Panics
/// As [`to_gray`].
pub fn to_gray_reusing(
    frame: &DynamicImage,
    roi: &RoiRect,
    params: &GrayParams,
    buf: Vec<f32>,
) -> Result<GrayRoi, GrayError> {
    let (w, h) = (roi.width as usize, roi.height as usize);
    assert!(roi.x + roi.width <= frame.width() && roi.y + roi.height <= frame.height());
    match frame {
        DynamicImage::ImageLuma8(img) => {
            let stride = img.width() as usize;
            let raw = img.as_raw();
            let rows = (0..h).map(|y| {
                let start = (roi.y as usize + y) * stride + roi.x as usize;
                &raw[start..start + w]
            });
            Ok(from_8bit_rows(w, h, params, rows, buf))
        }
        DynamicImage::ImageLumaA8(img) => {
            let px = RoiPixels::new(img.as_raw(), img.width(), 2, roi);
            Ok(from_8bit(w, h, params, |x, y| px.at(x, y)[0], buf))
        }
        DynamicImage::ImageRgb8(img) => {
            let px = RoiPixels::new(img.as_raw(), img.width(), 3, roi);
            Ok(from_8bit(w, h, params, |x, y| luma_u8(px.at(x, y)), buf))
        }
        DynamicImage::ImageRgba8(img) => {
            let px = RoiPixels::new(img.as_raw(), img.width(), 4, roi);
            Ok(from_8bit(w, h, params, |x, y| luma_u8(px.at(x, y)), buf))
        }
        DynamicImage::ImageLuma16(img) => {
            let px = RoiPixels::new(img.as_raw(), img.width(), 1, roi);
            Ok(from_16bit(w, h, params, |x, y| px.at(x, y)[0], buf))
        }
        DynamicImage::ImageLumaA16(img) => {
            let px = RoiPixels::new(img.as_raw(), img.width(), 2, roi);
            Ok(from_16bit(w, h, params, |x, y| px.at(x, y)[0], buf))
        }
        DynamicImage::ImageRgb16(img) => {
            let px = RoiPixels::new(img.as_raw(), img.width(), 3, roi);
            Ok(from_16bit(w, h, params, |x, y| luma_u16(px.at(x, y)), buf))
        }
        DynamicImage::ImageRgba16(img) => {
            let px = RoiPixels::new(img.as_raw(), img.width(), 4, roi);
            Ok(from_16bit(w, h, params, |x, y| luma_u16(px.at(x, y)), buf))
        }
        other => Err(GrayError::UnsupportedFormat(format!("{:?}", other.color()))),
    }
}

/// `buf` emptied, with room for `n` values.
fn recycle<T>(mut buf: Vec<T>, n: usize) -> Vec<T> {
    buf.clear();
    buf.reserve(n);
    buf
}

/// The channels of ROI pixel `(x, y)` in an interleaved sample buffer.
struct RoiPixels<'a, T> {
    raw: &'a [T],
    stride: usize,
    channels: usize,
    x0: usize,
    y0: usize,
}

impl<'a, T> RoiPixels<'a, T> {
    fn new(raw: &'a [T], frame_width: u32, channels: usize, roi: &RoiRect) -> Self {
        RoiPixels { raw, stride: frame_width as usize * channels, channels, x0: roi.x as usize, y0: roi.y as usize }
    }

    #[inline]
    fn at(&self, x: usize, y: usize) -> &'a [T] {
        let i = (self.y0 + y) * self.stride + (self.x0 + x) * self.channels;
        &self.raw[i..i + self.channels]
    }
}

/// OpenCV's fixed-point RGB2GRAY: `(R·4899 + G·9617 + B·1868 + 2¹³) >> 14`.
fn luma_u8(rgb: &[u8]) -> u8 {
    ((rgb[0] as u32 * 4899 + rgb[1] as u32 * 9617 + rgb[2] as u32 * 1868 + (1 << 13)) >> 14) as u8
}

fn luma_u16(rgb: &[u16]) -> u16 {
    ((rgb[0] as u64 * 4899 + rgb[1] as u64 * 9617 + rgb[2] as u64 * 1868 + (1 << 13)) >> 14) as u16
}

/// The fast path for 8-bit gray: whole ROI rows at a time.
fn from_8bit_rows<'a>(
    w: usize,
    h: usize,
    params: &GrayParams,
    rows: impl Iterator<Item = &'a [u8]>,
    buf: Vec<f32>,
) -> GrayRoi {
    let level = params.saturation_level.unwrap_or(255).min(256);
    // Every value is overwritten: a reused buffer of the right size is not cleared.
    let mut data = buf;
    data.resize(w * h, 0.0);
    let mut saturated = 0usize;
    for (row, dst) in rows.zip(data.chunks_exact_mut(w.max(1))) {
        saturated += widen_row(row, level, dst);
    }
    finish_8bit(w, h, params, data, saturated)
}

kernel! {
    /// `row` into `dst` as `f32`; returns how many of its values are at least `level` (none
    /// when `level` is above 255).
    fn widen_row(row: &[u8], level: u32, dst: &mut [f32]) -> usize {
        let mut saturated = 0;
        if level <= 255 {
            let level = level as u8;
            saturated = row.iter().fold(0u32, |n, &v| n + u32::from(v >= level)) as usize;
        }
        for (d, &v) in dst.iter_mut().zip(row) {
            *d = v as f32;
        }
        saturated
    }
}

fn from_8bit(w: usize, h: usize, params: &GrayParams, sample: impl Fn(usize, usize) -> u8, buf: Vec<f32>) -> GrayRoi {
    let level = params.saturation_level.unwrap_or(255).min(256);
    let mut data = recycle(buf, w * h);
    let mut saturated = 0usize;
    for y in 0..h {
        for x in 0..w {
            let v = sample(x, y);
            saturated += (v as u32 >= level) as usize;
            data.push(v as f32);
        }
    }
    finish_8bit(w, h, params, data, saturated)
}

kernel! {
    /// Mean of every fourth row of `data` (`w` wide), scaled so that `full_scale` reads 255.
    fn raw_level(data: &[f32], w: usize, full_scale: f64) -> f64 {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for row in data.chunks_exact(w.max(1)).step_by(4) {
            // Eight f32 lanes per row (vectorised), then f64 across rows.
            let mut lanes = [0f32; 8];
            let mut chunks = row.chunks_exact(8);
            for c in chunks.by_ref() {
                for (l, &v) in lanes.iter_mut().zip(c) {
                    *l += v;
                }
            }
            sum += lanes.iter().map(|&v| v as f64).sum::<f64>()
                + chunks.remainder().iter().map(|&v| v as f64).sum::<f64>();
            n += row.len();
        }
        if n == 0 {
            0.0
        } else {
            sum / n as f64 * 255.0 / full_scale
        }
    }
}

fn finish_8bit(w: usize, h: usize, params: &GrayParams, mut data: Vec<f32>, saturated: usize) -> GrayRoi {
    let level = raw_level(&data, w, 255.0);
    match params.mapping {
        GrayMapping::Auto => {}
        GrayMapping::Linear => stretch(&mut data, params.linear_range[0], params.linear_range[1]),
        GrayMapping::Percentile => {
            let (lo, hi) = percentiles_u8(&data, params.percentile);
            stretch(&mut data, lo, hi);
        }
    }
    GrayRoi {
        plane: Plane { width: w, height: h, data },
        saturated_fraction: saturated as f64 / (w * h).max(1) as f64,
        raw_level: level,
    }
}

fn from_16bit(w: usize, h: usize, params: &GrayParams, sample: impl Fn(usize, usize) -> u16, buf: Vec<f32>) -> GrayRoi {
    let level = params.saturation_level.unwrap_or(65535);
    let mut data = recycle(buf, w * h);
    let mut saturated = 0usize;
    // Histogram in 16-count bins: percentiles to within 16 counts are plenty for a stretch.
    let mut hist = vec![0u32; 4096];
    for y in 0..h {
        for x in 0..w {
            let v = sample(x, y);
            saturated += (v as u32 >= level) as usize;
            hist[(v >> 4) as usize] += 1;
            data.push(v as f32);
        }
    }
    let (lo, hi) = match params.mapping {
        GrayMapping::Linear => (params.linear_range[0], params.linear_range[1]),
        GrayMapping::Auto | GrayMapping::Percentile => {
            let n = (w * h) as f64;
            (hist_percentile(&hist, n, params.percentile[0]), hist_percentile(&hist, n, params.percentile[1]))
        }
    };
    let raw = raw_level(&data, w, f64::from(params.saturation_level.unwrap_or(65535).max(1)));
    stretch(&mut data, lo, hi);
    GrayRoi {
        plane: Plane { width: w, height: h, data },
        saturated_fraction: saturated as f64 / (w * h).max(1) as f64,
        raw_level: raw,
    }
}

/// Raw value below which `pct` percent of the samples lie, interpolated inside its bin.
fn hist_percentile(hist: &[u32], n: f64, pct: f64) -> f64 {
    let target = (pct / 100.0).clamp(0.0, 1.0) * n;
    let mut acc = 0.0;
    for (bin, &count) in hist.iter().enumerate() {
        let next = acc + count as f64;
        if next >= target && count > 0 {
            let frac = (target - acc) / count as f64;
            return (bin as f64 + frac) * 16.0;
        }
        acc = next;
    }
    hist.len() as f64 * 16.0
}

fn percentiles_u8(data: &[f32], pct: [f64; 2]) -> (f64, f64) {
    let mut hist = [0u32; 256];
    for &v in data {
        hist[v as usize] += 1;
    }
    let n = data.len() as f64;
    let find = |p: f64| {
        let target = (p / 100.0).clamp(0.0, 1.0) * n;
        let mut acc = 0.0;
        for (v, &c) in hist.iter().enumerate() {
            acc += c as f64;
            if acc >= target && c > 0 {
                return v as f64;
            }
        }
        255.0
    };
    (find(pct[0]), find(pct[1]))
}

kernel! {
    /// `[lo, hi]` onto 0 to 255, clamped.
    fn stretch(data: &mut [f32], lo: f64, hi: f64) {
        let span = (hi - lo).max(1e-6);
        let scale = (255.0 / span) as f32;
        let lo = lo as f32;
        for v in data.iter_mut() {
            *v = ((*v - lo) * scale).clamp(0.0, 255.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, ImageBuffer, Luma, Rgb, RgbImage};

    fn roi(w: u32, h: u32) -> RoiRect {
        RoiRect { x: 1, y: 2, width: w, height: h }
    }

    #[test]
    fn eight_bit_is_identity_inside_the_roi() {
        let img = GrayImage::from_fn(10, 10, |x, y| Luma([(x * 10 + y) as u8]));
        let g = to_gray(&DynamicImage::ImageLuma8(img), &roi(4, 3), &GrayParams::default()).unwrap();
        assert_eq!(g.plane.at(0, 0), 12.0);
        assert_eq!(g.plane.at(3, 2), 44.0);
        assert_eq!(g.saturated_fraction, 0.0);
    }

    #[test]
    fn rgb_uses_luma_weights() {
        let img = RgbImage::from_pixel(10, 10, Rgb([255, 0, 0]));
        let g = to_gray(&DynamicImage::ImageRgb8(img), &roi(2, 2), &GrayParams::default()).unwrap();
        assert_eq!(g.plane.at(0, 0), 76.0); // round(0.299 × 255)
    }

    #[test]
    fn twelve_bit_counts_are_stretched_not_blackened() {
        // A 12-bit ramp: to_luma8 would give values 0 to 15.
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(64, 64, |x, y| Luma([((x + 64 * y) as u16) % 4096]));
        let g = to_gray(
            &DynamicImage::ImageLuma16(img),
            &RoiRect { x: 0, y: 0, width: 64, height: 64 },
            &GrayParams::default(),
        )
        .unwrap();
        let max = g.plane.data.iter().cloned().fold(0.0f32, f32::max);
        let min = g.plane.data.iter().cloned().fold(255.0f32, f32::min);
        assert!(max > 250.0 && min < 5.0, "{min} {max}");
    }

    #[test]
    fn saturation_counts_raw_values() {
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(10, 10, |x, _| Luma([if x < 5 { 16383 } else { 1000 }]));
        let params = GrayParams { saturation_level: Some(16383), ..GrayParams::default() };
        let g =
            to_gray(&DynamicImage::ImageLuma16(img), &RoiRect { x: 0, y: 0, width: 10, height: 10 }, &params).unwrap();
        assert!((g.saturated_fraction - 0.5).abs() < 1e-12);
    }

    proptest::proptest! {
        /// The row-slice fast path for 8-bit frames against a per-pixel reference.
        #[test]
        fn eight_bit_fast_path_equals_per_pixel(w in 8u32..40, h in 8u32..40, x in 0u32..8, y in 0u32..8, level in 1u32..300, seed in proptest::prelude::any::<u64>(), percentile in proptest::prelude::any::<bool>()) {
            let mut s = seed;
            let img = GrayImage::from_fn(w, h, |_, _| { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); Luma([(s >> 56) as u8]) });
            let roi = RoiRect { x, y, width: w - x, height: h - y };
            let params = GrayParams { saturation_level: Some(level), mapping: if percentile { GrayMapping::Percentile } else { GrayMapping::Auto }, ..GrayParams::default() };
            let fast = to_gray(&DynamicImage::ImageLuma8(img.clone()), &roi, &params).unwrap();
            let slow = from_8bit(roi.width as usize, roi.height as usize, &params, |px, py| img.get_pixel(px as u32 + x, py as u32 + y)[0], Vec::new());
            proptest::prop_assert_eq!(fast, slow);
        }
    }

    /// The AVX2 copies of the conversion kernels against the portable ones.
    #[cfg(target_arch = "x86_64")]
    mod avx2 {
        use super::super::*;
        use proptest::prelude::*;

        fn random(n: usize, seed: u64) -> Vec<u64> {
            let mut s = seed;
            (0..n)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    s
                })
                .collect()
        }

        fn bits(v: &[f32]) -> Vec<u32> {
            v.iter().map(|v| v.to_bits()).collect()
        }

        proptest! {
            /// Widening and the saturation count, levels above 255 (no count) included.
            #[test]
            fn widen_row_equals_portable(n in 0usize..300, level in 0u32..300, seed in any::<u64>()) {
                if !crate::base::simd::cpu_has_avx2() {
                    eprintln!("AVX2 side skipped: this CPU lacks AVX2");
                    return Ok(());
                }
                let row: Vec<u8> = random(n, seed).iter().map(|&s| (s >> 56) as u8).collect();
                let (mut portable, mut avx2) = (vec![0f32; n], vec![0f32; n]);
                let count = widen_row::portable(&row, level, &mut portable);
                // SAFETY: the CPU has the features the AVX2 copy is compiled for (checked above).
                prop_assert_eq!(count, unsafe { widen_row::avx2(&row, level, &mut avx2) });
                prop_assert_eq!(bits(&portable), bits(&avx2));
            }

            /// The brightness sum in f32 lanes, rows of every length against the 8 lanes.
            #[test]
            fn raw_level_equals_portable(w in 0usize..70, h in 0usize..40, seed in any::<u64>(), full_scale in 1.0f64..65535.0) {
                if !crate::base::simd::cpu_has_avx2() {
                    eprintln!("AVX2 side skipped: this CPU lacks AVX2");
                    return Ok(());
                }
                let data: Vec<f32> = random(w * h, seed).iter().map(|&s| (s >> 40) as f32 / 65536.0).collect();
                let portable = raw_level::portable(&data, w, full_scale);
                // SAFETY: as above.
                let avx2 = unsafe { raw_level::avx2(&data, w, full_scale) };
                prop_assert_eq!(portable.to_bits(), avx2.to_bits());
            }

            /// The stretch, with ranges inside, around and beyond the values.
            #[test]
            fn stretch_equals_portable(n in 0usize..300, lo in -100.0f64..20000.0, span in -10.0f64..20000.0, seed in any::<u64>()) {
                if !crate::base::simd::cpu_has_avx2() {
                    eprintln!("AVX2 side skipped: this CPU lacks AVX2");
                    return Ok(());
                }
                let mut portable: Vec<f32> = random(n, seed).iter().map(|&s| (s >> 48) as f32).collect();
                let mut avx2 = portable.clone();
                stretch::portable(&mut portable, lo, lo + span);
                // SAFETY: as above.
                unsafe { stretch::avx2(&mut avx2, lo, lo + span) };
                prop_assert_eq!(bits(&portable), bits(&avx2));
            }
        }
    }

    #[test]
    fn linear_mapping_clamps() {
        let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(10, 10, |x, _| Luma([x as u16 * 1000]));
        let params =
            GrayParams { mapping: GrayMapping::Linear, linear_range: [1000.0, 6000.0], ..GrayParams::default() };
        let g =
            to_gray(&DynamicImage::ImageLuma16(img), &RoiRect { x: 0, y: 0, width: 10, height: 10 }, &params).unwrap();
        assert_eq!(g.plane.at(0, 0), 0.0);
        assert!((g.plane.at(2, 0) - 51.0).abs() < 1e-3);
        assert_eq!(g.plane.at(9, 0), 255.0);
    }
}
