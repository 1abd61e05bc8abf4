//! Step 9b: how much of each edge the frame really shows. A plume of fumes drifting over the
//! measuring line, or one edge lit much more weakly than the other, leaves an edge line that
//! the rest of the ROI supports but whose place at C0 the frame does not show.
//!
//! An edge's step height at a point `p` of its line is `|I(p + r·n̂) − I(p − r·n̂)|` on the
//! smoothed ROI (`n̂` the line's normal, `r` = [`STEP_REACH_PX`]). Along the line, within the
//! ROI, the median step height is the edge's contrast; the mean over
//! [`LOCAL_HALF_LENGTH_PX`] either side of the measuring line is its contrast at C0.
//!
//! - **Obscured**: an edge whose contrast at C0 is below `min_local_contrast` of its contrast
//!   along the line: something covers the measuring line (reason `obscured`).
//! - **Faint**: the weaker edge's contrast below `faint_edge_ratio` of the stronger one's: the
//!   weaker edge's place is not trusted. The frame keeps the stronger edge ([`OneEdge`]);
//!   the recording pairs it with the filtered width (reason `one_edge`) once the filter has
//!   an output, else the frame is `faint_edge`.

use crate::base::grid::{Plane, PointPx};
use crate::base::stats::quantile;
use crate::vision::lines::EdgeLine;
use crate::vision::width::intersect;
use crate::vision::Measurement;

/// Distance either side of an edge line at which its step height is taken, px.
pub const STEP_REACH_PX: f64 = 3.0;
/// Half the length of line over which the contrast at C0 is averaged, px.
pub const LOCAL_HALF_LENGTH_PX: f64 = 4.0;
/// Spacing of the step samples along an edge line, px.
const SAMPLE_STEP_PX: f64 = 1.0;
/// The width uncertainty of a [`OneEdge`] reading, px: the filtered width stands in for the
/// faint edge, which may have moved by about this much since the filter's last readings.
pub const ONE_EDGE_WIDTH_U_PX: f64 = 1.0;

/// An edge's contrast, gray levels of the smoothed ROI.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeContrast {
    /// Mean step height within [`LOCAL_HALF_LENGTH_PX`] of the measuring line.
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
/// through `c0` along `n` (unit) and along the line; `None` when the line misses the
/// measuring line or no sample lies inside the ROI.
pub fn edge_contrast(smoothed: &Plane, line: &EdgeLine, c0: PointPx, n: PointPx) -> Option<EdgeContrast> {
    let t = intersect(line, c0, n)?;
    let at = PointPx::new(c0.x + t * n.x, c0.y + t * n.y);
    let (dir, normal) = (line.direction(), line.normal());
    let step = |s: f64| {
        let p = PointPx::new(at.x + s * dir.x, at.y + s * dir.y);
        let a = smoothed.bilinear(p.x + STEP_REACH_PX * normal.x, p.y + STEP_REACH_PX * normal.y)?;
        let b = smoothed.bilinear(p.x - STEP_REACH_PX * normal.x, p.y - STEP_REACH_PX * normal.y)?;
        Some((a - b).abs())
    };
    let reach = (smoothed.width as f64).hypot(smoothed.height as f64);
    let count = (reach / SAMPLE_STEP_PX) as i64;
    let mut along: Vec<f64> = (-count..=count).filter_map(|k| step(k as f64 * SAMPLE_STEP_PX)).collect();
    let local_count = (LOCAL_HALF_LENGTH_PX / SAMPLE_STEP_PX) as i64;
    let local: Vec<f64> = (-local_count..=local_count).filter_map(|k| step(k as f64 * SAMPLE_STEP_PX)).collect();
    if along.is_empty() || local.is_empty() {
        return None;
    }
    along.sort_by(f64::total_cmp);
    let at_c0 = local.iter().sum::<f64>() / local.len() as f64;
    Some(EdgeContrast { at_c0, along: quantile(&along, 0.5) })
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
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let clear = edge_contrast(&plane(1.0, false), &line_at(39.5), c0, n).unwrap();
        assert!((clear.along - 80.0).abs() < 1.0 && (clear.local_share() - 1.0).abs() < 0.02, "{clear:?}");
        let covered = edge_contrast(&plane(1.0, true), &line_at(39.5), c0, n).unwrap();
        assert!((covered.along - 80.0).abs() < 1.0 && covered.local_share() < 0.05, "{covered:?}");
        // A faint edge is faint all along: its local share stays 1.
        let faint = edge_contrast(&plane(0.2, false), &line_at(19.5), c0, n).unwrap();
        assert!((faint.along - 16.0).abs() < 1.0 && (faint.local_share() - 1.0).abs() < 0.05, "{faint:?}");
        // A line parallel to the measuring line never crosses it.
        let across = EdgeLine { rho_px: 30.0, theta_rad: std::f64::consts::FRAC_PI_2, votes: 0 };
        assert_eq!(edge_contrast(&plane(1.0, false), &across, c0, n), None);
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
