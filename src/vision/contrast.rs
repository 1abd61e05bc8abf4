//! Step 9b: how much of each edge the frame really shows. A plume of fumes drifting over the
//! measuring line, or one edge lit much more weakly than the other, leaves an edge line that
//! the rest of the ROI supports but whose place at C0 the frame does not show.
//!
//! An edge's step height at a point `p` of its line is `|I(p + r·n̂) − I(p − r·n̂)|` on the
//! smoothed ROI (`n̂` the line's normal, `r` = [`STEP_REACH_PX`]). Along the line, within the
//! ROI, the median step height is the edge's contrast; the mean over `local_half_length_px`
//! ([`DEFAULT_LOCAL_HALF_LENGTH_PX`]) either side of the measuring line is its contrast at C0.
//!
//! [`pair_visibility`] judges the two edges of one way of measuring a frame (the W1 pair, or
//! a W2 alternative of step 8b), each edge as found (step 8's line, or the cross profile's
//! step laid along θ_c) and as refined (step 9):
//!
//! - **Obscured**: an edge, as found or as refined, whose contrast at C0 is below
//!   `min_local_contrast` of its contrast along the line: something covers the measuring
//!   line (reason `obscured`). The line as found is placed by the whole ROI's votes (or by
//!   the cross profile at C0) where a plume hides the edge; the refined line, fitted near C0
//!   only, can follow the plume's own rim there, and the found line cannot, so both are
//!   judged.
//! - **Faint** (W1 only): the weaker edge's contrast below `faint_edge_ratio` of the stronger
//!   one's: the weaker edge's place is not trusted. The frame keeps the stronger edge
//!   ([`OneEdge`]); the recording pairs it with the filtered width (reason `one_edge`) once
//!   the filter has an output, else the frame is `faint_edge`. A W2 alternative's own edge
//!   (against a warm earlier bead) is weak by nature, so the W2 alternatives are only judged
//!   for cover.

use crate::base::grid::{Plane, PointPx};
use crate::vision::lines::EdgeLine;
use crate::vision::width::intersect;
use crate::vision::Measurement;

/// Distance either side of an edge line at which its step height is taken, px.
pub const STEP_REACH_PX: f64 = 3.0;
/// The default `measure.local_half_length_px`: half the length of line over which the
/// contrast at C0 is averaged, px.
pub const DEFAULT_LOCAL_HALF_LENGTH_PX: f64 = 4.0;
/// Spacing of the step samples along an edge line, px.
const SAMPLE_STEP_PX: f64 = 1.0;
/// The width uncertainty of a [`OneEdge`] reading, px: the filtered width stands in for the
/// faint edge, which may have moved by about this much since the filter's last readings.
pub const ONE_EDGE_WIDTH_U_PX: f64 = 1.0;

/// An edge's contrast, gray levels of the smoothed ROI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeContrast {
    /// Mean step height within the local half-length of the measuring line.
    pub at_c0: f64,
    /// Median step height along the line, within the ROI.
    pub along: f64,
}

impl EdgeContrast {
    /// The contrast at C0 as a share of the contrast along the line (1 where the line has
    /// none to compare with).
    pub fn local_share(&self) -> f64 {
        if self.along > 0.0 {
            self.at_c0 / self.along
        } else {
            1.0
        }
    }
}

/// The contrast of `line` (ROI px) in `smoothed`, at its crossing with the measuring line
/// through `c0` along `n` (unit), averaged over `local_half_length_px` either side of it, and
/// along the line; `None` when the line misses the measuring line or no sample lies inside
/// the ROI.
pub fn edge_contrast(
    smoothed: &Plane,
    line: &EdgeLine,
    c0: PointPx,
    n: PointPx,
    local_half_length_px: f64,
) -> Option<EdgeContrast> {
    let t = intersect(line, c0, n)?;
    let at = PointPx::new(c0.x + t * n.x, c0.y + t * n.y);
    let (dir, normal) = (line.direction(), line.normal());
    let step = |s: f64| {
        let p = PointPx::new(at.x + s * dir.x, at.y + s * dir.y);
        let a = smoothed.bilinear(p.x + STEP_REACH_PX * normal.x, p.y + STEP_REACH_PX * normal.y)?;
        let b = smoothed.bilinear(p.x - STEP_REACH_PX * normal.x, p.y - STEP_REACH_PX * normal.y)?;
        Some((a - b).abs())
    };
    // The samples whose step can lie inside the ROI: the line clipped to the ROI grown by the
    // reach (the step's own lookups still refuse points outside).
    let reach = (smoothed.width as f64).hypot(smoothed.height as f64);
    let count = (reach / SAMPLE_STEP_PX) as i64;
    let (s_lo, s_hi) = inside_range(at, dir, smoothed.width, smoothed.height, STEP_REACH_PX + 1.0);
    let k_lo = ((s_lo / SAMPLE_STEP_PX).ceil() as i64).max(-count);
    let k_hi = ((s_hi / SAMPLE_STEP_PX).floor() as i64).min(count);
    let mut along: Vec<f64> = (k_lo..=k_hi).filter_map(|k| step(k as f64 * SAMPLE_STEP_PX)).collect();
    let local_count = (local_half_length_px.max(0.0) / SAMPLE_STEP_PX) as i64;
    let (mut local_sum, mut local_n) = (0.0, 0usize);
    for v in (-local_count..=local_count).filter_map(|k| step(k as f64 * SAMPLE_STEP_PX)) {
        local_sum += v;
        local_n += 1;
    }
    if along.is_empty() || local_n == 0 {
        return None;
    }
    Some(EdgeContrast { at_c0: local_sum / local_n as f64, along: median(&mut along) })
}

