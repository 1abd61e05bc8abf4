//! Width calibration against reference widths (section 7.2's validation, vision against cuts
//! measured by hand): the correction `w_ref = s · w_vis + o` fitted by weighted least squares
//! over the cuts, with its uncertainty and its leave-one-out error.
//!
//! Per cut `i`: `w_vis,i` the mean filtered vision width over the cut's frames, with standard
//! error `u_vis,i` (`√(Σ u_k²) / n` from the frames' `width_u_mm` when every frame carries one,
//! else their sample standard deviation over `√n`); `w_ref,i` the reference width with
//! `u_ref,i` (the same for every cut). Each cut weighs `1 / σᵢ²`, with
//!
//! `σᵢ² = u_ref,i² + (s · u_vis,i)²`
//!
//! (the vision error seen through the scale, `s` from a first pass with `s = 1`). The models:
//!
//! | model | parameters | design row `aᵢ` | target `yᵢ` |
//! |---|---|---|---|
//! | `offset` | `o` (`s = 1`) | `[1]` | `w_ref − w_vis` |
//! | `scale` | `s` (`o = 0`) | `[w_vis]` | `w_ref` |
//! | `affine` | `s, o` | `[w_vis, 1]` | `w_ref` |
//!
//! `β̂ = argmin Σ (yᵢ − aᵢβ)² / σᵢ²`, solved on the whitened design matrix by SVD, with
//! covariance `C = (AᵀWA)⁻¹`. With more cuts than parameters, `χ²_ν = χ² / (n − p)`; when the
//! cuts scatter more than their stated uncertainties explain (`χ²_ν > 1`), `C` is scaled by
//! `χ²_ν` (the Birge ratio squared), never shrunk below the stated uncertainties.
//!
//! Leave-one-out: each cut predicted by the fit of the others, `eᵢ = s₋ᵢ·w_vis,i + o₋ᵢ − w_ref,i`,
//! against the raw errors `w_vis,i − w_ref,i` before calibration.

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};

use super::macrograph::{CutMatch, MacroCut};
use crate::config::calibration::WidthCalibration;
use crate::recording::WidthRow;

/// Which correction is fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationModel {
    /// An offset only: `w = w_vis + o` (an edge bias).
    Offset,
    /// A scale only: `w = s · w_vis` (a wrong `camera.distance_mm`, a gauge).
    Scale,
    /// Both: `w = s · w_vis + o`.
    Affine,
}

impl CalibrationModel {
    /// Parameters fitted.
    pub fn parameters(self) -> usize {
        match self {
            CalibrationModel::Offset | CalibrationModel::Scale => 1,
            CalibrationModel::Affine => 2,
        }
    }

    /// Its name, as `--model` takes it.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationModel::Offset => "offset",
            CalibrationModel::Scale => "scale",
            CalibrationModel::Affine => "affine",
        }
    }
}

/// A reference width and the vision width beside it: one cut.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationPoint {
    /// The cut's section label.
    pub section: String,
    /// Its 1-based data row in the reference table.
    pub row: usize,
    /// Mean uncalibrated vision width, mm.
    pub vision_mm: f64,
    /// Its standard error, mm.
    pub vision_u_mm: f64,
    /// Frames averaged.
    pub n_frames: usize,
    /// Reference width, mm.
    pub ref_mm: f64,
    /// Its standard uncertainty, mm.
    pub ref_u_mm: f64,
}

