//! A lossy codec's share of an edge's uncertainty (step 11's rows).
//!
//! Block codecs (H.264, JPEG) code each 8×8 block of the frame on its own. Their error moves
//! an edge by an amount shared by the points within a block and different in the next one,
//! and by more than that: the encoder carries a block over from the frame before when its
//! change is small, so the error on the edge changes slowly along it and from frame to frame.
//! Neither shows in the residuals of the line fitted to the points of one edge (step 9): what
//! is shared along a window of a few blocks is taken up by the line. What does show is its
//! trace at the block boundaries: the points' residuals jump there more than between two
//! points within one block.
//!
//! [`BlockJumps`] counts an edge's squared jumps `d²` (neighbouring points' residuals) in
//! log-spaced bins, those across a block boundary and those within a block. [`CodecNoise`]
//! adds them up over the recording and compares the medians (robust to the few points that
//! jump off the edge): half the excess of the median across boundaries over the median within
//! blocks, divided by the median of `χ²₁` (0.455), is the variance of a block's own shift. On a
//! frame that no block codec touched the two kinds of jump are alike (the image noise and the
//! bead's ripples do not know the grid); the excess counts only where the share of the jumps
//! across boundaries above the median within blocks exceeds one half by
//! [`SIGNIFICANT_SHARE_SES`] standard errors. Each edge then has the term
//! [`CODEC_TERM_PER_SHIFT`] times that shift's rms.

use serde::{Deserialize, Serialize};

use crate::base::grid::PointPx;

/// The codec's block size, px: the transform blocks of H.264's high profile and of JPEG.
pub const CODEC_BLOCK_PX: f64 = 8.0;
/// Neighbouring points further apart along the edge than this many times the points' median
/// spacing (a point missed between them) are not a pair.
const MAX_PAIR_GAP_STEPS: f64 = 1.5;
/// Bins of `d²`: [`BINS`] log-spaced from [`LEAST_SQUARE_PX2`] up by a factor of
/// [`BIN_RATIO`] each (to 1 px²); values beyond the ends go in the end bins.
const BINS: usize = 80;
const LEAST_SQUARE_PX2: f64 = 1e-8;
/// `10^0.1`: 80 bins span 8 decades.
const BIN_RATIO: f64 = 1.258_925_411_794_167_2;
/// The median of `χ²₁`.
const CHI2_ONE_MEDIAN: f64 = 0.454_936_423_119_572_7;

/// Counts of squared jumps in 80 log-spaced bins (8 decades up from 1e-8 px²).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JumpCounts {
    bins: [u32; BINS],
}

impl Default for JumpCounts {
    fn default() -> Self {
        JumpCounts { bins: [0; BINS] }
    }
}

impl JumpCounts {
    fn add(&mut self, d2: f64) {
        let k = ((d2.max(LEAST_SQUARE_PX2) / LEAST_SQUARE_PX2).ln() / BIN_RATIO.ln()).floor();
        let k = if k.is_finite() { (k.max(0.0) as usize).min(BINS - 1) } else { BINS - 1 };
        self.bins[k] += 1;
    }

    /// How many jumps.
    pub fn count(&self) -> u64 {
        count(&self.bins)
    }
}

/// How many values `bins` counts.
fn count(bins: &[u32]) -> u64 {
    bins.iter().map(|&c| u64::from(c)).sum()
}

/// `other`'s counts added to `total`'s, bin by bin (saturating).
fn add_counts(total: &mut [u32], other: &[u32]) {
    for (a, b) in total.iter_mut().zip(other) {
        *a = a.saturating_add(*b);
    }
}

/// The `q`-quantile of the values counted in `bins` (log-linear within a bin), px²; `None`
/// when nothing is counted.
fn quantile(bins: &[u32], q: f64) -> Option<f64> {
    let n = count(bins) as f64;
    if n <= 0.0 {
        return None;
    }
    let target = q * n;
    let mut below = 0.0;
    for (k, &c) in bins.iter().enumerate() {
        let c = f64::from(c);
        if c > 0.0 && below + c >= target {
            // Log-linear within the bin.
            let within = ((target - below) / c).clamp(0.0, 1.0);
            return Some(LEAST_SQUARE_PX2 * BIN_RATIO.powf(k as f64 + within));
        }
        below += c;
    }
    None
}

/// The share of the counts above `value` (log-linear within its bin).
fn share_above(bins: &[u32], value: f64) -> f64 {
    let n = count(bins) as f64;
    if n <= 0.0 {
        return 0.0;
    }
    let position = (value.max(LEAST_SQUARE_PX2) / LEAST_SQUARE_PX2).ln() / BIN_RATIO.ln();
    let above: f64 =
        bins.iter().enumerate().map(|(k, &c)| f64::from(c) * (k as f64 + 1.0 - position).clamp(0.0, 1.0)).sum();
    above / n
}

