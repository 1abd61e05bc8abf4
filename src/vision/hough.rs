//! Step 6 of Figure 5.2: Hough line transform (eq. 5.3).
//!
//! Every edge pixel `(x, y)` votes for the lines `ρ = x·cos θ + y·sin θ` through it, with `θ`
//! stepped by `theta_resolution` inside `[θ_min, θ_max)` only: the window around the edge
//! normal `θ_c` of the travel direction, since step 7 rejects every other line anyway. The
//! accumulator, its quantisation and the local-maximum test are OpenCV's `HoughLines`
//! (standard transform), so results match `cv2.HoughLinesWithAccumulator` on the same window;
//! each line carries its votes.

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::Mask;
use crate::base::simd::kernel;
use crate::vision::lines::EdgeLine;

/// The `[hough]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HoughParams {
    /// Distance resolution of the accumulator, px.
    pub rho_resolution_px: f64,
    /// Angle resolution of the accumulator, degrees.
    pub theta_resolution_deg: f64,
    /// A line needs more than this many votes. Default: `vote_fraction` × the ROI's extent
    /// along the travel direction.
    pub vote_threshold: Option<u32>,
    /// Vote threshold as a share of the ROI's extent along travel, when `vote_threshold` is unset.
    pub vote_fraction: f64,
    /// Half width of the θ window around the edge normal, degrees.
    pub theta_window_deg: f64,
    /// At most this many lines are returned, strongest first.
    pub max_lines: usize,
}

impl HoughParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check::positive("rho_resolution_px", self.rho_resolution_px)?;
        check::positive("theta_resolution_deg", self.theta_resolution_deg)?;
        let w = self.theta_window_deg;
        check::require(w > 0.0 && w <= 90.0, "theta_window_deg", w, "must be in (0, 90]")?;
        let f = self.vote_fraction;
        check::require(f > 0.0 && f <= 1.0, "vote_fraction", f, "must be in (0, 1]")?;
        check::require(self.max_lines > 0, "max_lines", self.max_lines, "must be at least 1")?;
        Ok(())
    }
}

impl Default for HoughParams {
    fn default() -> Self {
        HoughParams {
            rho_resolution_px: 1.0,
            theta_resolution_deg: 0.5,
            vote_threshold: None,
            vote_fraction: 0.2,
            theta_window_deg: 10.0,
            max_lines: 32,
        }
    }
}

/// The accumulator geometry of one call, resolved from [`HoughParams`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoughWindow {
    /// ρ step, px.
    pub rho_step_px: f64,
    /// θ step, rad.
    pub theta_step_rad: f64,
    /// First θ, rad.
    pub theta_min_rad: f64,
    /// Last θ, rad (voted for unless it is a half turn from the first).
    pub theta_max_rad: f64,
    /// A line needs more than this many votes.
    pub vote_threshold: u32,
    /// At most this many lines.
    pub max_lines: usize,
}

/// Lines of `edges` (non-zero pixels) with more than `window.vote_threshold` votes, strongest
/// first, ties in accumulator order (Figure 5.2, step 6).
pub fn hough_lines(edges: &Mask, window: &HoughWindow) -> Vec<EdgeLine> {
    hough_lines_reusing(edges, window, &mut Vec::new())
}

