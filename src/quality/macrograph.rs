//! Vision widths against macrograph cuts (sections 6.2, 7.2): for each cut, the filtered width
//! of the valid frames within `window_mm` of it along the bead.
//!
//! `MACRO.csv`: `section,width_mm` and `time_s` (frame clock) or `distance_mm` (along the bead
//! from its start, the first valid frame). Frame distances come from the TCP path in
//! `placement.csv` when given, else from a travel speed.

use std::path::Path;

use serde::Serialize;

use super::QualityError;
use crate::kinematics::placement::PlacementRow;
use crate::recording::WidthRow;

/// Where a cut is.
#[derive(Clone, Debug, PartialEq)]
pub enum CutPosition {
    /// Capture time, s.
    Time(f64),
    /// Along the bead from its start, mm.
    Distance(f64),
}

/// One macrograph cut.
#[derive(Clone, Debug, PartialEq)]
pub struct MacroCut {
    /// Section label.
    pub section: String,
    /// Width measured on the cut, mm.
    pub width_mm: f64,
    /// Where it is.
    pub at: CutPosition,
}

/// One row of `comparison.csv` (column names are a contract).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct ComparisonRow {
    /// Section label.
    pub section: String,
    /// Macrograph width, mm.
    pub ref_width_mm: f64,
    /// Mean filtered vision width around the cut, mm.
    pub vision_width_mm: Option<f64>,
    /// Its sample standard deviation, mm.
    pub vision_std_mm: Option<f64>,
    /// Valid frames used.
    pub n_frames: usize,
    /// `vision − ref`, mm.
    pub error_mm: Option<f64>,
    /// `100·error / ref`, %.
    pub error_pct: Option<f64>,
    /// When the cut's place passed under C0 (the frame nearest it), s; after the contract
    /// columns, for the report.
    #[serde(default)]
    pub time_s: Option<f64>,
}

/// Summary over the cuts that have vision widths.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ComparisonSummary {
    /// Mean |error|, mm.
    pub mean_abs_error_mm: Option<f64>,
    /// Largest |error|, mm, and its section.
    pub largest_error: Option<(String, f64)>,
    /// Mean |error| in %.
    pub mean_abs_error_pct: Option<f64>,
    /// Cuts without valid frames in their window.
    pub without_frames: usize,
    /// Cuts no frame matches, each with why: a time outside the recording or farther than a
    /// frame period from every frame, a distance farther than half the window from every
    /// frame. They get no vision width.
    pub unmatched: Vec<UnmatchedCut>,
}

/// A cut that no frame of the recording matches.
#[derive(Clone, Debug, PartialEq)]
pub struct UnmatchedCut {
    /// Its section.
    pub section: String,
    /// Why, e.g. `time_s 10 is outside the recording (0 to 0.35 s)`.
    pub why: String,
}

/// The recording's typical frame period, s: the median of the intervals between rows.
fn frame_period_s(width: &[WidthRow]) -> Option<f64> {
    let mut gaps: Vec<f64> = width.windows(2).map(|w| w[1].time_s - w[0].time_s).filter(|g| *g > 0.0).collect();
    gaps.sort_by(f64::total_cmp);
    gaps.get(gaps.len() / 2).copied()
}

/// Reads `MACRO.csv`.
///
/// # Errors
/// [`QualityError`] naming the file, and the row and column where there is one.
pub fn read_macro(path: &Path) -> Result<Vec<MacroCut>, QualityError> {
    cuts_of(crate::base::table::Table::open(path, "macrograph cuts")?, path)
}

/// [`read_macro`] from any reader; `path` only names the source in errors.
///
/// # Errors
/// As [`read_macro`].
pub fn read_macro_from(reader: impl std::io::Read + 'static, path: &Path) -> Result<Vec<MacroCut>, QualityError> {
    cuts_of(crate::base::table::Table::from_reader(reader, path)?, path)
}

