//! Step 4 of Figure 5.2: adaptive threshold (eq. 5.1).
//!
//! `T = factor × mean(I over the reference band)`, recomputed every frame, so a brighter arc
//! or a cooler bead moves the threshold with it. The reference band is the strip of the ROI
//! within `band_half_width_px` of C0 along the travel direction, i.e. the pixels near the
//! measuring line. Output is a binary mask, 255 where the pixel belongs to the bead:
//! `I > T` for `polarity = "bright"` (a bead glowing behind the pool), `I < T` for `"dark"`
//! (a bead lit by the arc from the side).

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::{Mask, Plane, PointPx};
use crate::base::simd::kernel;
use crate::vision::gaussian::{GaussianParams, RowBlur};

/// Whether the bead is brighter or darker than its surroundings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Polarity {
    /// Bead brighter than the substrate.
    #[default]
    Bright,
    /// Bead darker than the substrate.
    Dark,
}

/// The `[threshold]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ThresholdParams {
    /// `factor` in eq. 5.1. Default 1.3 for a bright bead, 0.7 for a dark one.
    pub factor: Option<f64>,
    /// Half width of the reference band along the travel direction, px.
    pub band_half_width_px: f64,
}

impl ThresholdParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        if let Some(f) = self.factor {
            check::positive("factor", f)?;
        }
        check::positive("band_half_width_px", self.band_half_width_px)?;
        Ok(())
    }
}

impl Default for ThresholdParams {
    fn default() -> Self {
        ThresholdParams { factor: None, band_half_width_px: 20.0 }
    }
}

impl ThresholdParams {
    /// The factor in effect for `polarity`.
    pub fn factor_for(&self, polarity: Polarity) -> f64 {
        self.factor.unwrap_or(match polarity {
            Polarity::Bright => 1.3,
            Polarity::Dark => 0.7,
        })
    }
}

/// The mask and the numbers behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct ThresholdOutput {
    /// 255 on bead pixels, 0 elsewhere.
    pub mask: Mask,
    /// `T` of eq. 5.1, working-range units.
    pub threshold: f64,
    /// Mean intensity of the reference band.
    pub band_mean: f64,
}

/// Thresholds `plane` against `factor × mean` of the band through `c0_roi` (eq. 5.1).
///
/// `travel_direction_rad` is φ, the travel direction in the image; the band is
/// `|(p − C0)·(cos φ, sin φ)| ≤ band_half_width_px`.
pub fn adaptive_threshold(
    plane: &Plane,
    c0_roi: PointPx,
    travel_direction_rad: f64,
    polarity: Polarity,
    params: &ThresholdParams,
) -> ThresholdOutput {
    adaptive_threshold_reusing(plane, c0_roi, travel_direction_rad, polarity, params, Vec::new())
}

/// [`adaptive_threshold`] building its mask in `buf`, the storage of an earlier mask.
pub fn adaptive_threshold_reusing(
    plane: &Plane,
    c0_roi: PointPx,
    travel_direction_rad: f64,
    polarity: Polarity,
    params: &ThresholdParams,
    buf: Vec<u8>,
) -> ThresholdOutput {
    let (w, h) = (plane.width, plane.height);
    let band = Band::new(w, h, c0_roi, travel_direction_rad, params);
    // 1. Mean over the band.
    let band_mean = band.mean(|y| plane.row(y));
    let threshold = params.factor_for(polarity) * band_mean;
    // 2. Binary mask.
    let mut data = buf;
    data.resize(w * h, 0);
    for y in 0..h {
        mask_row(plane.row(y), threshold as f32, polarity, &mut data[y * w..(y + 1) * w]);
    }
    ThresholdOutput { mask: Mask { width: w, height: h, data }, threshold, band_mean }
}