/// The calibration's own failures, each naming the reference table.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// Fewer cuts than the model and its leave-one-out need.
    #[error("{path}: {have} cut(s) with vision widths; the {model} model needs at least {need} (its {params} parameter(s) and one more to leave out)")]
    TooFewCuts {
        /// The reference table.
        path: PathBuf,
        /// The model's name.
        model: &'static str,
        /// Its parameters.
        params: usize,
        /// Cuts given.
        have: usize,
        /// Cuts needed.
        need: usize,
    },
    /// A cut no frame of the recording matches.
    #[error("{path}, row {row}: cut {section} is not matched: {why}")]
    Unmatched {
        /// The reference table.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Its section label.
        section: String,
        /// Why.
        why: String,
    },
    /// A cut whose window holds no valid frame.
    #[error("{path}, row {row}: cut {section} has no valid frame within its window")]
    NoFrames {
        /// The reference table.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Its section label.
        section: String,
    },
    /// A reference width of 0 or less.
    #[error("{path}, row {row}: cut {section}: width_mm {value} must be positive")]
    BadReference {
        /// The reference table.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Its section label.
        section: String,
        /// The width.
        value: f64,
    },
    /// A cut with no uncertainty at all (a reference uncertainty of 0 and a single frame
    /// without `width_u_mm`): its weight would be infinite.
    #[error("{path}, row {row}: cut {section} has no uncertainty (give --ref-u-mm above 0)")]
    NoUncertainty {
        /// The reference table.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Its section label.
        section: String,
    },
    /// The cuts' vision widths lie within their uncertainty of one another: scale and offset
    /// cannot be told apart.
    #[error("{path}: the affine model needs cuts of different widths{without}: their vision widths span {span_mm:.4} mm, within 4 σ ({limit_mm:.4} mm) of one another; fit offset or scale instead")]
    NoSpread {
        /// The reference table.
        path: PathBuf,
        /// Largest minus smallest vision width, mm.
        span_mm: f64,
        /// Four times the largest cut's `σᵢ`, mm.
        limit_mm: f64,
        /// Which cut was left out, when it was the leave-one-out that found it.
        without: String,
    },
}

/// How the covariance of the parameters was obtained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CovarianceBasis {
    /// From the stated uncertainties: as many cuts as parameters, or `χ²_ν ≤ 1`.
    Stated,
    /// Scaled by `χ²_ν` (this value): the cuts scatter more than their uncertainties explain.
    ScaledByReducedChiSquare(f64),
}

/// A fitted correction.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationFit {
    /// The model fitted.
    pub model: CalibrationModel,
    /// Scale, offset and their standard uncertainties (the table `measure` applies).
    pub calibration: WidthCalibration,
    /// Covariance of scale and offset (`cov[0][1]`: between them); 0 for a fixed parameter.
    pub covariance: [[f64; 2]; 2],
    /// `χ² = Σ rᵢ² / σᵢ²` at the solution.
    pub chi_square: f64,
    /// Degrees of freedom, `n − p`.
    pub dof: usize,
    /// How `covariance` was obtained.
    pub basis: CovarianceBasis,
    /// Each cut's residual after calibration, `s·w_vis + o − w_ref`, mm.
    pub residuals_mm: Vec<f64>,
}

/// RMS and largest |error| over the cuts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorStats {
    /// Root mean square, mm.
    pub rms_mm: f64,
    /// Largest absolute error, mm.
    pub max_abs_mm: f64,
}

impl ErrorStats {
    fn of(errors: &[f64]) -> ErrorStats {
        let n = errors.len().max(1) as f64;
        ErrorStats {
            rms_mm: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
            max_abs_mm: errors.iter().map(|e| e.abs()).fold(0.0, f64::max),
        }
    }
}

/// The leave-one-out errors before and after calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct LeaveOneOut {
    /// Each cut's raw error, `w_vis − w_ref`, mm.
    pub before_mm: Vec<f64>,
    /// Each cut's error predicted by the fit of the other cuts, mm.
    pub after_mm: Vec<f64>,
    /// Over `before_mm`.
    pub before: ErrorStats,
    /// Over `after_mm`.
    pub after: ErrorStats,
}

/// A calibration: the cuts, the fit over all of them and the leave-one-out errors.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The cuts, in the table's order.
    pub points: Vec<CalibrationPoint>,
    /// The fit over every cut.
    pub fit: CalibrationFit,
    /// Each cut left out in turn.
    pub loo: LeaveOneOut,
}