/// The cuts of an open `MACRO.csv` table.
fn cuts_of(mut table: crate::base::table::Table, path: &Path) -> Result<Vec<MacroCut>, QualityError> {
    let (Some(cs), Some(cw)) = (table.column("section"), table.column("width_mm")) else {
        return Err(QualityError::MacroColumns { path: path.to_path_buf(), has: table.header() });
    };
    let (ct, cd) = (table.column("time_s"), table.column("distance_mm"));
    if ct.is_none() && cd.is_none() {
        return Err(QualityError::MacroPositionColumn { path: path.to_path_buf() });
    }
    let mut cuts = Vec::new();
    table.for_each_row(|row| -> Result<(), QualityError> {
        let width = row.required(cw, "width_mm")?;
        let distance = cd.map(|c| row.number(c, "distance_mm")).transpose()?.flatten();
        let time = ct.map(|c| row.number(c, "time_s")).transpose()?.flatten();
        use crate::base::check::{MAX_LENGTH_MM, MAX_TIME_S};
        let bounds = [
            ("width_mm", Some(width), MAX_LENGTH_MM, "mm"),
            ("distance_mm", distance, MAX_LENGTH_MM, "mm"),
            ("time_s", time, MAX_TIME_S, "seconds"),
        ];
        for (column, value, limit, what) in bounds {
            if let Some(value) = value {
                row.bounded(column, value, limit, what)?;
            }
        }
        let at = match (distance, time) {
            (Some(d), _) => CutPosition::Distance(d),
            (None, Some(t)) => CutPosition::Time(t),
            (None, None) => return Err(QualityError::CutWithoutPosition { path: path.to_path_buf(), row: row.row }),
        };
        cuts.push(MacroCut { section: row.text(cs).to_string(), width_mm: width, at });
        Ok(())
    })?;
    Ok(cuts)
}

/// Distance along the bead of every frame, mm, from the first valid frame: along the TCP path
/// of `placement` when given (frames without a TCP get none), else `speed_mm_s × Δt`.
pub fn frame_distances(
    width: &[WidthRow],
    placement: Option<&[PlacementRow]>,
    speed_mm_s: Option<f64>,
) -> Vec<Option<f64>> {
    let Some(start) = width.iter().position(|r| r.valid == 1) else { return vec![None; width.len()] };
    if let Some(place) = placement {
        let tcp = |i: usize| -> Option<[f64; 3]> {
            let r = place.get(i)?;
            Some([r.tcp_x_mm?, r.tcp_y_mm?, r.tcp_z_mm?])
        };
        let mut out = vec![None; width.len()];
        let mut acc = 0.0;
        let mut last = tcp(start);
        out[start] = last.map(|_| 0.0);
        for (i, o) in out.iter_mut().enumerate().skip(start + 1) {
            if let (Some(a), Some(b)) = (last, tcp(i)) {
                acc += ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
                *o = Some(acc);
            }
            if let Some(b) = tcp(i) {
                last = Some(b);
            }
        }
        // Before the start: backwards, negative.
        let mut acc = 0.0;
        let mut last = tcp(start);
        for i in (0..start).rev() {
            if let (Some(a), Some(b)) = (last, tcp(i)) {
                acc -= ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
                out[i] = Some(acc);
                last = Some(b);
            }
        }
        return out;
    }
    let t0 = width[start].time_s;
    width.iter().map(|r| speed_mm_s.map(|v| v * (r.time_s - t0))).collect()
}

/// Which frames a cut takes: the valid frames with a filtered width within `window_mm / 2` of
/// it along the bead (indices into the width rows), its time, and why it is not matched when
/// no frame is near it.
#[derive(Clone, Debug, PartialEq)]
pub struct CutMatch {
    /// Indices of the frames averaged for the cut, in order.
    pub frames: Vec<usize>,
    /// When the cut's place passed under C0 (the frame nearest it), s.
    pub time_s: Option<f64>,
    /// Why no frame matches the cut, e.g. `time_s 10 is outside the recording (0 to 0.35 s)`.
    pub why: Option<String>,
}