kernel! {
    /// [`hough_lines`] with the accumulator kept in `accum` between calls.
    pub fn hough_lines_reusing(edges: &Mask, window: &HoughWindow, accum: &mut Vec<i32>) -> Vec<EdgeLine> {
        let (w, h) = (edges.width, edges.height);
        let rho = window.rho_step_px;
        let theta = window.theta_step_rad;
        if w == 0 || h == 0 || rho.is_nan() || theta.is_nan() || rho <= 0.0 || theta <= 0.0 {
            return Vec::new();
        }
        // OpenCV ≥ 4.5: both ends of the range are voted for, except a last angle a half turn
        // from the first, which would find every line twice.
        let span = window.theta_max_rad - window.theta_min_rad;
        if span.is_nan() || span < 0.0 {
            return Vec::new();
        }
        let mut numangle = (span / theta).floor() as usize + 1;
        if numangle > 1 && (std::f64::consts::PI - (numangle - 1) as f64 * theta).abs() < theta / 2.0 {
            numangle -= 1;
        }
        let numrho = round_half_even(((w + h) as f64 * 2.0 + 1.0) / rho).max(1) as usize;
        let irho = 1.0 / rho;

        // 1. Sine and cosine tables, with θ accumulated in f32 as OpenCV does.
        let mut tab_sin = Vec::with_capacity(numangle);
        let mut tab_cos = Vec::with_capacity(numangle);
        let mut ang = window.theta_min_rad as f32;
        for _ in 0..numangle {
            tab_sin.push((f64::from(ang).sin() * irho) as f32);
            tab_cos.push((f64::from(ang).cos() * irho) as f32);
            ang += theta as f32;
        }

        // 2. Votes, into an accumulator padded by one cell on every side.
        let stride = numrho + 2;
        let offset = ((numrho - 1) / 2) as i32;
        // Only the ρ bins the ROI's corners can reach (with one cell of margin) are zeroed and
        // scanned; OpenCV's accumulator is twice as wide as any ROI needs.
        let (mut r_lo, mut r_hi) = (numrho as i32 - 1, 0i32);
        let (right, bottom) = ((w - 1) as f32, (h - 1) as f32);
        for n in 0..numangle {
            for (cx, cy) in [(0.0, 0.0), (right, 0.0), (0.0, bottom), (right, bottom)] {
                let r = round_ties_even_f32(cx * tab_cos[n] + cy * tab_sin[n]) + offset;
                r_lo = r_lo.min(r);
                r_hi = r_hi.max(r);
            }
        }
        let r_lo = r_lo.clamp(0, numrho as i32 - 1) as usize;
        let r_hi = r_hi.clamp(0, numrho as i32 - 1) as usize;
        accum.resize((numangle + 2) * stride, 0);
        for n in 0..numangle + 2 {
            // Cells r_lo − 1 ..= r_hi + 1 of row n (accumulator index r + 1).
            accum[n * stride + r_lo..=n * stride + r_hi + 2].fill(0);
        }
        let mut bins = vec![0i32; numangle];
        let acc = &mut accum[..];
        let mut vote = |x: usize, y: usize| {
            let (xf, yf) = (x as f32, y as f32);
            // ρ bins for every angle first (a loop that vectorises), then the votes.
            for ((r, &cs), &sn) in bins.iter_mut().zip(&tab_cos).zip(&tab_sin) {
                *r = round_ties_even_f32(xf * cs + yf * sn) + offset;
            }
            for (n, &r) in bins.iter().enumerate() {
                // A negative bin wraps to a huge index and fails the one comparison.
                let r = r as usize;
                if r < numrho {
                    acc[(n + 1) * stride + r + 1] += 1;
                }
            }
        };
        for y in 0..h {
            let row = edges.row(y);
            // Edge maps are mostly empty: skip 32 zero pixels at a time (an OR that vectorises).
            let mut chunks = row.chunks_exact(32);
            for (c, chunk) in chunks.by_ref().enumerate() {
                if chunk.iter().fold(0u8, |a, &e| a | e) == 0 {
                    continue;
                }
                for (k, &e) in chunk.iter().enumerate() {
                    if e != 0 {
                        vote(c * 32 + k, y);
                    }
                }
            }
            let tail = w - chunks.remainder().len();
            for (k, &e) in chunks.remainder().iter().enumerate() {
                if e != 0 {
                    vote(tail + k, y);
                }
            }
        }

        // 3. Local maxima above the threshold (strict on one side, as OpenCV).
        let threshold = window.vote_threshold as i32;
        let mut peaks: Vec<usize> = Vec::new();
        for n in 0..numangle {
            let row_start = (n + 1) * stride + r_lo + 1;
            let row = &accum[row_start..=(n + 1) * stride + r_hi + 1];
            // Nearly every cell is below the threshold: test eight at a time first.
            for (c, cells) in row.chunks(8).enumerate() {
                if cells.iter().fold(i32::MIN, |m, &a| m.max(a)) <= threshold {
                    continue;
                }
                for k in 0..cells.len() {
                    let base = row_start + c * 8 + k;
                    let a = accum[base];
                    if a > threshold
                        && a > accum[base - 1]
                        && a >= accum[base + 1]
                        && a > accum[base - stride]
                        && a >= accum[base + stride]
                    {
                        peaks.push(base);
                    }
                }
            }
        }

        // 4. Strongest first; equal votes keep accumulator order.
        peaks.sort_by(|&a, &b| accum[b].cmp(&accum[a]).then(a.cmp(&b)));
        peaks.truncate(window.max_lines);
        peaks
            .into_iter()
            .map(|idx| {
                let n = idx / stride - 1;
                let r = idx - (n + 1) * stride - 1;
                EdgeLine {
                    rho_px: f64::from((r as f32 - (numrho - 1) as f32 * 0.5) * rho as f32),
                    theta_rad: f64::from(window.theta_min_rad as f32 + n as f32 * theta as f32),
                    votes: accum[idx] as u32,
                }
            })
            .collect()
    }
}

/// `cvRound` for |v| < 2²²: adding and removing 1.5·2²³ leaves `v` rounded to the nearest
/// integer, ties to even, in the default rounding mode; no libm call (`roundevenf` is one
/// without SSE4.1).
/// The sum's bit pattern holds the rounded integer in its low mantissa bits, so no float to
/// int conversion (and its saturation checks) is needed.
#[inline]
fn round_ties_even_f32(v: f32) -> i32 {
    const MAGIC: f32 = 12_582_912.0;
    (v + MAGIC).to_bits() as i32 - MAGIC.to_bits() as i32
}

