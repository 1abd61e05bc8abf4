//! Step 5 of Figure 5.2: Canny edge detection.
//!
//! The same edges as OpenCV's `cv::Canny(src, lo, hi, 3, L2gradient)` on 8-bit input:
//! 1. 3×3 Sobel `G_x`, `G_y` with the border replicated;
//! 2. magnitude `|G_x| + |G_y|` (or `G_x² + G_y²` against squared thresholds with
//!    `l2_gradient`);
//! 3. non-maximum suppression in four direction sectors split at 22.5° and 67.5°
//!    (`tan 22.5°` in fixed point, as OpenCV), with the same strict/non-strict comparisons;
//! 4. double threshold (`> low` candidate, `> high` strong) and hysteresis through all
//!    **8** neighbours (imageproc's looks at 6 and loses edges that are weak at one end).

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::Mask;
use crate::base::simd::kernel;

/// The `[canny]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CannyParams {
    /// Lower hysteresis threshold on the gradient magnitude.
    pub low_threshold: f64,
    /// Upper hysteresis threshold on the gradient magnitude.
    pub high_threshold: f64,
    /// Euclidean gradient magnitude instead of `|G_x| + |G_y|`.
    pub l2_gradient: bool,
}

impl CannyParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let ok = self.low_threshold >= 0.0 && self.high_threshold >= 0.0;
        check::require(ok, "low_threshold", self.low_threshold, "thresholds must be 0 or positive")?;
        Ok(())
    }
}

impl Default for CannyParams {
    fn default() -> Self {
        CannyParams { low_threshold: 50.0, high_threshold: 150.0, l2_gradient: false }
    }
}

const CANNY_SHIFT: i64 = 15;
const NOT_EDGE: u8 = 0;
const CANDIDATE: u8 = 1;
const EDGE: u8 = 255;
/// `tan 22.5°` in Q15, rounded as OpenCV does.
const TG22: i64 = 13573;

/// Edge map of `src`: 255 on edge pixels, 0 elsewhere (Figure 5.2, step 5).
pub fn canny(src: &Mask, params: &CannyParams) -> Mask {
    canny_reusing(src, params, Vec::new())
}

/// [`canny`] building its edge map in `buf`, the storage of an earlier map.
pub fn canny_reusing(src: &Mask, params: &CannyParams, buf: Vec<u8>) -> Mask {
    let (low, high) = thresholds(params);
    // |G_x| + |G_y| ≤ 2 × 1020 fits in i16, which doubles the lanes of every magnitude loop;
    // the squared magnitude needs i32.
    if params.l2_gradient {
        canny_with(src, buf, i32::threshold(low), i32::threshold(high))
    } else {
        canny_with(src, buf, i16::threshold(low), i16::threshold(high))
    }
}

/// A gradient magnitude type: `|G_x| + |G_y|` in i16 or `G_x² + G_y²` in i32.
trait Magnitude: Copy + Ord + Default {
    /// Magnitudes of a row of gradients.
    fn of(gx: &[i16], gy: &[i16], out: &mut [Self]);
    /// A threshold in this type (clamped: no magnitude exceeds the clamp).
    fn threshold(v: i32) -> Self;
}

impl Magnitude for i16 {
    // Always inlined: it is the magnitude loop of both copies of `canny_with`.
    #[inline(always)]
    fn of(gx: &[i16], gy: &[i16], out: &mut [i16]) {
        for ((m, &a), &b) in out.iter_mut().zip(gx).zip(gy) {
            *m = a.wrapping_abs().wrapping_add(b.wrapping_abs());
        }
    }

    fn threshold(v: i32) -> i16 {
        v.clamp(i16::MIN as i32, i16::MAX as i32) as i16
    }
}

impl Magnitude for i32 {
    #[inline(always)]
    fn of(gx: &[i16], gy: &[i16], out: &mut [i32]) {
        for ((m, &a), &b) in out.iter_mut().zip(gx).zip(gy) {
            *m = a as i32 * a as i32 + b as i32 * b as i32;
        }
    }

    fn threshold(v: i32) -> i32 {
        v
    }
}