/// The cuts as calibration points: each cut's frames (from
/// [`super::macrograph::match_cuts`]) averaged. `width` holds uncalibrated widths (see
/// [`uncalibrated`]); `ref_u_mm` is every cut's reference uncertainty, mm.
///
/// # Errors
/// [`CalibrationError`] naming `macro_path` and the cut's row: a cut unmatched or without
/// frames, a reference width of 0 or less, a cut without any uncertainty.
pub fn cut_points(
    width: &[WidthRow],
    cuts: &[MacroCut],
    matches: &[CutMatch],
    ref_u_mm: f64,
    macro_path: &Path,
) -> Result<Vec<CalibrationPoint>, CalibrationError> {
    let mut points = Vec::with_capacity(cuts.len());
    for (k, (cut, matched)) in cuts.iter().zip(matches).enumerate() {
        let (row, section, path) = (k + 1, cut.section.clone(), macro_path.to_path_buf());
        if let Some(why) = &matched.why {
            return Err(CalibrationError::Unmatched { path, row, section, why: why.clone() });
        }
        if cut.width_mm <= 0.0 {
            return Err(CalibrationError::BadReference { path, row, section, value: cut.width_mm });
        }
        let values: Vec<f64> = matched.frames.iter().filter_map(|&i| width.get(i)?.width_filtered_mm).collect();
        let (Some(mean), sd) = crate::base::stats::mean_std(&values) else {
            return Err(CalibrationError::NoFrames { path, row, section });
        };
        let n = values.len() as f64;
        let frame_u: Option<Vec<f64>> = matched.frames.iter().map(|&i| width.get(i)?.width_u_mm).collect();
        let vision_u_mm = match frame_u {
            Some(u) if u.iter().all(|u| u.is_finite()) => u.iter().map(|u| u * u).sum::<f64>().sqrt() / n,
            _ => sd.map_or(0.0, |sd| sd / n.sqrt()),
        };
        if !(ref_u_mm > 0.0 || vision_u_mm > 0.0) {
            return Err(CalibrationError::NoUncertainty { path, row, section });
        }
        points.push(CalibrationPoint {
            section,
            row,
            vision_mm: mean,
            vision_u_mm,
            n_frames: values.len(),
            ref_mm: cut.width_mm,
            ref_u_mm,
        });
    }
    Ok(points)
}

/// The rows of a run measured with `applied` as they were before it: widths and filtered
/// widths through its inverse, uncertainties back to the uncalibrated measurement's scale.
/// A calibration then fits the whole correction, not one on top of the old.
pub fn uncalibrated(rows: &mut [WidthRow], applied: &WidthCalibration) {
    if applied.is_identity() {
        return;
    }
    for r in rows {
        if let (Some(w), Some(u)) = (r.width_mm, r.width_u_mm) {
            // `measure` keeps u at the measurement's own scale (width_mm / width_px).
            let raw = applied.invert(w);
            r.width_u_mm = Some(if w != 0.0 { u * raw / w } else { u / applied.scale });
        }
        r.width_mm = r.width_mm.map(|w| applied.invert(w));
        r.width_filtered_mm = r.width_filtered_mm.map(|w| applied.invert(w));
    }
}

/// Fits `model` to the cuts and leaves each out in turn. `macro_path` names the reference
/// table in errors.
///
/// # Errors
/// [`CalibrationError::TooFewCuts`] with fewer than `p + 1` cuts;
/// [`CalibrationError::NoSpread`] for the affine model when the cuts (or the cuts but one)
/// share one vision width.
pub fn calibrate(
    points: Vec<CalibrationPoint>,
    model: CalibrationModel,
    macro_path: &Path,
) -> Result<Calibration, CalibrationError> {
    let p = model.parameters();
    if points.len() < p + 1 {
        return Err(CalibrationError::TooFewCuts {
            path: macro_path.to_path_buf(),
            model: model.name(),
            params: p,
            have: points.len(),
            need: p + 1,
        });
    }
    let fit = fit(&points, model, macro_path)?;
    let mut after_mm = Vec::with_capacity(points.len());
    for (i, left_out) in points.iter().enumerate() {
        let others: Vec<CalibrationPoint> =
            points.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, q)| q.clone()).collect();
        let fit = fit_points(&others, model).map_err(|spread| CalibrationError::NoSpread {
            path: macro_path.to_path_buf(),
            span_mm: spread.span_mm,
            limit_mm: spread.limit_mm,
            without: format!(" (leaving out cut {}, row {})", left_out.section, left_out.row),
        })?;
        after_mm.push(fit.calibration.apply(left_out.vision_mm) - left_out.ref_mm);
    }
    let before_mm: Vec<f64> = points.iter().map(|q| q.vision_mm - q.ref_mm).collect();
    let loo = LeaveOneOut { before: ErrorStats::of(&before_mm), after: ErrorStats::of(&after_mm), before_mm, after_mm };
    Ok(Calibration { points, fit, loo })
}

