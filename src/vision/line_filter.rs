//! Step 7 of Figure 5.2: line filtering (Figure 5.3).
//!
//! 1. Reject every line whose direction deviates from the travel direction by more than
//!    `angle_tolerance_deg` (bead edges run parallel to the end-effector velocity).
//! 2. Merge the remaining lines whose `(ρ, θ)` differ by less than `merge_rho_px` and
//!    `merge_theta_deg` into their mean: several Hough peaks on one bead edge become one line.
//!    Lines are taken strongest first; each joins the first group whose strongest line is
//!    close enough, or starts a new group.

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::vision::lines::{line_angle_difference_rad, EdgeLine};

/// The `[lines]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LineFilterParams {
    /// Largest accepted angle between a line and the travel direction, degrees.
    pub angle_tolerance_deg: f64,
    /// Lines closer than this in ρ are one edge, px.
    pub merge_rho_px: f64,
    /// Lines closer than this in θ are one edge, degrees.
    pub merge_theta_deg: f64,
}

impl LineFilterParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let a = self.angle_tolerance_deg;
        check::require(a > 0.0 && a <= 90.0, "angle_tolerance_deg", a, "must be in (0, 90]")?;
        let ok = self.merge_rho_px >= 0.0 && self.merge_theta_deg >= 0.0;
        check::require(ok, "merge_rho_px", self.merge_rho_px, "merge thresholds must be 0 or positive")?;
        Ok(())
    }
}

impl Default for LineFilterParams {
    fn default() -> Self {
        LineFilterParams { angle_tolerance_deg: 10.0, merge_rho_px: 4.0, merge_theta_deg: 3.0 }
    }
}

/// Lines kept and lines rejected.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FilteredLines {
    /// Merged edge lines along the travel direction, strongest first.
    pub accepted: Vec<EdgeLine>,
    /// Lines rejected for their angle.
    pub rejected: Vec<EdgeLine>,
}

/// Filters and merges Hough `lines` against the edge normal `theta_c_rad` (Figure 5.3).
pub fn filter_lines(lines: &[EdgeLine], theta_c_rad: f64, params: &LineFilterParams) -> FilteredLines {
    let tol = params.angle_tolerance_deg.to_radians();
    let merge_theta = params.merge_theta_deg.to_radians();
    let mut out = FilteredLines::default();

    // 1. Angle test.
    let mut kept: Vec<EdgeLine> = Vec::new();
    for line in lines {
        if line_angle_difference_rad(line.theta_rad, theta_c_rad) <= tol {
            kept.push(line.aligned_to(theta_c_rad));
        } else {
            out.rejected.push(*line);
        }
    }
    kept.sort_by_key(|l| std::cmp::Reverse(l.votes));

    // 2. Greedy grouping around the strongest line of each group, then the mean of a group.
    let mut groups: Vec<Vec<EdgeLine>> = Vec::new();
    for line in kept {
        match groups.iter_mut().find(|g| {
            (g[0].rho_px - line.rho_px).abs() < params.merge_rho_px
                && (g[0].theta_rad - line.theta_rad).abs() < merge_theta
        }) {
            Some(group) => group.push(line),
            None => groups.push(vec![line]),
        }
    }
    out.accepted = groups
        .iter()
        .map(|g| {
            let n = g.len() as f64;
            EdgeLine {
                rho_px: g.iter().map(|l| l.rho_px).sum::<f64>() / n,
                theta_rad: g.iter().map(|l| l.theta_rad).sum::<f64>() / n,
                votes: g.iter().map(|l| l.votes).sum(),
            }
        })
        .collect();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(rho: f64, deg: f64, votes: u32) -> EdgeLine {
        EdgeLine { rho_px: rho, theta_rad: deg.to_radians(), votes }
    }

    #[test]
    fn rejects_by_angle_and_merges_close_lines() {
        let lines = [line(10.0, 0.0, 50), line(11.0, 1.0, 40), line(40.0, 0.5, 45), line(25.0, 30.0, 90)];
        let f = filter_lines(&lines, 0.0, &LineFilterParams::default());
        assert_eq!(f.rejected.len(), 1);
        assert_eq!(f.accepted.len(), 2);
        let merged = f.accepted.iter().find(|l| l.rho_px < 20.0).unwrap();
        assert!((merged.rho_px - 10.5).abs() < 1e-12);
        assert!((merged.theta_rad - 0.5f64.to_radians()).abs() < 1e-12);
        assert_eq!(merged.votes, 90);
    }

    #[test]
    fn lines_across_the_wrap_are_one_edge() {
        // θ = 89.8° and θ = −89.9° with opposite ρ are the same horizontal edge.
        let lines = [line(20.0, 89.8, 50), line(-20.2, -89.9, 40)];
        let f = filter_lines(&lines, -90f64.to_radians(), &LineFilterParams::default());
        assert_eq!(f.accepted.len(), 1);
        assert!((f.accepted[0].rho_px.abs() - 20.1).abs() < 1e-9);
    }
}
