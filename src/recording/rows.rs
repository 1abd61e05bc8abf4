//! The rows a recording writes: `width.csv` (step 11 on each frame's outcome) and
//! `placement.csv` (the width row placed through the frame's kinematics).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::table::TableError;
use crate::io::source::FrameRef;
use crate::kinematics::joints::JointReason;
use crate::kinematics::placement::{FrameKinematics, PlacementModel, PlacementReason, PlacementRow, Polyline};
use crate::vision::filter::{MeasurementFilter, Verdict};
use crate::vision::{FrameAnalysis, Pipeline, Reason};

/// A run's `width.csv` row by row and, when given, its `placement.csv` beside it (the row of
/// the same frame, `None` past its end): memory does not grow with the recording.
///
/// # Errors
/// [`TableError`] naming the file and the row that cannot be read, or the `placement.csv`
/// row whose frame differs from `width.csv`'s.
pub fn read_side_by_side(
    width_csv: &Path,
    placement_csv: Option<&Path>,
    visit: &mut dyn FnMut(&WidthRow, Option<&PlacementRow>),
) -> Result<(), TableError> {
    let open = |path: &Path| {
        csv::Reader::from_path(path).map_err(|source| TableError::Open { what: None, path: path.to_path_buf(), source })
    };
    let mut width = open(width_csv)?;
    let mut placement = placement_csv.map(open).transpose()?;
    let mut placement_rows = placement.as_mut().map(|r| r.deserialize::<PlacementRow>());
    for (k, row) in width.deserialize::<WidthRow>().enumerate() {
        let row: WidthRow =
            row.map_err(|source| TableError::Record { path: width_csv.to_path_buf(), row: k + 1, source })?;
        let place = match (&mut placement_rows, placement_csv) {
            (Some(rows), Some(path)) => {
                let bad = |source| TableError::Record { path: path.to_path_buf(), row: k + 1, source };
                match rows.next() {
                    Some(p) => {
                        let p: PlacementRow = p.map_err(bad)?;
                        if p.frame != row.frame {
                            let why =
                                format!("frame {} where width.csv's row {} is frame {}", p.frame, k + 1, row.frame);
                            return Err(bad(csv::Error::from(std::io::Error::other(why))));
                        }
                        Some(p)
                    }
                    None => None,
                }
            }
            _ => None,
        };
        visit(&row, place.as_ref());
    }
    Ok(())
}

/// One row of `width.csv`. Column names and order are a contract (`docs/csv.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WidthRow {
    /// 0-based index in sorted order.
    pub frame: usize,
    /// Frame file name.
    pub file: String,
    /// Capture time, s.
    pub time_s: f64,
    /// 1 if measured and accepted by the filter, else 0.
    pub valid: u8,
    /// `|P1P2|`, px (empty without a measurement).
    pub width_px: Option<f64>,
    /// Width on the substrate, mm.
    pub width_mm: Option<f64>,
    /// Centerline point C, frame px.
    pub center_u: Option<f64>,
    /// Centerline point C, frame px.
    pub center_v: Option<f64>,
    /// Output of the measurement filter, mm (holds its last value over invalid frames; empty
    /// while the filter's warm-up holds it).
    pub width_filtered_mm: Option<f64>,
    /// Why the frame is not valid; empty when it is. `new_normal` marks a reading stored
    /// although an outlier, because the change was sustained.
    pub reason: Option<Reason>,
    /// Bead number in a layer recording (1-based), 0 between beads with the arc off.
    #[serde(default)]
    pub bead: usize,
    /// Standard uncertainty of `width_mm`, mm (empty without a measurement).
    #[serde(default)]
    pub width_u_mm: Option<f64>,
    /// Standard uncertainty of the centre C across the bead, px.
    #[serde(default)]
    pub center_u_px: Option<f64>,
}

