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

use crate::grid::Mask;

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

impl Default for CannyParams {
    fn default() -> Self {
        CannyParams {
            low_threshold: 50.0,
            high_threshold: 150.0,
            l2_gradient: false,
        }
    }
}

const CANNY_SHIFT: i64 = 15;
/// `tan 22.5°` in Q15, rounded as OpenCV does.
const TG22: i64 = 13573;

/// Edge map of `src`: 255 on edge pixels, 0 elsewhere (Figure 5.2, step 5).
pub fn canny(src: &Mask, params: &CannyParams) -> Mask {
    let (w, h) = (src.width, src.height);
    let mut edges = Mask::new(w, h);
    if w == 0 || h == 0 {
        return edges;
    }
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
    let low = lo_t.floor() as i32;
    let high = hi_t.floor() as i32;

    // 1. Sobel with replicated border. Rows are padded by one column on each side.
    let pw = w + 2;
    let mut dx = vec![0i16; w * h];
    let mut dy = vec![0i16; w * h];
    let mut padded = vec![0i16; 3 * pw];
    let fill_row = |buf: &mut [i16], y: usize| {
        let row = src.row(y);
        buf[0] = row[0] as i16;
        for (b, &v) in buf[1..=w].iter_mut().zip(row) {
            *b = v as i16;
        }
        buf[w + 1] = row[w - 1] as i16;
    };
    for y in 0..h {
        let (up, rest) = padded.split_at_mut(pw);
        let (mid, down) = rest.split_at_mut(pw);
        fill_row(up, y.saturating_sub(1));
        fill_row(mid, y);
        fill_row(down, (y + 1).min(h - 1));
        let gx = &mut dx[y * w..(y + 1) * w];
        let gy = &mut dy[y * w..(y + 1) * w];
        for x in 0..w {
            let (l, c, r) = (x, x + 1, x + 2);
            gx[x] = (up[r] - up[l]) + 2 * (mid[r] - mid[l]) + (down[r] - down[l]);
            gy[x] = (down[l] + 2 * down[c] + down[r]) - (up[l] + 2 * up[c] + up[r]);
        }
    }

    // 2. Magnitude, padded with a zero frame so neighbours outside the image count as 0.
    let mw = w + 2;
    let mut mag = vec![0i32; mw * (h + 2)];
    for y in 0..h {
        let out = &mut mag[(y + 1) * mw + 1..(y + 1) * mw + 1 + w];
        let (gx, gy) = (&dx[y * w..(y + 1) * w], &dy[y * w..(y + 1) * w]);
        if params.l2_gradient {
            for ((m, &a), &b) in out.iter_mut().zip(gx).zip(gy) {
                *m = a as i32 * a as i32 + b as i32 * b as i32;
            }
        } else {
            for ((m, &a), &b) in out.iter_mut().zip(gx).zip(gy) {
                *m = (a as i32).abs() + (b as i32).abs();
            }
        }
    }

    // 3. Non-maximum suppression. map: 0 = candidate, 1 = not an edge, 2 = edge.
    let mut map = vec![1u8; mw * (h + 2)];
    let mut stack: Vec<usize> = Vec::new();
    for y in 0..h {
        let base = (y + 1) * mw + 1;
        for x in 0..w {
            let i = base + x;
            let m = mag[i];
            if m <= low {
                continue;
            }
            let xs = dx[y * w + x] as i64;
            let ys = dy[y * w + x] as i64;
            let ax = xs.abs();
            let ay = ys.abs() << CANNY_SHIFT;
            let tg22x = ax * TG22;
            let is_max = if ay < tg22x {
                m > mag[i - 1] && m >= mag[i + 1]
            } else {
                let tg67x = tg22x + (ax << (CANNY_SHIFT + 1));
                if ay > tg67x {
                    m > mag[i - mw] && m >= mag[i + mw]
                } else {
                    let s: isize = if (xs ^ ys) < 0 { -1 } else { 1 };
                    m > mag[(i - mw).wrapping_add_signed(-s)]
                        && m > mag[(i + mw).wrapping_add_signed(s)]
                }
            };
            if !is_max {
                continue;
            }
            if m > high {
                map[i] = 2;
                stack.push(i);
            } else {
                map[i] = 0;
            }
        }
    }

    // 4. Hysteresis through the 8 neighbours; the padding frame stays 1 and stops it.
    let neighbours = [
        -(mw as isize) - 1,
        -(mw as isize),
        -(mw as isize) + 1,
        -1,
        1,
        mw as isize - 1,
        mw as isize,
        mw as isize + 1,
    ];
    while let Some(i) = stack.pop() {
        for &o in &neighbours {
            let j = i.wrapping_add_signed(o);
            if map[j] == 0 {
                map[j] = 2;
                stack.push(j);
            }
        }
    }
    for y in 0..h {
        let src_row = &map[(y + 1) * mw + 1..(y + 1) * mw + 1 + w];
        for (e, &m) in edges.data[y * w..(y + 1) * w].iter_mut().zip(src_row) {
            *e = if m == 2 { 255 } else { 0 };
        }
    }
    edges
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
        let px =
            |x: i64, y: i64| src.at(x.clamp(0, w - 1) as usize, y.clamp(0, h - 1) as usize) as i64;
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
        let (mut lo, mut hi) = (
            params.low_threshold.min(params.high_threshold),
            params.low_threshold.max(params.high_threshold),
        );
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
            data: state
                .iter()
                .map(|&s| if s == 2 { 255 } else { 0 })
                .collect(),
        }
    }

    #[test]
    fn vertical_step_gives_one_column_of_edges() {
        let src = Mask::from_vec(
            20,
            12,
            (0..240)
                .map(|i| if i % 20 >= 8 { 255 } else { 0 })
                .collect(),
        )
        .unwrap();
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
        let e = canny(
            &src,
            &CannyParams {
                low_threshold: 50.0,
                high_threshold: 300.0,
                l2_gradient: false,
            },
        );
        let kept = (0..15)
            .filter(|&y| e.at(9, y) == 255 || e.at(10, y) == 255)
            .count();
        assert!(kept >= 13, "weak part of the edge lost: {kept} of 15 rows");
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
