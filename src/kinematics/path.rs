//! Planned TCP paths on the substrate: a straight line or a circular arc, parametrised by
//! arc length.
//!
//! Conventions: base frame x y, mm, seen from above (z up); headings in rad from base +x
//! towards +y. `ξ` is the arc length from the path's start, mm; `q` the signed distance of a
//! substrate point from the path, left of the travel direction positive.
//!
//! - Line from `p₀` at heading `ψ`: `p(ξ) = p₀ + ξ·(cos ψ, sin ψ)`, heading `ψ`.
//! - Circle of centre `m`, radius `r`, counter-clockwise from the polar angle `α₀`:
//!   `α(ξ) = α₀ + ξ/r`, `p(ξ) = m + r·(cos α, sin α)`, heading `α + π/2`; its left is the
//!   inside, so `q = r − |x − m|`.
//!
//! The robot deposition of [`crate::synth`] and the two-camera simulation of
//! [`crate::estimation::simulation`] plan their paths with it.

use std::f64::consts::PI;

/// The planned path of the TCP on the substrate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PathShape {
    /// From `start` along `heading_deg` (from base +x towards +y).
    Line {
        /// Start, base x y, mm.
        start_mm: [f64; 2],
        /// Heading, degrees.
        heading_deg: f64,
    },
    /// Around `centre`, counter-clockwise seen from above, from `start_angle_deg`.
    Circle {
        /// Centre, base x y, mm.
        centre_mm: [f64; 2],
        /// Radius, mm.
        radius_mm: f64,
        /// Polar angle of the start point, degrees.
        start_angle_deg: f64,
    },
}

/// Where a substrate point lies against a path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathCoords {
    /// Arc length `ξ` of the point's foot on the path, mm from the start (negative behind it).
    pub along_mm: f64,
    /// Signed distance `q` from the path, mm, left of the travel direction positive.
    pub left_mm: f64,
}

impl PathShape {
    /// The point at arc length `xi` mm from the start, base x y mm.
    pub fn point(&self, xi: f64) -> [f64; 2] {
        match *self {
            PathShape::Line { start_mm, heading_deg } => {
                let (s, c) = heading_deg.to_radians().sin_cos();
                [start_mm[0] + xi * c, start_mm[1] + xi * s]
            }
            PathShape::Circle { centre_mm, radius_mm, start_angle_deg } => {
                let a = start_angle_deg.to_radians() + xi / radius_mm;
                [centre_mm[0] + radius_mm * a.cos(), centre_mm[1] + radius_mm * a.sin()]
            }
        }
    }

    /// The heading of the tangent at arc length `xi` mm, rad (not wrapped: a circle's grows
    /// with `xi`).
    pub fn heading_rad(&self, xi: f64) -> f64 {
        match *self {
            PathShape::Line { heading_deg, .. } => heading_deg.to_radians(),
            PathShape::Circle { radius_mm, start_angle_deg, .. } => {
                start_angle_deg.to_radians() + xi / radius_mm + PI / 2.0
            }
        }
    }

    /// Path coordinates of the substrate point `(x, y)`, base mm. On a circle the arc length
    /// runs from a quarter turn before the start, so points just behind the start keep a small
    /// negative `ξ`.
    pub fn coords(&self, x: f64, y: f64) -> PathCoords {
        let (along_mm, left_mm) = match *self {
            PathShape::Line { start_mm, heading_deg } => {
                let (s, c) = heading_deg.to_radians().sin_cos();
                let (dx, dy) = (x - start_mm[0], y - start_mm[1]);
                (dx * c + dy * s, -dx * s + dy * c)
            }
            PathShape::Circle { centre_mm, radius_mm, start_angle_deg } => {
                let (dx, dy) = (x - centre_mm[0], y - centre_mm[1]);
                let a = (dy.atan2(dx) - start_angle_deg.to_radians() + PI / 2.0).rem_euclid(2.0 * PI) - PI / 2.0;
                (a * radius_mm, radius_mm - dx.hypot(dy))
            }
        };
        PathCoords { along_mm, left_mm }
    }

    /// The path moved `left_mm` to its left (negative: to its right): a parallel line, or the
    /// concentric circle `left_mm` further inside.
    pub fn parallel(&self, left_mm: f64) -> PathShape {
        match *self {
            PathShape::Line { start_mm, heading_deg } => {
                let (s, c) = heading_deg.to_radians().sin_cos();
                PathShape::Line { start_mm: [start_mm[0] - left_mm * s, start_mm[1] + left_mm * c], heading_deg }
            }
            PathShape::Circle { centre_mm, radius_mm, start_angle_deg } => {
                PathShape::Circle { centre_mm, radius_mm: radius_mm - left_mm, start_angle_deg }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINE: PathShape = PathShape::Line { start_mm: [1450.0, -40.0], heading_deg: 30.0 };
    const CIRCLE: PathShape = PathShape::Circle { centre_mm: [1500.0, 0.0], radius_mm: 60.0, start_angle_deg: -90.0 };

    #[test]
    fn coordinates_invert_points() {
        for shape in [LINE, CIRCLE] {
            for xi in [0.0, 13.0, 77.0] {
                let [x, y] = shape.point(xi);
                let h = shape.heading_rad(xi);
                let c = shape.coords(x - 0.3 * h.sin(), y + 0.3 * h.cos());
                assert!((c.along_mm - xi).abs() < 1e-6 && (c.left_mm - 0.3).abs() < 1e-6, "{shape:?} {xi}: {c:?}");
            }
        }
    }

    #[test]
    fn the_heading_is_the_tangent() {
        for shape in [LINE, CIRCLE] {
            for xi in [0.0, 20.0, 90.0] {
                let ([x0, y0], [x1, y1]) = (shape.point(xi - 1e-4), shape.point(xi + 1e-4));
                let h = shape.heading_rad(xi);
                let chord = (y1 - y0).atan2(x1 - x0);
                let turn = chord - h;
                assert!(turn.sin().abs() < 1e-6 && turn.cos() > 0.0, "{shape:?} {xi}: {chord} vs {h}");
            }
        }
    }

    #[test]
    fn a_parallel_path_lies_that_far_to_the_left() {
        for shape in [LINE, CIRCLE] {
            let moved = shape.parallel(4.0);
            for xi in [0.0, 30.0] {
                let [x, y] = moved.point(xi);
                let c = shape.coords(x, y);
                assert!((c.left_mm - 4.0).abs() < 1e-9, "{shape:?} {xi}: {c:?}");
            }
        }
    }
}