/// The range of `s` for which `at + s·dir` lies within `margin` px of a `width × height`
/// plane; empty (`lo > hi`) when the line misses it.
fn inside_range(at: PointPx, dir: PointPx, width: usize, height: usize, margin: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for (a, d, size) in [(at.x, dir.x, width), (at.y, dir.y, height)] {
        let (min, max) = (-margin, size as f64 - 1.0 + margin);
        if d.abs() < 1e-12 {
            if a < min || a > max {
                return (1.0, 0.0);
            }
            continue;
        }
        let (s1, s2) = ((min - a) / d, (max - a) / d);
        lo = lo.max(s1.min(s2));
        hi = hi.min(s1.max(s2));
    }
    (lo, hi)
}

/// The median of `values` (reordered), as [`crate::base::stats::quantile`]`(sorted, 0.5)` gives it: the middle
/// value, or the mean of the two middle ones.
fn median(values: &mut [f64]) -> f64 {
    let len = values.len();
    if len == 0 {
        return f64::NAN;
    }
    let (lower, mid, _) = values.select_nth_unstable_by(len / 2, f64::total_cmp);
    let mid = *mid;
    if len % 2 == 1 {
        return mid;
    }
    let below = lower.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    below * 0.5 + mid * 0.5
}

/// The `[measure]` keys of step 9b.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VisibilityParams {
    /// An edge with less contrast at C0 than this share of its contrast along its line is
    /// covered there, 0 to 1 (0: never; `measure.min_local_contrast`).
    pub min_local_contrast: f64,
    /// The weaker edge of a W1 pair with less contrast along its line than this share of the
    /// stronger one's is faint, 0 to 1 (0: never; `measure.faint_edge_ratio`).
    pub faint_edge_ratio: f64,
    /// Half the length of line over which the contrast at C0 is averaged, px
    /// (`measure.local_half_length_px`).
    pub local_half_length_px: f64,
}

/// One edge of a pair as step 9b sees it, ROI px.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeEvidence {
    /// The line as found: step 8's Hough line, or the cross profile's step along θ_c.
    pub found: EdgeLine,
    /// The line after step 9 (the found line where refinement failed).
    pub refined: EdgeLine,
}

/// Which way of measuring a frame a pair belongs to: the faint-edge test is for W1 only.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairKind {
    /// Both edges are the nearest supported lines (W1).
    W1,
    /// One edge is the cross profile's step towards an earlier bead (W2, step 8b).
    W2,
}

/// What step 9b found of a pair's two edges.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Visibility {
    /// Both edges show at C0.
    Clear,
    /// An edge has lost its contrast at C0.
    Obscured,
    /// One edge is faint; the stronger is the `−n` edge (P1) when `strong_is_p1`.
    Faint {
        /// Whether the stronger edge is the `−n` one.
        strong_is_p1: bool,
    },
}

/// The contrasts of one frame's edge lines, each computed once: W1 and the W2 alternatives
/// share edges, and each line's contrast costs a scan along the whole ROI.
pub struct ContrastMemo<'a> {
    smoothed: &'a Plane,
    c0: PointPx,
    n: PointPx,
    local_half_length_px: f64,
    known: Vec<(EdgeLine, Option<EdgeContrast>)>,
}

