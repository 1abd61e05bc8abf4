//! Step 8 of Figure 5.2: bead width and centerline (Figure 5.4).
//!
//! The measuring line passes through C0 orthogonal to the travel direction,
//! `m(t) = C0 + t·n`, `n = (cos θ_c, sin θ_c)`. It meets an edge line `(ρ, θ)` at
//! `t = (ρ − C0·n_θ) / (n·n_θ)`. P1 is the nearest edge with `t < 0`, P2 the nearest with
//! `t > 0`; `w = |P1P2|` and `C = (P1 + P2) / 2`.
//!
//! A Hough line is infinite, but a bead edge is not straight for ever: where the width steps
//! or the centerline wanders, a line voted for by one stretch of the edge crosses the
//! measuring line where there is no edge. So a line only counts as an edge on the measuring
//! line if the edge map supports it there: edge pixels within 2 px of it on at least
//! `min_support` of the samples within `support_half_length_px` of the crossing, and the
//! crossing itself lies on the map (a line that meets the measuring line beyond the ROI's
//! border was not seen where it would be measured).

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::{Mask, PointPx};
use crate::vision::lines::EdgeLine;

/// The `[width]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WidthParams {
    /// Narrowest plausible bead, px; narrower pairs are rejected as `implausible_width`.
    pub min_width_px: f64,
    /// Widest plausible bead, px; 0 means the ROI diagonal.
    pub max_width_px: f64,
    /// Edge support is checked this far along the line on each side of the crossing, px.
    pub support_half_length_px: f64,
    /// Share of samples near the crossing that must have an edge pixel near the line, 0 to 1.
    pub min_support: f64,
}

impl WidthParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let ok = self.min_width_px >= 0.0 && self.max_width_px >= 0.0;
        check::require(ok, "min_width_px", self.min_width_px, "widths must be 0 or positive")?;
        Ok(())
    }
}

impl Default for WidthParams {
    fn default() -> Self {
        WidthParams { min_width_px: 3.0, max_width_px: 0.0, support_half_length_px: 15.0, min_support: 0.5 }
    }
}

/// The two edges found on the measuring line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgePair {
    /// Edge on the −n side of C0.
    pub line1: EdgeLine,
    /// Edge on the +n side of C0.
    pub line2: EdgeLine,
}

/// One width sample, ROI pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WidthSample {
    /// Intersection with the −n edge.
    pub p1: PointPx,
    /// Intersection with the +n edge.
    pub p2: PointPx,
    /// `|P1P2|`, px.
    pub width_px: f64,
    /// Midpoint of P1 and P2.
    pub center: PointPx,
}

/// Why no width came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WidthFailure {
    /// No edge on at least one side of C0.
    NoEdgePair,
    /// The pair is narrower or wider than the plausible range.
    ImplausibleWidth,
}

/// Where the measuring line through `c0` along `n` meets `line`, as `t`; `None` if parallel.
pub fn intersect(line: &EdgeLine, c0: PointPx, n: PointPx) -> Option<f64> {
    let nt = line.normal();
    let denom = n.x * nt.x + n.y * nt.y;
    if denom.abs() < 1e-6 {
        return None;
    }
    Some((line.rho_px - (c0.x * nt.x + c0.y * nt.y)) / denom)
}

/// Whether `p` lies on a `size_px` (width, height) pixel grid: within its pixels' outer
/// sides, pixel centres at integer coordinates.
fn on_extent(p: PointPx, size_px: [f64; 2]) -> bool {
    (-0.5..=size_px[0] - 0.5).contains(&p.x) && (-0.5..=size_px[1] - 0.5).contains(&p.y)
}

/// Share of the samples within `half_length_px` of `at` along `line` that have an edge pixel
/// within 2 px of the line; 0 when `at` lies off the map (beyond its pixels' outer sides).
pub fn edge_support(edges: &Mask, line: &EdgeLine, at: PointPx, half_length_px: f64) -> f64 {
    if !on_extent(at, [edges.width as f64, edges.height as f64]) {
        return 0.0;
    }
    let along = line.direction();
    let normal = line.normal();
    let k_max = half_length_px.max(0.0).round() as i64;
    let (mut samples, mut hits) = (0usize, 0usize);
    for k in -k_max..=k_max {
        let q = PointPx::new(at.x + k as f64 * along.x, at.y + k as f64 * along.y);
        if q.x < 0.0 || q.y < 0.0 || q.x > (edges.width - 1) as f64 || q.y > (edges.height - 1) as f64 {
            continue;
        }
        samples += 1;
        let hit = (-2..=2).any(|o| {
            let x = (q.x + o as f64 * normal.x).round();
            let y = (q.y + o as f64 * normal.y).round();
            x >= 0.0
                && y >= 0.0
                && (x as usize) < edges.width
                && (y as usize) < edges.height
                && edges.at(x as usize, y as usize) != 0
        });
        hits += usize::from(hit);
    }
    if samples == 0 {
        0.0
    } else {
        hits as f64 / samples as f64
    }
}

