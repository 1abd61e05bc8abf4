//! Line and direction conventions shared by the Hough, line-filter, width and sub-pixel
//! stages.
//!
//! A line is in normal form (eq. 5.3): `x·cos θ + y·sin θ = ρ`, with `x` right and `y` down
//! in ROI pixels, `θ` the angle of the line's normal from the +x axis and `ρ` the signed
//! distance from the ROI origin. The dissertation keeps `θ ∈ [−π/2, π/2)`; here a line keeps
//! the `θ` it was voted at, which lies in a window around `θ_c`, so nearby lines never sit
//! on opposite sides of a wrap.
//!
//! The travel direction in the image is `φ` (`travel_direction_deg`: 0 = +u, 90 = +v). Bead
//! edges run along `d = (cos φ, sin φ)`, so their normal angle is `θ_c = φ − π/2`, wrapped
//! into `[−π/2, π/2)`. The measuring line through C0 runs along `n = (cos θ_c, sin θ_c)`.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::base::grid::PointPx;

/// A straight line in normal form, ROI pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeLine {
    /// Signed distance of the line from the ROI origin, px.
    pub rho_px: f64,
    /// Angle of the line's normal from the +x axis, rad.
    pub theta_rad: f64,
    /// Hough votes behind the line (summed over merged lines; 0 if not from Hough).
    pub votes: u32,
}

impl EdgeLine {
    /// Unit normal `(cos θ, sin θ)`.
    pub fn normal(&self) -> PointPx {
        PointPx::new(self.theta_rad.cos(), self.theta_rad.sin())
    }

    /// Unit direction along the line, `(−sin θ, cos θ)`.
    pub fn direction(&self) -> PointPx {
        PointPx::new(-self.theta_rad.sin(), self.theta_rad.cos())
    }

    /// Signed distance of `p` from the line, px (positive on the side the normal points to).
    pub fn signed_distance(&self, p: PointPx) -> f64 {
        p.x * self.theta_rad.cos() + p.y * self.theta_rad.sin() - self.rho_px
    }

    /// The foot of the perpendicular from `p` onto the line.
    pub fn foot(&self, p: PointPx) -> PointPx {
        let d = self.signed_distance(p);
        let n = self.normal();
        PointPx::new(p.x - d * n.x, p.y - d * n.y)
    }

    /// The same line with `θ` moved by a multiple of π to lie within π/2 of `theta_ref_rad`
    /// (ρ changes sign with each half turn).
    pub fn aligned_to(&self, theta_ref_rad: f64) -> EdgeLine {
        let mut line = *self;
        while line.theta_rad - theta_ref_rad >= FRAC_PI_2 {
            line.theta_rad -= PI;
            line.rho_px = -line.rho_px;
        }
        while line.theta_rad - theta_ref_rad < -FRAC_PI_2 {
            line.theta_rad += PI;
            line.rho_px = -line.rho_px;
        }
        line
    }
}

/// Normal angle `θ_c` of lines along the travel direction `φ`, wrapped into `[−π/2, π/2)`.
pub fn edge_normal_angle_rad(travel_direction_rad: f64) -> f64 {
    wrap_half_turn(travel_direction_rad - FRAC_PI_2)
}

/// Wraps an undirected angle into `[−π/2, π/2)`.
pub fn wrap_half_turn(angle_rad: f64) -> f64 {
    let a = (angle_rad + FRAC_PI_2).rem_euclid(PI) - FRAC_PI_2;
    // rem_euclid can return exactly PI for tiny negative inputs.
    if a >= FRAC_PI_2 {
        a - PI
    } else {
        a
    }
}

/// Smallest angle between two undirected lines with normal angles `a` and `b`, rad, in `[0, π/2]`.
pub fn line_angle_difference_rad(a_rad: f64, b_rad: f64) -> f64 {
    wrap_half_turn(a_rad - b_rad).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_angle_of_vertical_travel_is_zero() {
        assert!(edge_normal_angle_rad(FRAC_PI_2).abs() < 1e-12);
        assert!((edge_normal_angle_rad(0.0) + FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn wrap_stays_in_range() {
        for k in -20..20 {
            let a = wrap_half_turn(k as f64 * 0.37);
            assert!((-FRAC_PI_2..FRAC_PI_2).contains(&a), "{a}");
        }
        assert!(line_angle_difference_rad(0.01, PI - 0.01) < 0.021);
    }

    #[test]
    fn aligned_line_is_the_same_line() {
        let line = EdgeLine { rho_px: 12.0, theta_rad: 0.1, votes: 0 };
        let flipped = line.aligned_to(PI);
        assert!((flipped.theta_rad - (0.1 + PI)).abs() < 1e-12);
        let p = PointPx::new(3.0, 40.0);
        assert!((line.signed_distance(p).abs() - flipped.signed_distance(p).abs()).abs() < 1e-9);
    }
}