impl WidthRow {
    /// The measurement's own scale, `width_mm / width_px` (mm per px on the substrate), where
    /// both are there: what turns this row's px uncertainties into mm.
    pub fn mm_per_px(&self) -> Option<f64> {
        let (w_px, w_mm) = (self.width_px?, self.width_mm?);
        (w_px > 0.0).then(|| w_mm / w_px)
    }

    /// The lateral correction that would bring a valid row's centre C onto C0, from the image
    /// alone (no joints), mm: C's offset from `c0_px` across `travel_direction_rad` (the image
    /// travel direction, 0 = +u, π/2 = +v), on the measuring direction `n = (sin φ, −cos φ)`
    /// (the bead's left as seen along travel, as displayed), negated and at the row's own
    /// scale ([`WidthRow::mm_per_px`]): positive means C lies right of C0 and must move left.
    /// `None` for a row that is not valid or has no centre.
    pub fn image_correction_mm(&self, c0_px: crate::base::grid::PointPx, travel_direction_rad: f64) -> Option<f64> {
        if self.valid != 1 {
            return None;
        }
        let (u, v, scale) = (self.center_u?, self.center_v?, self.mm_per_px()?);
        let (nx, ny) = (travel_direction_rad.sin(), -travel_direction_rad.cos());
        let across_px = (u - c0_px.x) * nx + (v - c0_px.y) * ny;
        Some(-across_px * scale)
    }

    /// Whether the row's reading went to the measurement filter: a finite width of the frame's
    /// own (a `one_edge` row's width is the filter's output, and the filter counts finite
    /// readings only).
    pub fn fed_the_filter(&self) -> bool {
        self.width_mm.is_some_and(f64::is_finite) && self.reason != Some(Reason::OneEdge)
    }

    /// `width_filtered_mm − width_nominal_mm`, mm, where both are there.
    pub fn width_error_mm(&self, width_nominal_mm: Option<f64>) -> Option<f64> {
        self.width_filtered_mm.zip(width_nominal_mm).map(|(w, nominal)| w - nominal)
    }
}

/// Step 11 on one frame's outcome: its row, and the filter's verdict when the frame had a
/// reading to give it.
pub fn filter_row(
    frame: &FrameRef,
    analysis: &FrameAnalysis,
    filter: &mut MeasurementFilter,
) -> (WidthRow, Option<Verdict>) {
    let mut row = WidthRow {
        frame: frame.index,
        file: frame.name.clone(),
        time_s: frame.time_s,
        valid: 0,
        width_px: None,
        width_mm: None,
        center_u: None,
        center_v: None,
        width_filtered_mm: None,
        reason: None,
        bead: 0,
        width_u_mm: None,
        center_u_px: None,
    };
    let mut verdict = None;
    match &analysis.outcome {
        Ok(m) => {
            row.width_px = Some(m.width_px);
            row.width_mm = Some(m.width_mm);
            row.width_u_mm = Some(m.width_u_mm());
            row.center_u_px = Some(m.center_u_px());
            row.center_u = Some(m.center.x);
            row.center_v = Some(m.center.y);
            let v = filter.push_weighted(m.width_mm, row.width_u_mm);
            verdict = Some(v);
            match v {
                Verdict::Valid | Verdict::Started => row.valid = 1,
                Verdict::NewNormal => {
                    row.valid = 1;
                    row.reason = Some(Reason::NewNormal);
                }
                Verdict::Outlier => row.reason = Some(Reason::Outlier),
                Verdict::Held => row.reason = Some(Reason::WarmUp),
            }
        }
        Err(reason) => row.reason = Some(reason.clone()),
    }
    row.width_filtered_mm = filter.output();
    (row, verdict)
}