/// The weighted least-squares fit of `model` to `points` (module docs).
///
/// # Errors
/// [`CalibrationError::NoSpread`] for the affine model when every cut has the same vision width.
pub fn fit(
    points: &[CalibrationPoint],
    model: CalibrationModel,
    macro_path: &Path,
) -> Result<CalibrationFit, CalibrationError> {
    fit_points(points, model).map_err(|spread| CalibrationError::NoSpread {
        path: macro_path.to_path_buf(),
        span_mm: spread.span_mm,
        limit_mm: spread.limit_mm,
        without: String::new(),
    })
}

/// How far apart the cuts' vision widths are, against what an affine fit needs.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Spread {
    /// Largest minus smallest vision width, mm.
    span_mm: f64,
    /// 4 σ of the least certain cut, mm: the span an affine fit needs to exceed.
    limit_mm: f64,
}

impl Spread {
    fn of(points: &[CalibrationPoint]) -> Spread {
        let widths = points.iter().map(|q| q.vision_mm);
        let span_mm = widths.clone().fold(f64::NEG_INFINITY, f64::max) - widths.fold(f64::INFINITY, f64::min);
        let sigma = points.iter().map(|q| (q.ref_u_mm.powi(2) + q.vision_u_mm.powi(2)).sqrt()).fold(0.0, f64::max);
        Spread { span_mm, limit_mm: 4.0 * sigma }
    }

    /// Whether scale and offset can be told apart (false for NaN widths too).
    fn enough(&self) -> bool {
        self.span_mm > self.limit_mm
    }
}

/// One weighted solve: the parameters (without uncertainties) and their covariance from the
/// stated uncertainties.
struct Solved {
    calibration: WidthCalibration,
    covariance: [[f64; 2]; 2],
}

/// [`fit`]; the error is the span of the vision widths and its limit when the affine model
/// cannot tell scale from offset.
fn fit_points(points: &[CalibrationPoint], model: CalibrationModel) -> Result<CalibrationFit, Spread> {
    let spread = Spread::of(points);
    if model == CalibrationModel::Affine && !spread.enough() {
        return Err(spread);
    }
    // 1. A first pass with the vision errors at scale 1, then one with the fitted scale.
    let first = solve(points, model, 1.0)?;
    let Solved { calibration, covariance: cov } = solve(points, model, first.calibration.scale)?;
    // 2. χ² and the degrees of freedom at the solution.
    let sigma2 = |q: &CalibrationPoint| q.ref_u_mm.powi(2) + (calibration.scale * q.vision_u_mm).powi(2);
    let residuals_mm: Vec<f64> = points.iter().map(|q| calibration.apply(q.vision_mm) - q.ref_mm).collect();
    let chi_square: f64 = points.iter().zip(&residuals_mm).map(|(q, r)| r * r / sigma2(q)).sum();
    let dof = points.len().saturating_sub(model.parameters());
    // 3. The covariance scaled up when the scatter exceeds the stated uncertainties.
    let reduced = (dof > 0).then(|| chi_square / dof as f64);
    let (basis, factor) = match reduced {
        Some(r) if r > 1.0 => (CovarianceBasis::ScaledByReducedChiSquare(r), r),
        _ => (CovarianceBasis::Stated, 1.0),
    };
    let covariance = cov.map(|row| row.map(|c| c * factor));
    let calibration =
        WidthCalibration { scale_u: covariance[0][0].sqrt(), offset_u_mm: covariance[1][1].sqrt(), ..calibration };
    Ok(CalibrationFit { model, calibration, covariance, chi_square, dof, basis, residuals_mm })
}