/// An edge's (or a pair's) squared jumps between neighbouring points' residuals, across the
/// codec's block boundaries and within blocks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BlockJumps {
    /// The pairs across a block boundary.
    pub across: JumpCounts,
    /// The pairs within one block.
    pub within: JumpCounts,
}

impl BlockJumps {
    /// The jumps of `points` (`(s, r, p)`: along the edge, px; the residual across it, px; the
    /// point in frame px), in order of `s`, on an edge running along `along` (a unit vector in
    /// the frame). A block boundary lies between two points whose block index differs: the
    /// block row for an edge nearer the frame's vertical, the block column otherwise. (Not
    /// both: the points of a near-vertical edge cross a block column where they cross a pixel
    /// column, where the sub-pixel estimate's own error jumps too, which would count as a
    /// codec's.) Neighbours further apart than 1.5 times the points' median
    /// spacing are not a pair.
    pub fn of(points: &[(f64, f64, PointPx)], along: PointPx) -> BlockJumps {
        let vertical = along.y.abs() >= along.x.abs();
        let block = |p: PointPx| ((if vertical { p.y } else { p.x }) / CODEC_BLOCK_PX).floor();
        let mut gaps: Vec<f64> = points.windows(2).map(|w| (w[1].0 - w[0].0).abs()).collect();
        gaps.sort_by(f64::total_cmp);
        let max_gap = gaps.get(gaps.len() / 2).map_or(0.0, |g| MAX_PAIR_GAP_STEPS * g);
        let mut jumps = BlockJumps::default();
        for pair in points.windows(2) {
            let ((s0, r0, p0), (s1, r1, p1)) = (pair[0], pair[1]);
            if (s1 - s0).abs() > max_gap || !(r1 - r0).is_finite() {
                continue;
            }
            let counts = if block(p0) == block(p1) { &mut jumps.within } else { &mut jumps.across };
            counts.add((r1 - r0).powi(2));
        }
        jumps
    }

    /// Both edges' jumps together.
    pub fn merged(mut self, other: &BlockJumps) -> BlockJumps {
        add_counts(&mut self.across.bins, &other.across.bins);
        add_counts(&mut self.within.bins, &other.within.bins);
        self
    }
}

/// Fewest jumps of each kind before [`CodecNoise`] gives a term.
pub const MIN_PAIRS: u64 = 60;
/// How many standard errors (`0.5/√n`, `n` the jumps across boundaries) the share of those
/// above the median within blocks must exceed one half by.
pub const SIGNIFICANT_SHARE_SES: f64 = 4.0;
/// A lossy codec's error on an edge's place at the measuring line, as a multiple of the rms
/// block shift the jumps show. The error the codec carries along the edge and over from
/// frame to frame is larger than the shifts between neighbouring blocks: measured on the
/// generator's recordings encoded by libx264 at CRF 23 to 35 (docs/accuracy.md, "Compressed
/// video").
pub const CODEC_TERM_PER_SHIFT: f64 = 6.5;

/// The recording's block jumps so far (the measured frames' pairs).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CodecNoise {
    across: Vec<u32>,
    within: Vec<u32>,
}

impl Default for CodecNoise {
    fn default() -> Self {
        CodecNoise { across: vec![0; BINS], within: vec![0; BINS] }
    }
}

impl CodecNoise {
    /// Adds a measured frame's jumps.
    pub fn push(&mut self, jumps: &BlockJumps) {
        for (total, frame) in [(&mut self.across, &jumps.across), (&mut self.within, &jumps.within)] {
            // A saved state of another length is read as one of 80 bins.
            total.resize(BINS, 0);
            add_counts(total, &frame.bins);
        }
    }

    /// The variance of a block's own shift of the edge, px² (0 where the jumps across block
    /// boundaries are not significantly larger than within blocks, or too few).
    pub fn block_variance_px2(&self) -> f64 {
        let n_across = count(&self.across);
        if n_across < MIN_PAIRS || count(&self.within) < MIN_PAIRS {
            return 0.0;
        }
        let (Some(across), Some(within)) = (quantile(&self.across, 0.5), quantile(&self.within, 0.5)) else {
            return 0.0;
        };
        let significant = 0.5 + SIGNIFICANT_SHARE_SES * 0.5 / (n_across as f64).sqrt();
        if share_above(&self.across, within) <= significant {
            return 0.0;
        }
        (0.5 * (across - within) / CHI2_ONE_MEDIAN).max(0.0)
    }