/// Picks the nearest supported edge on each side of `c0` along the measuring direction
/// (Figure 5.4).
///
/// # Errors
/// [`WidthFailure::NoEdgePair`] without a supported edge on both sides.
pub fn nearest_edge_pair(
    lines: &[EdgeLine],
    edges: &Mask,
    c0: PointPx,
    theta_c_rad: f64,
    params: &WidthParams,
) -> Result<EdgePair, WidthFailure> {
    match nearest_edges(lines, edges, c0, theta_c_rad, params) {
        (Some(line1), Some(line2)) => Ok(EdgePair { line1, line2 }),
        _ => Err(WidthFailure::NoEdgePair),
    }
}

/// The nearest supported edge on the `−n` side of `c0` and on the `+n` side, each if any.
pub fn nearest_edges(
    lines: &[EdgeLine],
    edges: &Mask,
    c0: PointPx,
    theta_c_rad: f64,
    params: &WidthParams,
) -> (Option<EdgeLine>, Option<EdgeLine>) {
    let n = PointPx::new(theta_c_rad.cos(), theta_c_rad.sin());
    let mut neg: Option<(f64, EdgeLine)> = None;
    let mut pos: Option<(f64, EdgeLine)> = None;
    for line in lines {
        let Some(t) = intersect(line, c0, n) else {
            continue;
        };
        let crossing = PointPx::new(c0.x + t * n.x, c0.y + t * n.y);
        if edge_support(edges, line, crossing, params.support_half_length_px) < params.min_support {
            continue;
        }
        if t < 0.0 && neg.is_none_or(|(tn, _)| t > tn) {
            neg = Some((t, *line));
        } else if t > 0.0 && pos.is_none_or(|(tp, _)| t < tp) {
            pos = Some((t, *line));
        }
    }
    (neg.map(|x| x.1), pos.map(|x| x.1))
}