/// One weighted solve with the vision errors seen through `scale`: the parameters (as a
/// calibration without uncertainties) and their covariance from the stated uncertainties.
fn solve(points: &[CalibrationPoint], model: CalibrationModel, scale: f64) -> Result<Solved, Spread> {
    let p = model.parameters();
    let n = points.len();
    // Whitened design matrix and target: each row divided by σᵢ.
    let mut a = DMatrix::<f64>::zeros(n, p);
    let mut y = DVector::<f64>::zeros(n);
    for (i, q) in points.iter().enumerate() {
        let sigma = (q.ref_u_mm.powi(2) + (scale * q.vision_u_mm).powi(2)).sqrt();
        match model {
            CalibrationModel::Offset => {
                a[(i, 0)] = 1.0 / sigma;
                y[i] = (q.ref_mm - q.vision_mm) / sigma;
            }
            CalibrationModel::Scale => {
                a[(i, 0)] = q.vision_mm / sigma;
                y[i] = q.ref_mm / sigma;
            }
            CalibrationModel::Affine => {
                a[(i, 0)] = q.vision_mm / sigma;
                a[(i, 1)] = 1.0 / sigma;
                y[i] = q.ref_mm / sigma;
            }
        }
    }
    let shared = Spread::of(points);
    let svd = a.clone().svd(true, true);
    let largest = svd.singular_values.max();
    // No singular value, or one this far below the largest: the columns are (numerically)
    // dependent.
    let independent = largest > 0.0 && svd.singular_values.min() > 1e-9 * largest;
    if !independent {
        return Err(shared);
    }
    let beta = svd.solve(&y, 0.0).map_err(|_| shared)?;
    let normal = a.transpose() * &a;
    let inv = normal.try_inverse().ok_or(shared)?;
    let (scale, offset_mm, covariance) = match model {
        CalibrationModel::Offset => (1.0, beta[0], [[0.0, 0.0], [0.0, inv[(0, 0)]]]),
        CalibrationModel::Scale => (beta[0], 0.0, [[inv[(0, 0)], 0.0], [0.0, 0.0]]),
        CalibrationModel::Affine => (beta[0], beta[1], [[inv[(0, 0)], inv[(0, 1)]], [inv[(1, 0)], inv[(1, 1)]]]),
    };
    Ok(Solved { calibration: WidthCalibration { scale, offset_mm, ..WidthCalibration::default() }, covariance })
}

