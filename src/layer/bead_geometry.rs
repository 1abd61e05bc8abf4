//! Bead geometry models (chapter 3): the deposited cross-section from the process parameters,
//! the parabola, cosine and circular-arc profiles, the overlapping models, and the model
//! error against a measured profile.
//!
//! - deposited area `A_m = η·π·w_s·w_d²/(4·t_s)` (eq. 3.11, `η` the deposition efficiency,
//!   1 in the dissertation: no material loss);
//! - parabola `y = h(1 − (2x/w)²)` (eq. 3.4), `A_p = 2wh/3` (eq. 3.5);
//! - cosine `y = h·cos(πx/w)` (eq. 3.6), `A_c = 2wh/π` (eq. 3.7);
//! - arc `R = (h² + w²/4)/(2h)` (eq. 3.8), `y = sqrt(R² − x²) + h − R` (eq. 3.9), area the
//!   circular segment `R²·acos((R − h)/R) − (R − h)·w/2`, which is eq. 3.10 for `h ≤ w/2` and
//!   also holds above (eq. 3.10's arcsin takes the minor segment only);
//! - aspect ratio `λ = w/h` (eq. 3.1);
//! - step-over distances `d* = 0.667·w` (flat overlapping model, Xiong) and `0.738·w`
//!   (tangent overlapping model, Ding), section 3.2.2;
//! - model error `ER = |A_predicted − A_measured| / A_measured × 100 %` (eq. 3.12).
//!
//! Two misprints of the dissertation are not followed: eq. 3.5's integrand is the cosine's
//! (the parabola's area is `2wh/3` as written on its right), and Table 3.1's arc area lacks
//! the `a²` factor (`A = a²·acos(−b/a) + b·sqrt(a² − b²)` for `y = sqrt(a² − x²) + b`).

use std::path::Path;

use serde::Serialize;

use super::{LayerError, ProfileError};

/// The three profile models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// Eq. 3.4.
    Parabola,
    /// Eq. 3.6.
    Cosine,
    /// Eq. 3.8 to 3.10.
    Arc,
}

/// All profiles, in the order of chapter 3.
pub const PROFILES: [Profile; 3] = [Profile::Parabola, Profile::Cosine, Profile::Arc];

/// Flat overlapping model's optimum step-over, as a share of the width (Xiong).
pub const FLAT_STEP_OVER: f64 = 0.667;
/// Tangent overlapping model's optimum step-over, as a share of the width (Ding).
pub const TANGENT_STEP_OVER: f64 = 0.738;

/// The overlapping models of section 3.2.2: each sets the optimum step-over as a share of
/// the bead width.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OverlapModel {
    /// Flat overlapping model (Xiong): `d* = 0.667·w`.
    Flat,
    /// Tangent overlapping model (Ding): `d* = 0.738·w`.
    Tangent,
}

impl OverlapModel {
    /// The optimum step-over as a share of the width: [`FLAT_STEP_OVER`] or [`TANGENT_STEP_OVER`].
    pub fn step_over_share(self) -> f64 {
        match self {
            OverlapModel::Flat => FLAT_STEP_OVER,
            OverlapModel::Tangent => TANGENT_STEP_OVER,
        }
    }
}

/// Flat overlapping model (Xiong; two parabola beads, eq. 3.4, `w` wide, `h` high, centerlines
/// `d` apart): the area both cover, mm², `h·[(w − d) − (w³ − d³)/(3w²)]` for `0 ≤ d < w`, 0
/// from `d = w` on.
pub fn flat_overlap_mm2(width_mm: f64, height_mm: f64, step_over_mm: f64) -> f64 {
    let (w, h, d) = (width_mm, height_mm, step_over_mm.max(0.0));
    if w.is_nan() || w <= 0.0 || d >= w {
        return 0.0;
    }
    h * ((w - d) - (w.powi(3) - d.powi(3)) / (3.0 * w * w))
}