/// The row of a frame read from its stronger edge and the filtered width (`m`, reason
/// `one_edge`): valid, its width the filter's own output, which it does not feed.
pub fn one_edge_row(frame: &FrameRef, m: &crate::vision::Measurement, filter: &MeasurementFilter) -> WidthRow {
    WidthRow {
        frame: frame.index,
        file: frame.name.clone(),
        time_s: frame.time_s,
        valid: 1,
        width_px: Some(m.width_px),
        width_mm: Some(m.width_mm),
        center_u: Some(m.center.x),
        center_v: Some(m.center.y),
        width_filtered_mm: filter.output(),
        reason: Some(Reason::OneEdge),
        bead: 0,
        width_u_mm: Some(m.width_u_mm()),
        center_u_px: Some(m.center_u_px()),
    }
}

/// The `placement.csv` row of a frame: its width row placed through its kinematics, its
/// correction back onto the path, and its width against `width_nominal_mm` (`[spec]`).
pub fn placement_row(
    model: &PlacementModel,
    planned_path: Option<&Polyline>,
    width: &WidthRow,
    kin: Result<FrameKinematics, JointReason>,
    pipeline: &Pipeline,
    width_nominal_mm: Option<f64>,
) -> PlacementRow {
    let mut row = PlacementRow {
        frame: width.frame,
        time_s: width.time_s,
        valid: 0,
        x_mm: None,
        y_mm: None,
        z_mm: None,
        tcp_x_mm: None,
        tcp_y_mm: None,
        tcp_z_mm: None,
        travel_speed_mm_s: None,
        manipulability: None,
        reason: None,
        deviation_mm: None,
        travel_direction_deg: None,
        est_x_mm: None,
        est_y_mm: None,
        center_u_mm: None,
        correction_mm: None,
        correction_u_mm: None,
        correction_tool_x_mm: None,
        correction_tool_y_mm: None,
        width_error_mm: width.width_error_mm(width_nominal_mm),
    };
    let kin = match kin {
        Ok(k) => k,
        Err(reason) => {
            row.reason = Some(PlacementReason::Joints(reason));
            return row;
        }
    };
    row.tcp_x_mm = Some(kin.tcp_mm.x);
    row.tcp_y_mm = Some(kin.tcp_mm.y);
    row.tcp_z_mm = Some(kin.tcp_mm.z);
    row.travel_speed_mm_s = kin.tcp_velocity_mm_s.map(|v| v.norm());
    row.manipulability = Some(kin.manipulability);
    row.travel_direction_deg = Some(kin.travel_direction_rad.unwrap_or(pipeline.travel_direction_rad).to_degrees());
    if width.valid != 1 {
        row.reason = Some(width.reason.clone().map_or(PlacementReason::NotValid, PlacementReason::Width));
        return row;
    }
    let (Some(u), Some(v)) = (width.center_u, width.center_v) else {
        row.reason = Some(PlacementReason::NoCenter);
        return row;
    };
    let Some(p) = model.locate(&kin, crate::base::grid::PointPx::new(u, v)) else {
        row.reason = Some(PlacementReason::RayMissesSubstrate);
        return row;
    };
    row.center_u_mm = width.center_u_px.zip(width.mm_per_px()).map(|(u, scale)| u * scale);
    row.x_mm = Some(p.x);
    row.y_mm = Some(p.y);
    row.z_mm = Some(p.z);
    let (path, window) = match planned_path {
        Some(path) => (path, None),
        None => (model.tcp_path(), Some(model.path_window(width.time_s))),
    };
    row.deviation_mm = path.deviation_mm(&p, &model.up(), window);
    row.correction_mm = row.deviation_mm.map(|d| -d);
    // The same correction as a vector (C back onto the path), in the tool's axes.
    if let Some((offset, _)) = path.offset_mm(&p, &model.up(), window) {
        let in_tool = kin.tool_rotation.inverse() * -offset;
        row.correction_tool_x_mm = Some(in_tool.x);
        row.correction_tool_y_mm = Some(in_tool.y);
    }
    row.correction_u_mm = row.correction_mm.and(row.center_u_mm);
    row.valid = 1;
    if width.reason == Some(Reason::NewNormal) {
        row.reason = Some(PlacementReason::Width(Reason::NewNormal));
    }
    row
}