kernel! {
    /// Steps 1 to 5 with magnitudes of type `M` and the thresholds `low`, `high` in it.
    fn canny_with<M: Magnitude>(src: &Mask, buf: Vec<u8>, low: M, high: M) -> Mask {
        let (w, h) = (src.width, src.height);
        // map: NOT_EDGE, CANDIDATE or EDGE; it is the output once step 5 clears the candidates
        // hysteresis did not reach, which are listed, so no pass over the whole map is needed.
        let mut map = buf;
        map.clear();
        map.resize(w * h, NOT_EDGE);
        let mut candidates: Vec<usize> = Vec::new();
        if w == 0 || h == 0 {
            return Mask { width: w, height: h, data: map };
        }
        // 1.–2. Sobel and magnitude, three rows at a time (rows y − 1, y, y + 1 in a ring), each
        // magnitude row padded with a zero on both ends; rows outside the image are all zero.
        let mw = w + 2;
        let mut mag = vec![M::default(); 3 * mw];
        let mut gx = vec![0i16; 3 * w];
        let mut gy = vec![0i16; 3 * w];
        // Source rows widened to i16 and padded by one replicated pixel, in a ring by row % 3.
        let pw = w + 2;
        let mut padded = vec![0i16; 3 * pw];
        let load_row = |sy: usize, padded: &mut [i16]| {
            let row = src.row(sy);
            let buf = &mut padded[(sy % 3) * pw..(sy % 3 + 1) * pw];
            buf[0] = row[0] as i16;
            for (b, &v) in buf[1..=w].iter_mut().zip(row) {
                *b = v as i16;
            }
            buf[w + 1] = row[w - 1] as i16;
        };
        let sobel_row = |y: usize, padded: &[i16], gx: &mut [i16], gy: &mut [i16], mag: &mut [M]| {
            let slot = |r: usize| &padded[(r % 3) * pw..(r % 3 + 1) * pw];
            let (up, mid, down) = (slot(y.saturating_sub(1)), slot(y), slot((y + 1).min(h - 1)));
            let (ul, uc, ur) = (&up[..w], &up[1..=w], &up[2..w + 2]);
            let (ml, mr) = (&mid[..w], &mid[2..w + 2]);
            let (dl, dc, dr) = (&down[..w], &down[1..=w], &down[2..w + 2]);
            let (gx, gy, m) = (&mut gx[..w], &mut gy[..w], &mut mag[1..=w]);
            for x in 0..w {
                gx[x] = (ur[x] - ul[x]) + 2 * (mr[x] - ml[x]) + (dr[x] - dl[x]);
                gy[x] = (dl[x] + 2 * dc[x] + dr[x]) - (ul[x] + 2 * uc[x] + ur[x]);
            }
            M::of(gx, gy, m);
        };
        let mut stack: Vec<usize> = Vec::new();
        load_row(0, &mut padded);
        if h > 1 {
            load_row(1, &mut padded);
        }
        sobel_row(0, &padded, &mut gx[0..w], &mut gy[0..w], &mut mag[0..mw]);
        for y in 0..h {
            let (cur, next, prev) = (y % 3, (y + 1) % 3, (y + 2) % 3);
            if y + 2 < h {
                load_row(y + 2, &mut padded);
            }
            if y + 1 < h {
                sobel_row(
                    y + 1,
                    &padded,
                    &mut gx[next * w..(next + 1) * w],
                    &mut gy[next * w..(next + 1) * w],
                    &mut mag[next * mw..(next + 1) * mw],
                );
            } else {
                mag[next * mw..(next + 1) * mw].fill(M::default());
            }
            if y == 0 {
                mag[prev * mw..(prev + 1) * mw].fill(M::default());
            }
            let m_prev = &mag[prev * mw..(prev + 1) * mw];
            let m_cur = &mag[cur * mw..(cur + 1) * mw];
            let m_next = &mag[next * mw..(next + 1) * mw];
            let (row_gx, row_gy) = (&gx[cur * w..(cur + 1) * w], &gy[cur * w..(cur + 1) * w]);

            // 3. Non-maximum suppression in the gradient's sector, visiting only the pixels above
            // the low threshold (a few per row of a thresholded image): a bit per pixel of a run
            // of 64 (a comparison that vectorises), then its set bits.
            for (chunk, mags) in m_cur[1..=w].chunks(64).enumerate() {
                let mut above = mags.iter().enumerate().fold(0u64, |b, (k, &m)| b | (u64::from(m > low) << k));
                while above != 0 {
                    let x = chunk * 64 + above.trailing_zeros() as usize;
                    above &= above - 1;
                    let i = x + 1;
                    let m = m_cur[i];
                    let xs = row_gx[x] as i64;
                    let ys = row_gy[x] as i64;
                    let ax = xs.abs();
                    let ay = ys.abs() << CANNY_SHIFT;
                    let tg22x = ax * TG22;
                    let is_max = if ay < tg22x {
                        m > m_cur[i - 1] && m >= m_cur[i + 1]
                    } else {
                        let tg67x = tg22x + (ax << (CANNY_SHIFT + 1));
                        if ay > tg67x {
                            m > m_prev[i] && m >= m_next[i]
                        } else if (xs ^ ys) < 0 {
                            m > m_prev[i + 1] && m > m_next[i - 1]
                        } else {
                            m > m_prev[i - 1] && m > m_next[i + 1]
                        }
                    };
                    if is_max {
                        let j = y * w + x;
                        if m > high {
                            map[j] = EDGE;
                            stack.push(j);
                        } else {
                            map[j] = CANDIDATE;
                            candidates.push(j);
                        }
                    }
                }
            }
        }

        // 4. Hysteresis through the 8 neighbours.
        while let Some(j) = stack.pop() {
            let (x, y) = (j % w, j / w);
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let k = ny * w + nx;
                    if map[k] == CANDIDATE {
                        map[k] = EDGE;
                        stack.push(k);
                    }
                }
            }
        }

        // 5. Weak candidates no strong edge reached are not edges.
        for j in candidates {
            if map[j] == CANDIDATE {
                map[j] = NOT_EDGE;
            }
        }
        Mask { width: w, height: h, data: map }
    }
}