impl<'a> ContrastMemo<'a> {
    /// The lines of `smoothed` (ROI px) against the measuring line through `c0` along `n`
    /// (unit), their contrast at C0 averaged over `local_half_length_px` either side of it.
    pub fn new(smoothed: &'a Plane, c0: PointPx, n: PointPx, local_half_length_px: f64) -> Self {
        ContrastMemo { smoothed, c0, n, local_half_length_px, known: Vec::new() }
    }

    /// [`edge_contrast`] of `line`.
    pub fn contrast(&mut self, line: &EdgeLine) -> Option<EdgeContrast> {
        if let Some((_, c)) = self.known.iter().find(|(l, _)| l == line) {
            return *c;
        }
        let c = edge_contrast(self.smoothed, line, self.c0, self.n, self.local_half_length_px);
        self.known.push((*line, c));
        c
    }

    /// Whether `line` has less contrast at C0 than `min_share` of its contrast along the line
    /// (never when `min_share` is 0).
    pub fn covered(&mut self, line: &EdgeLine, min_share: f64) -> bool {
        min_share > 0.0 && self.contrast(line).is_some_and(|c| c.local_share() < min_share)
    }

    /// Whether `edge` is covered at C0: its line as found or its refined line has less
    /// contrast there than `min_share` of its own contrast along the line.
    pub fn edge_covered(&mut self, edge: &EdgeEvidence, min_share: f64) -> bool {
        self.covered(&edge.found, min_share) || self.covered(&edge.refined, min_share)
    }
}

/// Step 9b on one pair: `edges[0]` on the `−n` side of the measuring line (P1), `edges[1]` on
/// the `+n` side, their contrasts from `memo`.
///
/// ```
/// use beadscope::base::grid::{Plane, PointPx};
/// use beadscope::vision::contrast::{pair_visibility, ContrastMemo, EdgeEvidence, PairKind, Visibility, VisibilityParams};
/// use beadscope::vision::lines::EdgeLine;
/// // A band 100 on 20 between x = 10 and 30; its right half covered by 60 on rows 13 to 27.
/// let data = (0..40 * 40)
///     .map(|i| {
///         let (x, y) = (i % 40, i / 40);
///         if x >= 20 && (13..28).contains(&y) { 60.0 } else if (10..30).contains(&x) { 100.0 } else { 20.0 }
///     })
///     .collect();
/// let plane = Plane::from_vec(40, 40, data).unwrap();
/// let edge = |x: f64| {
///     let line = EdgeLine { rho_px: x, theta_rad: 0.0, votes: 0 };
///     EdgeEvidence { found: line, refined: line }
/// };
/// let n = PointPx::new(1.0, 0.0);
/// let p = VisibilityParams { min_local_contrast: 0.4, faint_edge_ratio: 0.0, local_half_length_px: 4.0 };
/// let mut covered = ContrastMemo::new(&plane, PointPx::new(20.0, 20.0), n, 4.0);
/// let v = pair_visibility(&mut covered, [edge(9.5), edge(29.5)], PairKind::W1, &p);
/// assert_eq!(v, Visibility::Obscured);
/// let mut clear = ContrastMemo::new(&plane, PointPx::new(20.0, 5.0), n, 4.0);
/// assert_eq!(pair_visibility(&mut clear, [edge(9.5), edge(29.5)], PairKind::W1, &p), Visibility::Clear);
/// ```
pub fn pair_visibility(
    memo: &mut ContrastMemo<'_>,
    edges: [EdgeEvidence; 2],
    kind: PairKind,
    params: &VisibilityParams,
) -> Visibility {
    let min = params.min_local_contrast;
    let faint = if kind == PairKind::W1 { params.faint_edge_ratio } else { 0.0 };
    // 1. Cover: each edge, as found and as refined, keeps its contrast at C0.
    if edges.iter().any(|e| memo.edge_covered(e, min)) {
        return Visibility::Obscured;
    }
    if faint <= 0.0 {
        return Visibility::Clear;
    }
    // 2. Faint: the weaker refined edge's contrast along its line against the stronger's.
    match (memo.contrast(&edges[0].refined), memo.contrast(&edges[1].refined)) {
        (Some(c1), Some(c2)) if c1.along.min(c2.along) < faint * c1.along.max(c2.along) => {
            Visibility::Faint { strong_is_p1: c1.along >= c2.along }
        }
        _ => Visibility::Clear,
    }
}

/// The stronger edge of a frame whose other edge is faint: where it crosses the measuring
/// line and which way the bead lies from it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneEdge {
    /// The strong edge on the measuring line, frame px.
    pub point: PointPx,
    /// Unit vector from the strong edge across the bead, frame px.
    pub inward: PointPx,
    /// Whether the strong edge is on the `−n` side (P1).
    pub is_p1: bool,
    /// Whether the strong edge was refined to sub-pixel.
    pub refined: bool,
    /// Standard uncertainty of the strong edge's place, px.
    pub u_px: f64,
}