    /// The codec's standard uncertainty of one edge's place, px (0 on frames no block codec
    /// touched).
    pub fn edge_u_px(&self) -> f64 {
        CODEC_TERM_PER_SHIFT * self.block_variance_px2().sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng::Rng;

    /// Down the frame (a vertical edge) and across it.
    const DOWN: PointPx = PointPx { x: 0.0, y: 1.0 };
    const ACROSS: PointPx = PointPx { x: 1.0, y: 0.0 };

    /// Residuals along a vertical edge at `x = 100`, rows `v0..v0 + n`: white noise of
    /// `noise_px` plus a shift of `block_px` (white from block to block) per 8-row block.
    fn edge(rng: &mut Rng, v0: i64, n: i64, noise_px: f64, block_px: f64) -> Vec<(f64, f64, PointPx)> {
        let mut shift = std::collections::HashMap::new();
        (v0..v0 + n)
            .map(|v| {
                let b = *shift.entry(v.div_euclid(8)).or_insert_with(|| block_px * rng.normal());
                ((v - v0) as f64, b + noise_px * rng.normal(), PointPx::new(100.0, v as f64))
            })
            .collect()
    }

    /// Block shifts are sized over 300 frames of two 19-point edges with 0.02 px of white noise:
    /// within 20 % at the noise's size, 10 % at 2.5 times it, 5 % at 10 times it; without them
    /// none is found.
    #[test]
    fn block_shifts_are_sized_and_none_found_without_them() {
        for seed in 1..=5 {
            let mut rng = Rng::new(seed);
            for (block_px, tolerance) in [(0.0, 0.0), (0.02, 0.2), (0.05, 0.1), (0.2, 0.05)] {
                let mut noise = CodecNoise::default();
                for frame in 0..300 {
                    let left = BlockJumps::of(&edge(&mut rng, 200 + frame % 8, 19, 0.02, block_px), DOWN);
                    noise.push(&left.merged(&BlockJumps::of(&edge(&mut rng, 203, 19, 0.02, block_px), DOWN)));
                }
                let got = noise.block_variance_px2().sqrt();
                if block_px == 0.0 {
                    assert_eq!(got, 0.0, "seed {seed}: no block shifts");
                } else {
                    assert!((got / block_px - 1.0).abs() < tolerance, "seed {seed}: {got} vs {block_px}");
                }
            }
        }
    }

    /// On noise alone, over 40 recordings of 300 frames (two 19-point edges a frame, the
    /// frame's rows moving as a bead's wander moves them), no frame gets a term: the running
    /// counts are judged on every frame, so the significance is strict.
    #[test]
    fn noise_alone_gives_no_frame_a_term() {
        let mut with_term = 0;
        for seed in 100..140 {
            let mut rng = Rng::new(seed);
            let mut noise = CodecNoise::default();
            for frame in 0..300 {
                let v0 = 200 + (3.0 * (frame as f64 / 20.0).sin()).round() as i64;
                let left = BlockJumps::of(&edge(&mut rng, v0, 19, 0.02, 0.0), DOWN);
                noise.push(&left.merged(&BlockJumps::of(&edge(&mut rng, v0 + 3, 19, 0.02, 0.0), DOWN)));
                with_term += usize::from(noise.edge_u_px() > 0.0);
            }
        }
        assert_eq!(with_term, 0, "frames with a term");
    }

    /// A smooth residual (a ripple) makes no block shift; pairs far apart are not counted;
    /// the median of the bins is the sample's within a bin's width.
    #[test]
    fn smooth_residuals_and_gaps_do_not_count_and_the_bins_keep_the_median() {
        let ripple: Vec<(f64, f64, PointPx)> =
            (0..400).map(|x| (x as f64, 0.3 * (x as f64 / 3.0).sin(), PointPx::new(x as f64, 50.0))).collect();
        let mut noise = CodecNoise::default();
        noise.push(&BlockJumps::of(&ripple, ACROSS));
        assert_eq!(noise.edge_u_px(), 0.0);
        // A point missed between 2 and 7: that pair is left out, the two within the block count.
        let gapped: Vec<(f64, f64, PointPx)> =
            [0.0, 1.0, 2.0, 7.0].iter().map(|&x| (x, 0.01 * x, PointPx::new(x, 0.0))).collect();
        let jumps = BlockJumps::of(&gapped, ACROSS);
        assert_eq!((jumps.within.count(), jumps.across.count()), (2, 0));
        let mut counts = JumpCounts::default();
        let values: Vec<f64> = (1..=999).map(|k| 1e-4 * k as f64).collect();
        for v in &values {
            counts.add(*v);
        }
        let median = quantile(&counts.bins, 0.5).unwrap();
        assert!((median / 0.05 - 1.0).abs() < BIN_RATIO - 1.0, "{median}");
        assert!((share_above(&counts.bins, 0.05) - 0.5).abs() < 0.02);
        assert_eq!(counts.count(), 999);
    }
}