/// Steps 3 and 4 in one pass over the rows: each smoothed row is thresholded while it is still
/// in the cache. The band around C0 is smoothed first, since `T` depends on it. The result is
/// identical to [`gaussian_blur`](crate::vision::gaussian::gaussian_blur) followed by
/// [`adaptive_threshold`].
#[allow(clippy::too_many_arguments)]
pub fn smooth_and_threshold(
    gray: &Plane,
    gaussian: &GaussianParams,
    c0_roi: PointPx,
    travel_direction_rad: f64,
    polarity: Polarity,
    params: &ThresholdParams,
    smoothed_buf: Vec<f32>,
    mask_buf: Vec<u8>,
) -> (Plane, ThresholdOutput) {
    let (w, h) = (gray.width, gray.height);
    let mut blur = RowBlur::new(gaussian, w);
    if w == 0 || h == 0 || blur.is_identity() {
        let smoothed = crate::vision::gaussian::gaussian_blur_reusing(gray, gaussian, smoothed_buf);
        let out = adaptive_threshold_reusing(&smoothed, c0_roi, travel_direction_rad, polarity, params, mask_buf);
        return (smoothed, out);
    }
    let band = Band::new(w, h, c0_roi, travel_direction_rad, params);
    let (mut data, mut mask) = (smoothed_buf, mask_buf);
    data.resize(w * h, 0.0);
    mask.resize(w * h, 0);
    // 1. The band's rows, smoothed, give T.
    let (y_lo, y_hi) = band.rows();
    for y in y_lo..y_hi {
        blur.blur_row(gray, y, &mut data[y * w..(y + 1) * w]);
    }
    let band_mean = band.mean(|y| &data[y * w..(y + 1) * w]);
    let threshold = params.factor_for(polarity) * band_mean;
    let t = threshold as f32;
    // 2. Mask the band's rows, then smooth and mask every other row in one go.
    for y in y_lo..y_hi {
        mask_row(&data[y * w..(y + 1) * w], t, polarity, &mut mask[y * w..(y + 1) * w]);
    }
    for y in (0..y_lo).chain(y_hi..h) {
        let row = &mut data[y * w..(y + 1) * w];
        blur.blur_row(gray, y, row);
        mask_row(row, t, polarity, &mut mask[y * w..(y + 1) * w]);
    }
    (
        Plane { width: w, height: h, data },
        ThresholdOutput { mask: Mask { width: w, height: h, data: mask }, threshold, band_mean },
    )
}

kernel! {
    /// 255 where the pixel belongs to the bead.
    fn mask_row(row: &[f32], t: f32, polarity: Polarity, out: &mut [u8]) {
        match polarity {
            Polarity::Bright => {
                for (m, &v) in out.iter_mut().zip(row) {
                    *m = if v > t { 255 } else { 0 };
                }
            }
            Polarity::Dark => {
                for (m, &v) in out.iter_mut().zip(row) {
                    *m = if v < t { 255 } else { 0 };
                }
            }
        }
    }
}

/// The reference band of eq. 5.1: per row, one interval of columns.
struct Band {
    columns: Vec<(usize, usize)>,
}

impl Band {
    fn new(w: usize, h: usize, c0: PointPx, travel_direction_rad: f64, params: &ThresholdParams) -> Band {
        let (dx, dy) = (travel_direction_rad.cos(), travel_direction_rad.sin());
        let half = params.band_half_width_px.max(0.5);
        Band { columns: (0..h).map(|y| band_columns(y, w, c0, dx, dy, half)).collect() }
    }

    /// Rows `[first, end)` that hold band pixels (a strip meets a rectangle in one run of rows).
    fn rows(&self) -> (usize, usize) {
        let first = self.columns.iter().position(|&(a, b)| a < b);
        let last = self.columns.iter().rposition(|&(a, b)| a < b);
        match (first, last) {
            (Some(f), Some(l)) => (f, l + 1),
            _ => (0, 0),
        }
    }

    /// Mean of the band's pixels, rows read through `row`, summed in row order.
    fn mean<'a>(&self, row: impl Fn(usize) -> &'a [f32]) -> f64 {
        let mut sum = 0f64;
        let mut count = 0usize;
        for (y, &(x0, x1)) in self.columns.iter().enumerate() {
            if x0 < x1 {
                sum += row(y)[x0..x1].iter().map(|&v| v as f64).sum::<f64>();
                count += x1 - x0;
            }
        }
        if count > 0 {
            sum / count as f64
        } else {
            0.0
        }
    }
}