impl OneEdge {
    /// The reading of a bead `width_mm` wide (the filtered width) at `mm_per_px`, laid from
    /// the strong edge across the bead; its width uncertainty is the strong edge's and
    /// [`ONE_EDGE_WIDTH_U_PX`] combined.
    pub fn with_width(&self, width_mm: f64, mm_per_px: f64) -> Measurement {
        let width_px = width_mm / mm_per_px;
        let other = PointPx::new(self.point.x + width_px * self.inward.x, self.point.y + width_px * self.inward.y);
        let center = PointPx::new(0.5 * (self.point.x + other.x), 0.5 * (self.point.y + other.y));
        let (p1, p2) = if self.is_p1 { (self.point, other) } else { (other, self.point) };
        Measurement {
            width_px,
            width_mm,
            p1,
            p2,
            center,
            refined: self.refined,
            width_u_px: self.u_px.hypot(ONE_EDGE_WIDTH_U_PX),
            bend_u_px: 0.0,
            edge_u_px: if self.is_p1 { [self.u_px, ONE_EDGE_WIDTH_U_PX] } else { [ONE_EDGE_WIDTH_U_PX, self.u_px] },
            weak_boundary_share: None,
            block_jumps: crate::vision::codec::BlockJumps::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::stats::quantile;

    /// A vertical band from x = 20 to 40 of level 100 on 20, its left edge at `left` contrast
    /// share, covered at rows 25 to 35 by a gray of 60 where `covered`.
    fn plane(left: f64, covered: bool) -> Plane {
        let (w, h) = (60, 60);
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let mut v = if (20..40).contains(&x) { 100.0 } else { 20.0 };
                if x < 30 && (20..40).contains(&x) {
                    v = 20.0 + 80.0 * left;
                }
                if covered && (25..36).contains(&y) {
                    v = 60.0;
                }
                v as f32
            })
            .collect();
        Plane::from_vec(w, h, data).unwrap()
    }

    fn line_at(x: f64) -> EdgeLine {
        EdgeLine { rho_px: x, theta_rad: 0.0, votes: 0 }
    }

    #[test]
    fn a_covered_measuring_line_loses_its_local_contrast() {
        let (c0, n) = (PointPx::new(30.0, 30.0), PointPx::new(1.0, 0.0));
        let clear = edge_contrast(&plane(1.0, false), &line_at(39.5), c0, n, 4.0).unwrap();
        assert!((clear.along - 80.0).abs() < 1.0 && (clear.local_share() - 1.0).abs() < 0.02, "{clear:?}");
        let covered = edge_contrast(&plane(1.0, true), &line_at(39.5), c0, n, 4.0).unwrap();
        assert!((covered.along - 80.0).abs() < 1.0 && covered.local_share() < 0.05, "{covered:?}");
        // A faint edge is faint all along: its local share stays 1.
        let faint = edge_contrast(&plane(0.2, false), &line_at(19.5), c0, n, 4.0).unwrap();
        assert!((faint.along - 16.0).abs() < 1.0 && (faint.local_share() - 1.0).abs() < 0.05, "{faint:?}");
        // A line parallel to the measuring line never crosses it.
        let across = EdgeLine { rho_px: 30.0, theta_rad: std::f64::consts::FRAC_PI_2, votes: 0 };
        assert_eq!(edge_contrast(&plane(1.0, false), &across, c0, n, 4.0), None);
    }

    fn evidence(found: f64, refined: f64) -> EdgeEvidence {
        EdgeEvidence { found: line_at(found), refined: line_at(refined) }
    }

    const PARAMS: VisibilityParams =
        VisibilityParams { min_local_contrast: 0.4, faint_edge_ratio: 0.0, local_half_length_px: 4.0 };