/// Flat overlapping model: the valley between the two crests, the area under the line
/// joining them and above both profiles, mm², `h·d³/(3w²)` for `d ≤ w`, `h·d − 2wh/3` beyond.
/// It equals [`flat_overlap_mm2`] at `d = 2w/3` ([`FLAT_STEP_OVER`]): the overlap fills the
/// valley and the layer is flat.
pub fn flat_valley_mm2(width_mm: f64, height_mm: f64, step_over_mm: f64) -> f64 {
    let (w, h, d) = (width_mm, height_mm, step_over_mm.max(0.0));
    if w.is_nan() || w <= 0.0 {
        return 0.0;
    }
    if d <= w {
        h * d.powi(3) / (3.0 * w * w)
    } else {
        h * d - 2.0 * w * h / 3.0
    }
}

/// [`flat_overlap_mm2`] as a share of one bead's cross-section (`2wh/3`, eq. 3.5), which does
/// not depend on the height: `1.5·(1 − r) − 0.5·(1 − r³)` for `r = d/w < 1`.
pub fn flat_overlap_share(width_mm: f64, step_over_mm: f64) -> f64 {
    flat_overlap_mm2(width_mm, 1.0, step_over_mm) / Profile::Parabola.area_mm2(width_mm, 1.0)
}

/// Eq. 3.11: deposited area, mm², for wire feed speed `wfs_m_min` (m/min), travel speed
/// `ts_mm_s` (mm/s), wire diameter `wire_mm` and deposition efficiency `efficiency` (0 to 1).
pub fn deposited_area_mm2(wfs_m_min: f64, ts_mm_s: f64, wire_mm: f64, efficiency: f64) -> f64 {
    let ws_mm_s = wfs_m_min * 1000.0 / 60.0;
    efficiency * std::f64::consts::PI * ws_mm_s * wire_mm * wire_mm / (4.0 * ts_mm_s)
}

impl Profile {
    /// Cross-section area of a bead `width_mm` wide and `height_mm` high, mm².
    pub fn area_mm2(self, width_mm: f64, height_mm: f64) -> f64 {
        let (w, h) = (width_mm, height_mm);
        match self {
            Profile::Parabola => 2.0 * w * h / 3.0,
            Profile::Cosine => 2.0 * w * h / std::f64::consts::PI,
            Profile::Arc => {
                if h <= 0.0 || w <= 0.0 {
                    return 0.0;
                }
                let r = (h * h + w * w / 4.0) / (2.0 * h);
                r * r * ((r - h) / r).clamp(-1.0, 1.0).acos() - (r - h) * w / 2.0
            }
        }
    }

    /// Profile height `y(x)`, mm.
    pub fn height_at(self, width_mm: f64, height_mm: f64, x_mm: f64) -> f64 {
        let (w, h, x) = (width_mm, height_mm, x_mm);
        if x.abs() > w / 2.0 {
            return 0.0;
        }
        match self {
            Profile::Parabola => h * (1.0 - (2.0 * x / w).powi(2)),
            Profile::Cosine => h * (std::f64::consts::PI * x / w).cos(),
            Profile::Arc => {
                let r = (h * h + w * w / 4.0) / (2.0 * h);
                (r * r - x * x).max(0.0).sqrt() + h - r
            }
        }
    }

    /// The height that gives `area_mm2` at `width_mm` (the arc solved by bisection: its area
    /// grows with the height), mm; `None` for non-positive inputs.
    pub fn height_for_area(self, width_mm: f64, area_mm2: f64) -> Option<f64> {
        if !(width_mm > 0.0 && area_mm2 > 0.0) {
            return None;
        }
        match self {
            Profile::Parabola => Some(1.5 * area_mm2 / width_mm),
            Profile::Cosine => Some(std::f64::consts::PI * area_mm2 / (2.0 * width_mm)),
            Profile::Arc => {
                let (mut lo, mut hi) = (0.0, width_mm);
                while self.area_mm2(width_mm, hi) < area_mm2 {
                    hi *= 2.0;
                    if hi > 1e6 {
                        return None;
                    }
                }
                for _ in 0..200 {
                    let mid = 0.5 * (lo + hi);
                    if self.area_mm2(width_mm, mid) < area_mm2 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                Some(0.5 * (lo + hi))
            }
        }
    }
}

/// Eq. 3.12, %.
pub fn model_error_pct(predicted_mm2: f64, measured_mm2: f64) -> f64 {
    (predicted_mm2 - measured_mm2).abs() / measured_mm2 * 100.0
}

/// A measured cross-section: points `(x, y)` in mm, `y` the height above the substrate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeasuredProfile {
    /// Where the profile leaves the substrate on both sides, mm.
    pub width_mm: f64,
    /// Highest point, mm.
    pub height_mm: f64,
    /// Area above the substrate (trapezoids of the positive part), mm².
    pub area_mm2: f64,
}