/// Width and centerline where the measuring line through `c0` crosses `pair` (Figure 5.4),
/// in a ROI of `roi_size_px` (width, height).
///
/// # Errors
/// [`WidthFailure::NoEdgePair`] if an edge is parallel to the measuring line or crosses it
/// beyond the ROI (a refined edge can turn away from where its line was seen),
/// [`WidthFailure::ImplausibleWidth`] outside `[min_width_px, max_width_px]` (the ROI's
/// diagonal when `max_width_px` is 0).
pub fn measure_width(
    pair: &EdgePair,
    c0: PointPx,
    theta_c_rad: f64,
    roi_size_px: [f64; 2],
    params: &WidthParams,
) -> Result<WidthSample, WidthFailure> {
    let n = PointPx::new(theta_c_rad.cos(), theta_c_rad.sin());
    let t1 = intersect(&pair.line1, c0, n).ok_or(WidthFailure::NoEdgePair)?;
    let t2 = intersect(&pair.line2, c0, n).ok_or(WidthFailure::NoEdgePair)?;
    let p1 = PointPx::new(c0.x + t1 * n.x, c0.y + t1 * n.y);
    let p2 = PointPx::new(c0.x + t2 * n.x, c0.y + t2 * n.y);
    if !(on_extent(p1, roi_size_px) && on_extent(p2, roi_size_px)) {
        return Err(WidthFailure::NoEdgePair);
    }
    let width_px = p1.distance(p2);
    let max = if params.max_width_px > 0.0 { params.max_width_px } else { roi_size_px[0].hypot(roi_size_px[1]) };
    if width_px < params.min_width_px || width_px > max {
        return Err(WidthFailure::ImplausibleWidth);
    }
    Ok(WidthSample { p1, p2, width_px, center: PointPx::new((p1.x + p2.x) / 2.0, (p1.y + p2.y) / 2.0) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn width_of_two_tilted_parallel_lines() {
        // Travel at 100° (10° off +v): edge normal −10°. Two edges 30 px apart.
        let theta_c = (-10f64).to_radians();
        let c0 = PointPx::new(50.0, 40.0);
        let nt = PointPx::new(theta_c.cos(), theta_c.sin());
        let rho0 = c0.x * nt.x + c0.y * nt.y;
        let lines = [
            EdgeLine { rho_px: rho0 - 12.0, theta_rad: theta_c, votes: 10 },
            EdgeLine { rho_px: rho0 + 18.0, theta_rad: theta_c, votes: 10 },
            EdgeLine { rho_px: rho0 + 40.0, theta_rad: theta_c, votes: 10 },
        ];
        // An edge map with every line drawn in full.
        let mut edges = Mask::new(100, 80);
        for y in 0..80 {
            for x in 0..100 {
                let p = PointPx::new(x as f64, y as f64);
                if lines.iter().any(|l| l.signed_distance(p).abs() < 0.5) {
                    edges.data[y * 100 + x] = 255;
                }
            }
        }
        let pair = nearest_edge_pair(&lines, &edges, c0, theta_c, &WidthParams::default()).unwrap();
        let s = measure_width(&pair, c0, theta_c, [100.0, 80.0], &WidthParams::default()).unwrap();
        assert!((s.width_px - 30.0).abs() < 1e-9);
        let off = (s.center.x - c0.x) * nt.x + (s.center.y - c0.y) * nt.y;
        assert!((off - 3.0).abs() < 1e-9);
    }

    #[test]
    fn one_sided_edges_are_no_pair() {
        let lines = [
            EdgeLine { rho_px: 60.0, theta_rad: 0.0, votes: 10 },
            EdgeLine { rho_px: 40.0, theta_rad: 0.0, votes: 10 },
        ];
        let mut edges = Mask::new(100, 80);
        for y in 0..80 {
            edges.data[y * 100 + 60] = 255;
            // The x = 40 edge only exists in the top rows, far from the measuring line.
            if y < 10 {
                edges.data[y * 100 + 40] = 255;
            }
        }
        let c0 = PointPx::new(50.0, 40.0);
        assert_eq!(nearest_edge_pair(&lines, &edges, c0, 0.0, &WidthParams::default()), Err(WidthFailure::NoEdgePair));
        assert!(edge_support(&edges, &lines[0], PointPx::new(60.0, 40.0), 15.0) > 0.99);
        assert_eq!(edge_support(&edges, &lines[1], PointPx::new(40.0, 40.0), 15.0), 0.0);
    }

    #[test]
    fn a_line_crossing_beyond_the_map_is_not_supported_there() {
        // A full-height edge at x = 60: supported where the measuring line meets it on the map,
        // not where it meets it above the map's top (its samples below would still hit).
        let line = EdgeLine { rho_px: 60.0, theta_rad: 0.0, votes: 10 };
        let mut edges = Mask::new(100, 20);
        for y in 0..20 {
            edges.data[y * 100 + 60] = 255;
        }
        assert!(edge_support(&edges, &line, PointPx::new(60.0, -0.4), 15.0) > 0.99);
        assert_eq!(edge_support(&edges, &line, PointPx::new(60.0, -1.3), 15.0), 0.0);
        assert_eq!(edge_support(&edges, &line, PointPx::new(60.0, 19.8), 15.0), 0.0);
    }

    #[test]
    fn a_pair_crossing_the_measuring_line_beyond_the_roi_is_no_pair() {
        // Two vertical edges 30 px apart, the measuring line tilted 30°: through (50, 5) it
        // meets the x = 65 edge 3.7 px above a 20 px ROI's top row, through (50, 10) on it.
        let pair = EdgePair {
            line1: EdgeLine { rho_px: 35.0, theta_rad: 0.0, votes: 10 },
            line2: EdgeLine { rho_px: 65.0, theta_rad: 0.0, votes: 10 },
        };
        let (theta_c, params) = (-30f64.to_radians(), WidthParams::default());
        let above = measure_width(&pair, PointPx::new(50.0, 5.0), theta_c, [100.0, 20.0], &params);
        assert_eq!(above, Err(WidthFailure::NoEdgePair));
        let s = measure_width(&pair, PointPx::new(50.0, 10.0), theta_c, [100.0, 20.0], &params).unwrap();
        assert!((s.width_px - 30.0 / 30f64.to_radians().cos()).abs() < 1e-9);
    }
}