pub(crate) fn round_half_even(v: f64) -> i64 {
    v.round_ties_even() as i64
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn window(min_deg: f64, max_deg: f64, threshold: u32) -> HoughWindow {
        HoughWindow {
            rho_step_px: 1.0,
            theta_step_rad: 0.5f64.to_radians(),
            theta_min_rad: min_deg.to_radians(),
            theta_max_rad: max_deg.to_radians(),
            vote_threshold: threshold,
            max_lines: 100,
        }
    }

    /// Naive reference: for one (θ, ρ) cell, count the edge pixels on it directly. The cell's
    /// angle is found again the way OpenCV steps it (θ accumulated in f32).
    fn naive_votes(edges: &Mask, win: &HoughWindow, theta_rad: f32, rho_px: f32) -> u32 {
        let numrho = round_half_even(((edges.width + edges.height) as f64 * 2.0 + 1.0) / win.rho_step_px) as i32;
        let target = (rho_px / win.rho_step_px as f32 + ((numrho - 1) as f32) * 0.5).round() as i32;
        let n = ((theta_rad - win.theta_min_rad as f32) / win.theta_step_rad as f32).round() as usize;
        let mut ang = win.theta_min_rad as f32;
        for _ in 0..n {
            ang += win.theta_step_rad as f32;
        }
        let (s, c) = (((ang as f64).sin() / win.rho_step_px) as f32, ((ang as f64).cos() / win.rho_step_px) as f32);
        let mut votes = 0;
        for y in 0..edges.height {
            for x in 0..edges.width {
                if edges.at(x, y) != 0
                    && (x as f32 * c + y as f32 * s).round_ties_even() as i32 + (numrho - 1) / 2 == target
                {
                    votes += 1;
                }
            }
        }
        votes
    }

    #[test]
    fn finds_a_vertical_line_with_its_votes() {
        let mut e = Mask::new(50, 40);
        for y in 0..40 {
            e.data[y * 50 + 17] = 255;
        }
        let lines = hough_lines(&e, &window(-10.0, 10.0, 35));
        // A short line votes equally for the θ bins next to its own (OpenCV keeps such
        // plateau peaks; step 7 merges them): all lie within 1° and 0.5 px.
        assert!(!lines.is_empty() && lines.len() <= 3, "{lines:?}");
        for l in &lines {
            assert!((l.rho_px - 17.0).abs() <= 0.5 && l.theta_rad.abs() <= 1f64.to_radians() + 1e-6, "{l:?}");
            assert_eq!(l.votes, 40);
        }
    }

    #[test]
    fn window_excludes_lines_outside_it() {
        let mut e = Mask::new(50, 40);
        for x in 0..50 {
            e.data[20 * 50 + x] = 255; // horizontal line: normal at 90°
        }
        assert!(hough_lines(&e, &window(-10.0, 10.0, 20)).is_empty());
        let lines = hough_lines(&e, &window(80.0, 100.0, 20));
        assert!((lines[0].theta_rad - std::f64::consts::FRAC_PI_2).abs() <= 1f64.to_radians() + 1e-6);
        assert!((lines[0].rho_px - 20.0).abs() <= 0.5);
        assert_eq!(lines[0].votes, 50);
    }

    /// The AVX2 copy of the Hough body against the portable one.
    #[cfg(target_arch = "x86_64")]
    mod avx2 {
        use super::super::*;
        use super::window;
        use proptest::prelude::*;

        proptest! {
            /// Lines, accumulator and all, on random edge maps and windows (empty ones too).
            #[test]
            fn hough_equals_portable(seed in any::<u64>(), w in 1usize..120, h in 1usize..60, lo in -100.0f64..100.0, span in 0.0f64..60.0, density in 0u64..30, threshold in 0u32..20) {
                if !crate::base::simd::cpu_has_avx2() {
                    eprintln!("AVX2 side skipped: this CPU lacks AVX2");
                    return Ok(());
                }
                let mut s = seed;
                let mut e = Mask::new(w, h);
                for p in e.data.iter_mut() {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    if (s >> 33) % 100 < density {
                        *p = 255;
                    }
                }
                let win = window(lo, lo + span, threshold);
                let (mut acc_portable, mut acc_avx2) = (Vec::new(), Vec::new());
                let portable = hough_lines_reusing::portable(&e, &win, &mut acc_portable);
                // SAFETY: the CPU has the features the AVX2 copy is compiled for (checked above).
                let avx2 = unsafe { hough_lines_reusing::avx2(&e, &win, &mut acc_avx2) };
                prop_assert_eq!(portable, avx2);
                prop_assert_eq!(acc_portable, acc_avx2);
            }
        }
    }

    proptest! {
        #[test]
        fn votes_equal_a_direct_count(seed in any::<u64>(), w in 5usize..40, h in 5usize..40, lo in -30.0f64..0.0) {
            let mut s = seed;
            let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); s >> 33 };
            let mut e = Mask::new(w, h);
            let x0 = (next() % w as u64) as usize;
            for y in 0..h { e.data[y * w + (x0 + y / 7) % w] = 255; }
            for _ in 0..(w * h / 10) { let i = (next() % (w * h) as u64) as usize; e.data[i] = 255; }
            let win = window(lo, lo + 40.0, 3);
            for line in hough_lines(&e, &win) {
                prop_assert_eq!(line.votes, naive_votes(&e, &win, line.theta_rad as f32, line.rho_px as f32));
                prop_assert!(line.votes > 3);
            }
        }
    }
}