impl MeasuredProfile {
    /// From points sorted by `x` or not; heights below 0 count as 0.
    ///
    /// # Errors
    /// [`LayerError::TooFewProfilePoints`] when fewer than three points are above the substrate.
    pub fn from_points(points: &[(f64, f64)]) -> Result<MeasuredProfile, LayerError> {
        let mut p: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (x, y.max(0.0))).collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        if p.iter().filter(|q| q.1 > 0.0).count() < 3 {
            return Err(LayerError::TooFewProfilePoints);
        }
        let area: f64 = p.windows(2).map(|w| (w[1].0 - w[0].0) * (w[0].1 + w[1].1) / 2.0).sum();
        let height = p.iter().map(|q| q.1).fold(0.0, f64::max);
        // Width: the first and last crossings of y = 0 around the positive part.
        let first = p.iter().position(|q| q.1 > 0.0).unwrap_or(0);
        let last = p.iter().rposition(|q| q.1 > 0.0).unwrap_or(p.len() - 1);
        let left = if first > 0 { p[first - 1].0 } else { p[first].0 };
        let right = if last + 1 < p.len() { p[last + 1].0 } else { p[last].0 };
        Ok(MeasuredProfile { width_mm: right - left, height_mm: height, area_mm2: area })
    }

    /// Reads a profile CSV with columns `x_mm,y_mm` (others ignored), one point a row.
    ///
    /// # Errors
    /// [`ProfileError`] naming the file, and the row and column of a bad cell; too few points
    /// above the substrate.
    pub fn read_csv(path: &Path) -> Result<MeasuredProfile, ProfileError> {
        Self::from_table(crate::base::table::Table::open(path, "profile")?, path)
    }

    /// [`MeasuredProfile::read_csv`] from any reader; `path` only names the source in errors.
    ///
    /// # Errors
    /// As [`MeasuredProfile::read_csv`].
    pub fn read_csv_from(reader: impl std::io::Read + 'static, path: &Path) -> Result<MeasuredProfile, ProfileError> {
        Self::from_table(crate::base::table::Table::from_reader(reader, path)?, path)
    }

    /// The profile of an open table.
    fn from_table(mut table: crate::base::table::Table, path: &Path) -> Result<MeasuredProfile, ProfileError> {
        let (Some(cx), Some(cy)) = (table.column("x_mm"), table.column("y_mm")) else {
            return Err(ProfileError::Columns { path: path.to_path_buf(), has: table.header() });
        };
        let mut points = Vec::new();
        table.for_each_row(|row| -> Result<(), ProfileError> {
            points.push((row.required(cx, "x_mm")?, row.required(cy, "y_mm")?));
            Ok(())
        })?;
        MeasuredProfile::from_points(&points)
            .map_err(|source| ProfileError::Unusable { path: path.to_path_buf(), source })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn areas_are_the_integrals_of_the_profiles() {
        for prof in PROFILES {
            // Heights up to w/2: above it the arc's cap overhangs its base and is no function of x.
            for (w, h) in [(7.0, 2.0), (6.27, 3.1), (5.0, 1.0)] {
                let n = 20_000;
                let dx = w / n as f64;
                let numeric: f64 = (0..n).map(|i| prof.height_at(w, h, -w / 2.0 + (i as f64 + 0.5) * dx) * dx).sum();
                let a = prof.area_mm2(w, h);
                assert!((a - numeric).abs() < 1e-4 * a, "{prof:?} w {w} h {h}: {a} vs {numeric}");
                assert!((prof.height_at(w, h, 0.0) - h).abs() < 1e-12 && prof.height_at(w, h, w / 2.0).abs() < 1e-9);
                let back = prof.height_for_area(w, a).unwrap();
                assert!((back - h).abs() < 1e-9, "{prof:?}: {back} vs {h}");
            }
        }
        // Above w/2 the cap and the rest of the circle on the same chord make the whole disc.
        let (w, h) = (5.0f64, 4.0f64);
        let r = (h * h + w * w / 4.0) / (2.0 * h);
        let rest = Profile::Arc.area_mm2(w, 2.0 * r - h);
        assert!((Profile::Arc.area_mm2(w, h) + rest - std::f64::consts::PI * r * r).abs() < 1e-9);
        assert!((Profile::Arc.height_for_area(w, Profile::Arc.area_mm2(w, h)).unwrap() - h).abs() < 1e-9);
        // Eq. 3.10 as printed, for h ≤ w/2, agrees with the segment formula.
        let (w, h) = (7.0f64, 2.0f64);
        let r = (h * h + w * w / 4.0) / (2.0 * h);
        let eq310 = r * r * (w / (2.0 * r)).asin() + w * (r * r - w * w / 4.0).sqrt() / 2.0 + w * (h - r);
        assert!((Profile::Arc.area_mm2(w, h) - eq310).abs() < 1e-9);
    }

    #[test]
    fn the_flat_models_overlap_fills_its_valley_at_two_thirds_of_the_width() {
        let (w, h) = (6.5, 2.0);
        // Numerically: the two parabolas' common area and the valley between their crests.
        let n = 200_000;
        let y = |x: f64| Profile::Parabola.height_at(w, h, x);
        for d in [0.3 * w, 0.5 * w, FLAT_STEP_OVER * w, TANGENT_STEP_OVER * w, 0.95 * w, 1.2 * w] {
            let (a, b) = (-w / 2.0, d + w / 2.0);
            let dx = (b - a) / n as f64;
            let (mut overlap, mut under) = (0.0, 0.0);
            for i in 0..n {
                let x = a + (i as f64 + 0.5) * dx;
                let (y1, y2) = (y(x), y(x - d));
                overlap += y1.min(y2) * dx;
                if (0.0..=d).contains(&x) {
                    under += y1.max(y2) * dx;
                }
            }
            let valley = h * d - under;
            assert!((flat_overlap_mm2(w, h, d) - overlap).abs() < 1e-3, "d {d}: {overlap}");
            assert!((flat_valley_mm2(w, h, d) - valley).abs() < 1e-3, "d {d}: {valley}");
        }
        let d = 2.0 * w / 3.0;
        assert!((flat_overlap_mm2(w, h, d) - flat_valley_mm2(w, h, d)).abs() < 1e-12);
        assert!((flat_overlap_share(w, d) - 12.0 / 81.0).abs() < 1e-12);
        assert_eq!(OverlapModel::Tangent.step_over_share(), TANGENT_STEP_OVER);
    }

    #[test]
    fn deposited_area_of_the_first_experiment_parameters() {
        // 6 m/min = 100 mm/s of 1.2 mm wire at 6 mm/s: π·100·1.44/24 = 18.85 mm².
        let a = deposited_area_mm2(6.0, 6.0, 1.2, 1.0);
        assert!((a - std::f64::consts::PI * 100.0 * 1.44 / 24.0).abs() < 1e-12);
        assert!((deposited_area_mm2(6.0, 6.0, 1.2, 0.9) - 0.9 * a).abs() < 1e-12);
    }

    #[test]
    fn a_measured_parabola_has_no_parabola_error() {
        let (w, h) = (7.0, 2.5);
        let pts: Vec<(f64, f64)> = (0..=400)
            .map(|i| {
                let x = -4.0 + 8.0 * i as f64 / 400.0;
                (x, Profile::Parabola.height_at(w, h, x))
            })
            .collect();
        let m = MeasuredProfile::from_points(&pts).unwrap();
        assert!((m.width_mm - w).abs() < 0.05 && (m.height_mm - h).abs() < 1e-3);
        let e = model_error_pct(Profile::Parabola.area_mm2(m.width_mm, m.height_mm), m.area_mm2);
        assert!(e < 1.0, "{e}");
        assert!(model_error_pct(Profile::Cosine.area_mm2(m.width_mm, m.height_mm), m.area_mm2) > 3.0);
        // Two points above the substrate, however many on it, are no profile.
        let flat = [(-2.0, 0.0), (-1.0, 1.0), (0.0, 0.0), (1.0, 1.0), (2.0, -0.5)];
        assert_eq!(MeasuredProfile::from_points(&flat), Err(LayerError::TooFewProfilePoints));
    }
}