/// Columns `[x0, x1)` of row `y` with `|(x − cx)·dx + (y − cy)·dy| ≤ half`.
fn band_columns(y: usize, w: usize, c0: PointPx, dx: f64, dy: f64, half: f64) -> (usize, usize) {
    let along_y = (y as f64 - c0.y) * dy;
    if dx.abs() < 1e-9 {
        return if along_y.abs() <= half { (0, w) } else { (0, 0) };
    }
    let a = (-half - along_y) / dx + c0.x;
    let b = (half - along_y) / dx + c0.x;
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let x0 = lo.ceil().clamp(0.0, w as f64) as usize;
    let x1 = (hi.floor() + 1.0).clamp(0.0, w as f64) as usize;
    (x0, x1.max(x0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn band_image() -> Plane {
        // 40 × 30, bead (200) in columns 15..25, substrate 50.
        Plane::from_vec(40, 30, (0..1200).map(|i| if (15..25).contains(&(i % 40)) { 200.0 } else { 50.0 }).collect())
            .unwrap()
    }

    #[test]
    fn threshold_follows_eq_5_1() {
        let p = band_image();
        let out =
            adaptive_threshold(&p, PointPx::new(20.0, 15.0), FRAC_PI_2, Polarity::Bright, &ThresholdParams::default());
        let mean = (10.0 * 200.0 + 30.0 * 50.0) / 40.0;
        assert!((out.band_mean - mean).abs() < 1e-9);
        assert!((out.threshold - 1.3 * mean).abs() < 1e-9);
        assert_eq!(out.mask.at(20, 3), 255);
        assert_eq!(out.mask.at(14, 3), 0);
    }

    #[test]
    fn dark_polarity_inverts() {
        let p = band_image();
        let params = ThresholdParams { factor: Some(1.0), ..Default::default() };
        let out = adaptive_threshold(&p, PointPx::new(20.0, 15.0), FRAC_PI_2, Polarity::Dark, &params);
        assert_eq!(out.mask.at(20, 3), 0);
        assert_eq!(out.mask.at(5, 3), 255);
    }

    proptest::proptest! {
        /// The fused steps 3–4 against the two stages run one after the other.
        #[test]
        fn fused_smoothing_and_threshold_equal_the_two_stages(w in 1usize..40, h in 1usize..40, deg in 0.0f64..180.0, cx in 0.0f64..40.0, cy in 0.0f64..40.0, k in 0usize..3, seed in proptest::prelude::any::<u64>(), dark in proptest::prelude::any::<bool>()) {
            let mut s = seed;
            let data = (0..w * h).map(|_| { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 56) as f32 }).collect();
            let gray = Plane::from_vec(w, h, data).unwrap();
            let g = GaussianParams { kernel_size: 2 * k + 1, sigma_px: 1.0 };
            let pol = if dark { Polarity::Dark } else { Polarity::Bright };
            let p = ThresholdParams { factor: None, band_half_width_px: 3.0 };
            let c0 = PointPx::new(cx, cy);
            let (smoothed, fused) = smooth_and_threshold(&gray, &g, c0, deg.to_radians(), pol, &p, Vec::new(), Vec::new());
            let two = crate::vision::gaussian::gaussian_blur(&gray, &g);
            let out = adaptive_threshold(&two, c0, deg.to_radians(), pol, &p);
            proptest::prop_assert_eq!(smoothed, two);
            proptest::prop_assert_eq!(fused, out);
        }
    }

    /// The AVX2 copy of the mask kernel against the portable one.
    #[cfg(target_arch = "x86_64")]
    mod avx2 {
        use super::super::*;
        use proptest::prelude::*;

        proptest! {
            /// Both polarities, with thresholds and values that tie (whole numbers).
            #[test]
            fn mask_row_equals_portable(w in 0usize..200, t in 0u32..256, seed in any::<u64>(), dark in any::<bool>()) {
                if !crate::base::simd::cpu_has_avx2() {
                    eprintln!("AVX2 side skipped: this CPU lacks AVX2");
                    return Ok(());
                }
                let mut s = seed;
                let row: Vec<f32> = (0..w)
                    .map(|_| {
                        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                        // Half the values whole (ties with a whole t), half with fractions.
                        if s >> 63 == 0 { (s >> 55) as f32 } else { (s >> 40) as f32 / 65536.0 }
                    })
                    .collect();
                let pol = if dark { Polarity::Dark } else { Polarity::Bright };
                let (mut portable, mut avx2) = (vec![7u8; w], vec![7u8; w]);
                mask_row::portable(&row, t as f32, pol, &mut portable);
                // SAFETY: the CPU has the features the AVX2 copy is compiled for (checked above).
                unsafe { mask_row::avx2(&row, t as f32, pol, &mut avx2) };
                prop_assert_eq!(portable, avx2);
            }
        }
    }

    #[test]
    fn band_columns_match_a_per_pixel_test() {
        let c0 = PointPx::new(17.3, 11.8);
        for deg in [0.0f64, 10.0, 45.0, 87.0, 90.0, 135.0, 200.0] {
            let (dx, dy) = (deg.to_radians().cos(), deg.to_radians().sin());
            for y in 0..30 {
                let (x0, x1) = band_columns(y, 40, c0, dx, dy, 4.0);
                for x in 0..40 {
                    let inside = ((x as f64 - c0.x) * dx + (y as f64 - c0.y) * dy).abs() <= 4.0;
                    assert_eq!(inside, (x0..x1).contains(&x), "deg {deg} x {x} y {y}");
                }
            }
        }
    }
}