    #[test]
    fn a_pair_is_obscured_when_an_edge_as_found_or_as_refined_is_covered() {
        let (c0, n) = (PointPx::new(30.0, 30.0), PointPx::new(1.0, 0.0));
        let clear = plane(1.0, false);
        let mut memo = ContrastMemo::new(&clear, c0, n, 4.0);
        let pair = [evidence(19.5, 19.5), evidence(39.5, 39.5)];
        assert_eq!(pair_visibility(&mut memo, pair, PairKind::W2, &PARAMS), Visibility::Clear);
        // A plume over C0. The right edge's refined line moved to 30.5, where the band has no
        // step anywhere (its own share is 1): the line as found still shows the cover.
        let covered = plane(1.0, true);
        let mut memo = ContrastMemo::new(&covered, c0, n, 4.0);
        let refined_away = [evidence(19.5, 19.5), evidence(39.5, 30.5)];
        assert!(!memo.covered(&line_at(30.5), PARAMS.min_local_contrast));
        assert_eq!(pair_visibility(&mut memo, refined_away, PairKind::W2, &PARAMS), Visibility::Obscured);
        // And the other way round: found away from the edge, refined onto the covered edge.
        let found_away = [evidence(19.5, 19.5), evidence(30.5, 39.5)];
        assert_eq!(pair_visibility(&mut memo, found_away, PairKind::W1, &PARAMS), Visibility::Obscured);
        // With the check off nothing is obscured.
        let off = VisibilityParams { min_local_contrast: 0.0, ..PARAMS };
        assert_eq!(pair_visibility(&mut memo, refined_away, PairKind::W2, &off), Visibility::Clear);
    }

    #[test]
    fn only_w1_pairs_are_tested_for_a_faint_edge() {
        // The left edge at 0.2 of the right one's contrast.
        let p = plane(0.2, false);
        let (c0, n) = (PointPx::new(30.0, 10.0), PointPx::new(1.0, 0.0));
        let mut memo = ContrastMemo::new(&p, c0, n, 4.0);
        let pair = [evidence(19.5, 19.5), evidence(39.5, 39.5)];
        let faint = VisibilityParams { faint_edge_ratio: 0.5, ..PARAMS };
        assert_eq!(pair_visibility(&mut memo, pair, PairKind::W1, &faint), Visibility::Faint { strong_is_p1: false });
        assert_eq!(pair_visibility(&mut memo, pair, PairKind::W2, &faint), Visibility::Clear);
        assert_eq!(pair_visibility(&mut memo, pair, PairKind::W1, &PARAMS), Visibility::Clear);
        // The memo gives what a fresh computation gives.
        assert_eq!(memo.contrast(&line_at(19.5)), edge_contrast(&p, &line_at(19.5), c0, n, 4.0));
    }

    #[test]
    fn the_median_is_the_sorted_quantile() {
        for len in 1..40usize {
            let values: Vec<f64> = (0..len).map(|i| ((i * 37 + 11) % 23) as f64 * 0.7 - 3.0).collect();
            let mut sorted = values.clone();
            sorted.sort_by(f64::total_cmp);
            let mut scratch = values.clone();
            assert_eq!(median(&mut scratch), quantile(&sorted, 0.5), "{len}");
        }
    }

    #[test]
    fn the_clipped_scan_sees_what_the_whole_scan_sees() {
        // Lines at several angles through a plane; the clipped range keeps every sample whose
        // step lies inside.
        let p = plane(1.0, false);
        for (x, theta) in [(39.5, 0.0), (20.0, 0.3), (10.0, -0.8), (59.0, 0.05), (30.0, 1.5)] {
            let line = EdgeLine { rho_px: x, theta_rad: theta, votes: 0 };
            let at = PointPx::new(x * theta.cos(), x * theta.sin());
            let (lo, hi) = inside_range(at, line.direction(), p.width, p.height, STEP_REACH_PX + 1.0);
            for k in -200..=200 {
                let s = k as f64;
                let q = PointPx::new(at.x + s * line.direction().x, at.y + s * line.direction().y);
                let n = line.normal();
                let inside = p.bilinear(q.x + STEP_REACH_PX * n.x, q.y + STEP_REACH_PX * n.y).is_some()
                    && p.bilinear(q.x - STEP_REACH_PX * n.x, q.y - STEP_REACH_PX * n.y).is_some();
                assert!(!inside || (lo..=hi).contains(&s), "line {x} {theta}: sample {s} outside [{lo}, {hi}]");
            }
        }
    }

    #[test]
    fn one_edge_lays_the_filtered_width_across_the_bead() {
        let edge = OneEdge {
            point: PointPx::new(100.0, 50.0),
            inward: PointPx::new(-1.0, 0.0),
            is_p1: false,
            refined: true,
            u_px: 0.1,
        };
        let m = edge.with_width(2.0, 0.1);
        assert!((m.width_px - 20.0).abs() < 1e-12 && m.width_mm == 2.0);
        assert_eq!((m.p1, m.p2), (PointPx::new(80.0, 50.0), PointPx::new(100.0, 50.0)));
        assert_eq!(m.center, PointPx::new(90.0, 50.0));
        assert!(m.width_u_px > ONE_EDGE_WIDTH_U_PX);
    }
}
