//! Accuracy of a run against ground truth (the synthetic generator's `truth.csv`).

use crate::base::stats::quantile;
use crate::recording::WidthRow;
use crate::synth::TruthRow;

/// How a run compares with the truth.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyReport {
    /// Frames the truth calls measurable.
    pub measurable: usize,
    /// Of those, rows with `valid = 1`.
    pub valid_measurable: usize,
    /// Frames the truth calls unmeasurable (short-circuit flashes).
    pub unmeasurable: usize,
    /// Of those, rows with `valid = 0`.
    pub rejected_unmeasurable: usize,
    /// Median |width error| over valid measurable frames, px.
    pub median_abs_error_px: f64,
    /// 95th percentile of |width error|, px.
    pub p95_abs_error_px: f64,
    /// Largest |width error|, px.
    pub max_abs_error_px: f64,
    /// Mean signed width error (measured − truth), px.
    pub mean_error_px: f64,
    /// Median signed width error (measured − truth), px: the bias of the edges.
    pub median_error_px: f64,
    /// Median distance between measured and true centerline point, px.
    pub median_center_error_px: f64,
    /// Share of the valid measurable frames with an uncertainty whose |width error| is within
    /// twice the row's `width_u_mm` (NaN when no row carries one).
    pub coverage_2u: f64,
    /// Median of `width_u_mm` over those frames, px.
    pub median_u_px: f64,
}

impl AccuracyReport {
    /// Share of measurable frames that are valid, 0 to 1.
    pub fn valid_share(&self) -> f64 {
        self.valid_measurable as f64 / self.measurable.max(1) as f64
    }

    /// Share of unmeasurable frames rejected, 0 to 1 (1 when there are none).
    pub fn rejected_share(&self) -> f64 {
        if self.unmeasurable == 0 {
            1.0
        } else {
            self.rejected_unmeasurable as f64 / self.unmeasurable as f64
        }
    }
}

/// Compares rows with truth, matched by frame index.
pub fn compare(rows: &[WidthRow], truth: &[TruthRow]) -> AccuracyReport {
    let mut errors = Vec::new();
    let mut signed_errors = Vec::new();
    let mut center_errors = Vec::new();
    let (mut covered, mut with_u) = (0usize, Vec::new());
    let (mut measurable, mut valid_measurable, mut unmeasurable, mut rejected) = (0, 0, 0, 0);
    for t in truth {
        let Some(row) = rows.get(t.frame).filter(|r| r.frame == t.frame) else {
            continue;
        };
        if t.measurable == 1 {
            measurable += 1;
            if row.valid == 1 {
                valid_measurable += 1;
                if let Some(w) = row.width_px {
                    errors.push((w - t.width_px).abs());
                    signed_errors.push(w - t.width_px);
                    if let Some(u_px) = row_u_px(row) {
                        covered += usize::from((w - t.width_px).abs() <= 2.0 * u_px);
                        with_u.push(u_px);
                    }
                }
                if let (Some(u), Some(v)) = (row.center_u, row.center_v) {
                    center_errors.push((u - t.center_u).hypot(v - t.center_v));
                }
            }
        } else {
            unmeasurable += 1;
            if row.valid == 0 {
                rejected += 1;
            }
        }
    }
    let n = errors.len();
    errors.sort_by(f64::total_cmp);
    center_errors.sort_by(f64::total_cmp);
    // Summed in frame order, before sorting.
    let signed: f64 = signed_errors.iter().sum();
    signed_errors.sort_by(f64::total_cmp);
    let coverage_2u = if with_u.is_empty() { f64::NAN } else { covered as f64 / with_u.len() as f64 };
    with_u.sort_by(f64::total_cmp);
    AccuracyReport {
        measurable,
        valid_measurable,
        unmeasurable,
        rejected_unmeasurable: rejected,
        median_abs_error_px: quantile(&errors, 0.5),
        p95_abs_error_px: quantile(&errors, 0.95),
        max_abs_error_px: errors.last().copied().unwrap_or(f64::NAN),
        mean_error_px: if n > 0 { signed / n as f64 } else { f64::NAN },
        median_error_px: quantile(&signed_errors, 0.5),
        median_center_error_px: quantile(&center_errors, 0.5),
        coverage_2u,
        median_u_px: quantile(&with_u, 0.5),
    }
}

/// A row's width uncertainty in px: `width_u_mm` at the row's own px-to-mm scale.
fn row_u_px(row: &WidthRow) -> Option<f64> {
    let (u, scale) = (row.width_u_mm?, row.mm_per_px()?);
    (scale > 0.0 && u.is_finite()).then(|| u / scale)
}