/// The frames of each cut: those valid frames with a filtered width within `window_mm / 2`
/// of it. A cut given by time is placed at the distance of the frame nearest that time.
pub fn match_cuts(width: &[WidthRow], distances: &[Option<f64>], cuts: &[MacroCut], window_mm: f64) -> Vec<CutMatch> {
    let period = frame_period_s(width).unwrap_or(0.0);
    let (first_s, last_s) = (width.first().map_or(0.0, |r| r.time_s), width.last().map_or(0.0, |r| r.time_s));
    let mut out = Vec::with_capacity(cuts.len());
    for cut in cuts {
        let mut why = None;
        let at = match cut.at {
            CutPosition::Distance(d) => {
                let nearest = distances.iter().flatten().map(|f| (f - d).abs()).min_by(f64::total_cmp);
                if !nearest.is_some_and(|g| g <= window_mm / 2.0) {
                    why = Some(format!("distance_mm {d} is farther than {} mm from every frame", window_mm / 2.0));
                }
                Some(d)
            }
            CutPosition::Time(t) => {
                let nearest = width
                    .iter()
                    .zip(distances)
                    .filter_map(|(r, d)| d.map(|d| ((r.time_s - t).abs(), d)))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                match nearest {
                    _ if t < first_s - period || t > last_s + period => {
                        why = Some(format!("time_s {t} is outside the recording ({first_s} to {last_s} s)"));
                        None
                    }
                    Some((gap, d)) if gap <= period.max(1e-9) => Some(d),
                    Some((gap, _)) => {
                        why = Some(format!(
                            "time_s {t} is {gap:.3} s from the nearest placed frame, over a frame period"
                        ));
                        None
                    }
                    None => {
                        why = Some(format!("time_s {t}: no frame has a distance along the bead"));
                        None
                    }
                }
            }
        };
        let frames: Vec<usize> = match at {
            Some(at) => width
                .iter()
                .zip(distances)
                .enumerate()
                .filter(|(_, (r, d))| {
                    r.valid == 1
                        && r.width_filtered_mm.is_some()
                        && d.is_some_and(|d| (d - at).abs() <= window_mm / 2.0)
                })
                .map(|(i, _)| i)
                .collect(),
            None => Vec::new(),
        };
        let time_s = match cut.at {
            CutPosition::Time(t) => Some(t),
            CutPosition::Distance(_) => at.and_then(|at| {
                width
                    .iter()
                    .zip(distances)
                    .filter_map(|(r, d)| d.map(|d| ((d - at).abs(), r.time_s)))
                    .filter(|(gap, _)| *gap <= window_mm / 2.0)
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, t)| t)
            }),
        };
        out.push(CutMatch { frames, time_s, why });
    }
    out
}