/// The lens-to-substrate distance that makes a scale calibration 1, mm: the pinhole model's
/// widths on the substrate grow as `z_c` (`mm_per_px = ρ·z_c / f`), so the widths `scale`
/// times too small come from a `z_c` `scale` times too short. Only for a camera looking
/// straight down at the substrate (no placement), and only from a scale fit.
pub fn distance_for_unit_scale_mm(distance_mm: f64, scale: f64) -> f64 {
    distance_mm * scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn point(k: usize, vision: f64, reference: f64, u_vis: f64, u_ref: f64) -> CalibrationPoint {
        CalibrationPoint {
            section: format!("S{k}"),
            row: k + 1,
            vision_mm: vision,
            vision_u_mm: u_vis,
            n_frames: 5,
            ref_mm: reference,
            ref_u_mm: u_ref,
        }
    }

    /// The naive reference: the 2×2 normal equations of the weighted straight line, solved by
    /// hand from the weighted sums (and the 1-parameter cases by their closed forms), with the
    /// weights of the given scale.
    fn naive(points: &[CalibrationPoint], model: CalibrationModel, scale: f64) -> (f64, f64, f64, f64) {
        let w: Vec<f64> = points.iter().map(|q| 1.0 / (q.ref_u_mm.powi(2) + (scale * q.vision_u_mm).powi(2))).collect();
        let (mut sw, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (q, w) in points.iter().zip(&w) {
            sw += w;
            sx += w * q.vision_mm;
            sy += w * q.ref_mm;
            sxx += w * q.vision_mm * q.vision_mm;
            sxy += w * q.vision_mm * q.ref_mm;
        }
        match model {
            CalibrationModel::Offset => ((sy - sx) / sw, 1.0, 0.0, 1.0 / sw),
            CalibrationModel::Scale => (0.0, sxy / sxx, 1.0 / sxx, 0.0),
            CalibrationModel::Affine => {
                let det = sw * sxx - sx * sx;
                let s = (sw * sxy - sx * sy) / det;
                let o = (sxx * sy - sx * sxy) / det;
                (o, s, sw / det, sxx / det)
            }
        }
    }

    #[test]
    fn recovers_a_known_line_exactly() {
        let points: Vec<CalibrationPoint> = (0..5)
            .map(|k| point(k, 5.0 + k as f64 * 0.5, 1.03 * (5.0 + k as f64 * 0.5) + 0.025, 0.002, 0.01))
            .collect();
        let cal = calibrate(points, CalibrationModel::Affine, Path::new("m.csv")).unwrap();
        assert!((cal.fit.calibration.scale - 1.03).abs() < 1e-10);
        assert!((cal.fit.calibration.offset_mm - 0.025).abs() < 1e-9);
        assert!(cal.loo.after.max_abs_mm < 1e-9);
        assert!((cal.loo.before.max_abs_mm - (0.03 * 7.0 + 0.025)).abs() < 1e-9);
        assert_eq!(cal.fit.basis, CovarianceBasis::Stated, "no scatter: the stated uncertainties");
        assert!(cal.fit.calibration.scale_u > 0.0 && cal.fit.calibration.offset_u_mm > 0.0);
    }

    #[test]
    fn too_few_cuts_name_the_file() {
        let points = vec![point(0, 6.0, 6.1, 0.01, 0.01), point(1, 7.0, 7.1, 0.01, 0.01)];
        let e = calibrate(points.clone(), CalibrationModel::Affine, Path::new("cuts.csv")).unwrap_err().to_string();
        assert!(e.contains("cuts.csv") && e.contains("needs at least 3"), "{e}");
        assert!(calibrate(points, CalibrationModel::Offset, Path::new("cuts.csv")).is_ok());
    }

    #[test]
    fn one_width_has_no_affine_fit() {
        let points: Vec<CalibrationPoint> = (0..4).map(|k| point(k, 6.0, 6.1 + 0.01 * k as f64, 0.01, 0.01)).collect();
        let e = calibrate(points.clone(), CalibrationModel::Affine, Path::new("m.csv")).unwrap_err().to_string();
        assert!(e.contains("different widths") && e.contains("m.csv"), "{e}");
        assert!(calibrate(points, CalibrationModel::Offset, Path::new("m.csv")).is_ok());
    }

    #[test]
    fn scatter_beyond_the_uncertainties_scales_the_covariance() {
        let offsets = [0.05, -0.05, 0.04, -0.06, 0.02];
        let points: Vec<CalibrationPoint> =
            (0..5).map(|k| point(k, 5.0 + k as f64, 5.0 + k as f64 + offsets[k], 0.001, 0.001)).collect();
        let fit = fit(&points, CalibrationModel::Offset, Path::new("m.csv")).unwrap();
        let CovarianceBasis::ScaledByReducedChiSquare(r) = fit.basis else { panic!("{:?}", fit.basis) };
        // The offset's u is then the standard error of the mean offset.
        let mean = offsets.iter().sum::<f64>() / 5.0;
        let sd = (offsets.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / 4.0).sqrt();
        assert!(
            (fit.calibration.offset_u_mm - sd / 5f64.sqrt()).abs() < 1e-4,
            "{} vs {}",
            fit.calibration.offset_u_mm,
            sd
        );
        assert!(r > 100.0);
    }

    proptest! {
        #[test]
        fn agrees_with_the_normal_equations(
            rows in proptest::collection::vec((3.0f64..10.0, -0.3f64..0.3, 0.0005f64..0.05, 0.001f64..0.05), 3..12),
            s_true in 0.9f64..1.1,
            model in 0usize..3,
        ) {
            let model = [CalibrationModel::Offset, CalibrationModel::Scale, CalibrationModel::Affine][model];
            let points: Vec<CalibrationPoint> = rows
                .iter()
                .enumerate()
                .map(|(k, &(v, noise, uv, ur))| point(k, v, s_true * v + 0.03 + noise, uv, ur))
                .collect();
            let spread = points.iter().map(|q| q.vision_mm).fold(f64::NEG_INFINITY, f64::max)
                - points.iter().map(|q| q.vision_mm).fold(f64::INFINITY, f64::min);
            prop_assume!(spread > 0.1);
            let fit = match fit(&points, model, Path::new("m.csv")) {
                Ok(fit) => fit,
                Err(e) => {
                    // Only the affine model refuses, and only cuts within 4 σ of one another.
                    prop_assert!(model == CalibrationModel::Affine && !Spread::of(&points).enough(), "{e}");
                    return Ok(());
                }
            };
            // The naive solve at the scale the fit's second pass weighed with.
            let (_, s1, _, _) = naive(&points, model, 1.0);
            let (o, s, var_s, var_o) = naive(&points, model, s1);
            prop_assert!((fit.calibration.scale - s).abs() < 1e-8, "scale {} vs {}", fit.calibration.scale, s);
            prop_assert!((fit.calibration.offset_mm - o).abs() < 1e-7, "offset {} vs {}", fit.calibration.offset_mm, o);
            let factor = match fit.basis { CovarianceBasis::ScaledByReducedChiSquare(r) => r, CovarianceBasis::Stated => 1.0 };
            prop_assert!((fit.calibration.scale_u - (var_s * factor).sqrt()).abs() < 1e-8);
            prop_assert!((fit.calibration.offset_u_mm - (var_o * factor).sqrt()).abs() < 1e-7);
            // χ² as the residuals weighed at the fitted scale.
            let chi: f64 = points.iter().map(|q| {
                let r = s * q.vision_mm + o - q.ref_mm;
                r * r / (q.ref_u_mm.powi(2) + (s * q.vision_u_mm).powi(2))
            }).sum();
            prop_assert!((fit.chi_square - chi).abs() <= 1e-6 * chi.max(1.0), "χ² {} vs {}", fit.chi_square, chi);
        }

        #[test]
        fn leave_one_out_is_the_fit_of_the_others(
            rows in proptest::collection::vec((3.0f64..10.0, -0.2f64..0.2), 4..9),
            left in 0usize..4,
        ) {
            let points: Vec<CalibrationPoint> =
                rows.iter().enumerate().map(|(k, &(v, e))| point(k, v, 1.02 * v + e, 0.003, 0.01)).collect();
            let spread = points.iter().map(|q| q.vision_mm).fold(f64::NEG_INFINITY, f64::max)
                - points.iter().map(|q| q.vision_mm).fold(f64::INFINITY, f64::min);
            prop_assume!(spread > 0.5);
            let Ok(cal) = calibrate(points.clone(), CalibrationModel::Affine, Path::new("m.csv")) else {
                return Err(TestCaseError::reject("the others share one width"));
            };
            let others: Vec<CalibrationPoint> = points.iter().enumerate().filter(|(k, _)| *k != left).map(|(_, q)| q.clone()).collect();
            let (_, s1, _, _) = naive(&others, CalibrationModel::Affine, 1.0);
            let (o, s, _, _) = naive(&others, CalibrationModel::Affine, s1);
            let q = &points[left];
            prop_assert!((cal.loo.after_mm[left] - (s * q.vision_mm + o - q.ref_mm)).abs() < 1e-7);
            prop_assert!((cal.loo.before_mm[left] - (q.vision_mm - q.ref_mm)).abs() < 1e-12);
        }
    }
}