/// Integer thresholds as OpenCV forms them (squared for the L2 magnitude).
fn thresholds(params: &CannyParams) -> (i32, i32) {
    let (mut lo_t, mut hi_t) = (params.low_threshold, params.high_threshold);
    if lo_t > hi_t {
        std::mem::swap(&mut lo_t, &mut hi_t);
    }
    if params.l2_gradient {
        lo_t = lo_t.min(32767.0);
        hi_t = hi_t.min(32767.0);
        if lo_t > 0.0 {
            lo_t *= lo_t;
        }
        if hi_t > 0.0 {
            hi_t *= hi_t;
        }
    }
    (lo_t.floor() as i32, hi_t.floor() as i32)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A deliberately plain Canny with the same definitions: per-pixel Sobel with clamped
    /// reads, neighbour magnitudes read through a function that returns 0 outside, and a
    /// breadth-first flood from the strong pixels.
    pub(crate) fn naive_canny(src: &Mask, params: &CannyParams) -> Mask {
        let (w, h) = (src.width as i64, src.height as i64);
        let px = |x: i64, y: i64| src.at(x.clamp(0, w - 1) as usize, y.clamp(0, h - 1) as usize) as i64;
        let gx = |x: i64, y: i64| {
            px(x + 1, y - 1) + 2 * px(x + 1, y) + px(x + 1, y + 1)
                - px(x - 1, y - 1)
                - 2 * px(x - 1, y)
                - px(x - 1, y + 1)
        };
        let gy = |x: i64, y: i64| {
            px(x - 1, y + 1) + 2 * px(x, y + 1) + px(x + 1, y + 1)
                - px(x - 1, y - 1)
                - 2 * px(x, y - 1)
                - px(x + 1, y - 1)
        };
        let mag = |x: i64, y: i64| {
            if x < 0 || y < 0 || x >= w || y >= h {
                return 0;
            }
            let (a, b) = (gx(x, y), gy(x, y));
            if params.l2_gradient {
                a * a + b * b
            } else {
                a.abs() + b.abs()
            }
        };
        let (mut lo, mut hi) =
            (params.low_threshold.min(params.high_threshold), params.low_threshold.max(params.high_threshold));
        if params.l2_gradient {
            lo = lo.min(32767.0).powi(2);
            hi = hi.min(32767.0).powi(2);
        }
        let (lo, hi) = (lo.floor() as i64, hi.floor() as i64);
        let mut state = vec![1u8; (w * h) as usize];
        let mut queue = std::collections::VecDeque::new();
        for y in 0..h {
            for x in 0..w {
                let m = mag(x, y);
                if m <= lo {
                    continue;
                }
                let (a, b) = (gx(x, y), gy(x, y));
                // Sector from the exact fixed-point tangent test.
                let t22 = a.abs() * TG22;
                let yy = b.abs() << CANNY_SHIFT;
                let keep = if yy < t22 {
                    m > mag(x - 1, y) && m >= mag(x + 1, y)
                } else if yy > t22 + (a.abs() << (CANNY_SHIFT + 1)) {
                    m > mag(x, y - 1) && m >= mag(x, y + 1)
                } else if (a < 0) != (b < 0) {
                    m > mag(x + 1, y - 1) && m > mag(x - 1, y + 1)
                } else {
                    m > mag(x - 1, y - 1) && m > mag(x + 1, y + 1)
                };
                if keep {
                    let i = (y * w + x) as usize;
                    state[i] = if m > hi { 2 } else { 0 };
                    if m > hi {
                        queue.push_back((x, y));
                    }
                }
            }
        }
        while let Some((x, y)) = queue.pop_front() {
            for ny in y - 1..=y + 1 {
                for nx in x - 1..=x + 1 {
                    if nx >= 0 && ny >= 0 && nx < w && ny < h {
                        let i = (ny * w + nx) as usize;
                        if state[i] == 0 {
                            state[i] = 2;
                            queue.push_back((nx, ny));
                        }
                    }
                }
            }
        }
        Mask {
            width: w as usize,
            height: h as usize,
            data: state.iter().map(|&s| if s == 2 { 255 } else { 0 }).collect(),
        }
    }

    #[test]
    fn vertical_step_gives_one_column_of_edges() {
        let src = Mask::from_vec(20, 12, (0..240).map(|i| if i % 20 >= 8 { 255 } else { 0 }).collect()).unwrap();
        let e = canny(&src, &CannyParams::default());
        for y in 0..12 {
            let cols: Vec<usize> = (0..20).filter(|&x| e.at(x, y) == 255).collect();
            assert_eq!(cols, vec![7], "row {y}");
        }
    }

    #[test]
    fn hysteresis_reaches_diagonal_neighbours() {
        // A vertical edge that is strong at the bottom only: the weak part must survive.
        let mut data = vec![0u8; 20 * 20];
        for y in 0..20 {
            for x in 10..20 {
                data[y * 20 + x] = if y >= 15 { 200 } else { 30 };
            }
        }
        let src = Mask::from_vec(20, 20, data).unwrap();
        let e = canny(&src, &CannyParams { low_threshold: 50.0, high_threshold: 300.0, l2_gradient: false });
        let kept = (0..15).filter(|&y| e.at(9, y) == 255 || e.at(10, y) == 255).count();
        assert!(kept >= 13, "weak part of the edge lost: {kept} of 15 rows");
    }

    /// The AVX2 copy of the Canny body against the portable one.
    #[cfg(target_arch = "x86_64")]
    mod avx2 {
        use super::super::*;
        use proptest::prelude::*;

        /// The portable and the AVX2 edge maps of `src` with magnitudes in `M`.
        ///
        /// # Safety
        /// The CPU must have the features the AVX2 copy is compiled for (`cpu_has_avx2`).
        unsafe fn both<M: Magnitude>(src: &Mask, low: i32, high: i32) -> (Mask, Mask) {
            let (low, high) = (M::threshold(low), M::threshold(high));
            (canny_with::portable(src, Vec::new(), low, high), unsafe { canny_with::avx2(src, Vec::new(), low, high) })
        }

        proptest! {
            /// Random and blocky masks, both magnitudes, wide enough for several 64-pixel runs.
            #[test]
            fn canny_equals_portable(w in 1usize..150, h in 1usize..20, seed in any::<u64>(), lo in 0.0f64..300.0, hi in 0.0f64..600.0, l2 in any::<bool>(), blocky in any::<bool>()) {
                if !crate::base::simd::cpu_has_avx2() {
                    eprintln!("AVX2 side skipped: this CPU lacks AVX2");
                    return Ok(());
                }
                let mut s = seed;
                let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 56) as u8 };
                let data: Vec<u8> = (0..w * h).map(|i| if blocky { if (i % w) * 3 > w + (next() as usize % 3) { 220 } else { 20 } } else { next() }).collect();
                let src = Mask::from_vec(w, h, data).unwrap();
                let (low, high) = thresholds(&CannyParams { low_threshold: lo, high_threshold: hi, l2_gradient: l2 });
                // SAFETY: the CPU has the features the AVX2 copy is compiled for (checked above).
                let (portable, avx2) = unsafe { if l2 { both::<i32>(&src, low, high) } else { both::<i16>(&src, low, high) } };
                prop_assert_eq!(portable, avx2);
            }
        }
    }

    proptest! {
        #[test]
        fn fast_canny_equals_naive(w in 1usize..30, h in 1usize..30, seed in any::<u64>(), lo in 0.0f64..300.0, hi in 0.0f64..600.0, l2 in any::<bool>(), blocky in any::<bool>()) {
            let mut s = seed;
            let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 56) as u8 };
            let data: Vec<u8> = (0..w * h).map(|i| if blocky { if (i % w) * 3 > w + (next() as usize % 3) { 220 } else { 20 } } else { next() }).collect();
            let src = Mask::from_vec(w, h, data).unwrap();
            let params = CannyParams { low_threshold: lo, high_threshold: hi, l2_gradient: l2 };
            prop_assert_eq!(canny(&src, &params), naive_canny(&src, &params));
        }
    }
}