/// Compares each cut with the filtered widths of the valid frames within `window_mm / 2` of it
/// ([`match_cuts`]).
pub fn compare(
    width: &[WidthRow],
    distances: &[Option<f64>],
    cuts: &[MacroCut],
    window_mm: f64,
) -> (Vec<ComparisonRow>, ComparisonSummary) {
    let mut rows = Vec::with_capacity(cuts.len());
    let mut unmatched = Vec::new();
    for (cut, matched) in cuts.iter().zip(match_cuts(width, distances, cuts, window_mm)) {
        if let Some(why) = matched.why {
            unmatched.push(UnmatchedCut { section: cut.section.clone(), why });
        }
        let values: Vec<f64> = matched.frames.iter().filter_map(|&i| width[i].width_filtered_mm).collect();
        let n = values.len();
        let (mean, std) = crate::base::stats::mean_std(&values);
        let error = mean.map(|m| m - cut.width_mm);
        rows.push(ComparisonRow {
            section: cut.section.clone(),
            ref_width_mm: cut.width_mm,
            vision_width_mm: mean,
            vision_std_mm: std,
            n_frames: n,
            error_mm: error,
            error_pct: error.map(|e| 100.0 * e / cut.width_mm),
            time_s: matched.time_s,
        });
    }
    let with: Vec<&ComparisonRow> = rows.iter().filter(|r| r.error_mm.is_some()).collect();
    let k = with.len() as f64;
    let summary = ComparisonSummary {
        mean_abs_error_mm: (k > 0.0).then(|| with.iter().filter_map(|r| r.error_mm).map(f64::abs).sum::<f64>() / k),
        largest_error: with
            .iter()
            .filter_map(|r| r.error_mm.map(|e| (r.section.clone(), e)))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())),
        mean_abs_error_pct: (k > 0.0).then(|| with.iter().filter_map(|r| r.error_pct).map(f64::abs).sum::<f64>() / k),
        without_frames: rows.len() - with.len(),
        unmatched,
    };
    (rows, summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn width_row(frame: usize, t: f64, valid: u8, w: f64) -> WidthRow {
        WidthRow {
            frame,
            file: String::new(),
            time_s: t,
            valid,
            width_px: None,
            width_mm: Some(w),
            center_u: None,
            center_v: None,
            width_filtered_mm: Some(w),
            reason: None,
            bead: 1,
            width_u_mm: None,
            center_u_px: None,
        }
    }

    #[test]
    fn cuts_take_the_frames_in_their_window() {
        // 10 mm/s, one frame every 0.1 s (1 mm); widths 6.0 then 7.0 from 20 mm on.
        let rows: Vec<WidthRow> =
            (0..50).map(|i| width_row(i, i as f64 * 0.1, u8::from(i >= 2), if i >= 22 { 7.0 } else { 6.0 })).collect();
        let d = frame_distances(&rows, None, Some(10.0));
        assert_eq!(d[2], Some(0.0));
        assert!((d[12].unwrap() - 10.0).abs() < 1e-9);
        let cuts = vec![
            MacroCut { section: "A".into(), width_mm: 6.1, at: CutPosition::Distance(10.0) },
            MacroCut { section: "B".into(), width_mm: 7.0, at: CutPosition::Time(3.5) },
            MacroCut { section: "C".into(), width_mm: 7.0, at: CutPosition::Distance(500.0) },
        ];
        let (out, s) = compare(&rows, &d, &cuts, 2.0);
        assert_eq!(out[0].n_frames, 3, "9, 10 and 11 mm");
        assert!((out[0].vision_width_mm.unwrap() - 6.0).abs() < 1e-12);
        assert!((out[0].error_mm.unwrap() + 0.1).abs() < 1e-9);
        assert!((out[0].error_pct.unwrap() + 100.0 * 0.1 / 6.1).abs() < 1e-9);
        assert!((out[1].vision_width_mm.unwrap() - 7.0).abs() < 1e-12 && out[1].vision_std_mm == Some(0.0));
        assert_eq!(out[2].n_frames, 0);
        assert_eq!(s.without_frames, 1);
        assert_eq!(s.largest_error.as_ref().unwrap().0, "A");
        assert!((s.mean_abs_error_mm.unwrap() - 0.05).abs() < 1e-9);
    }

    #[test]
    fn cuts_outside_the_recording_are_unmatched() {
        let rows: Vec<WidthRow> = (0..8).map(|i| width_row(i, i as f64 * 0.05, 1, 6.0)).collect();
        let d = frame_distances(&rows, None, Some(10.0));
        let cut = |s: &str, t: f64| MacroCut { section: s.into(), width_mm: 6.0, at: CutPosition::Time(t) };
        let (out, s) = compare(&rows, &d, &[cut("early", -1.0), cut("late", 10.0), cut("in", 0.2)], 2.0);
        assert_eq!((out[0].n_frames, out[1].n_frames), (0, 0));
        assert!(out[2].n_frames > 0);
        let named: Vec<&str> = s.unmatched.iter().map(|u| u.section.as_str()).collect();
        assert_eq!(named, ["early", "late"]);
        assert!(s.unmatched[1].why.contains("outside the recording"), "{:?}", s.unmatched);
    }
}
