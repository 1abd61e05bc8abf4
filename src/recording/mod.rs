//! A whole recording through the pipeline: frames are decoded and measured in parallel
//! (rayon), a batch at a time, then filtered (step 11) and written in frame order. Memory
//! holds one batch of results and the frames the workers are decoding, however long the
//! recording.

use serde::{Deserialize, Serialize};

use crate::io::sink::overlay::OverlayWriter;
use crate::io::sink::RowSink;
use crate::io::source::{FrameRef, FrameSource};
use crate::io::SinkError;
use crate::kinematics::placement::{FrameKinematics, PlacementModel, PlacementRow, Polyline};
use crate::vision::filter::{MeasurementFilter, Verdict};
use crate::vision::{FrameAnalysis, Pipeline, Reason};

mod error;
pub use error::RunError;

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
    /// Output of the measurement filter, mm (holds its last value over invalid frames).
    pub width_filtered_mm: Option<f64>,
    /// Why the frame is not valid; empty when it is. `new_normal` marks a reading stored
    /// although an outlier, because the change was sustained.
    pub reason: String,
    /// Bead number in a layer recording (1-based), 0 between beads with the arc off.
    #[serde(default)]
    pub bead: usize,
}

/// Mean and standard deviation of the filtered width over one half of the recording.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HalfStats {
    /// Valid frames in this half.
    pub valid: usize,
    /// Mean of `width_filtered_mm`, mm.
    pub mean_mm: Option<f64>,
    /// Sample standard deviation of `width_filtered_mm`, mm.
    pub std_mm: Option<f64>,
}

/// What a run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Rows written.
    pub frames: usize,
    /// Rows with `valid = 1`.
    pub valid: usize,
    /// First and second half (by frame index), as Table 7.1 reports.
    pub halves: [HalfStats; 2],
    /// Count of each reason code (its part before `:`).
    pub reasons: std::collections::BTreeMap<String, usize>,
    /// One row per bead (`beads.csv`).
    pub beads: Vec<crate::layer::beads::BeadRow>,
    /// What `[layer] previous_bead_side` decided for each bead.
    pub sides: Vec<crate::layer::beads::SideDecision>,
    /// With placement: the step-over between adjacent beads (`layer.csv`).
    pub layer: Vec<crate::layer::beads::LayerRow>,
}

#[derive(Default, Clone, Copy)]
struct Welford {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Welford {
    fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    fn stats(&self) -> HalfStats {
        HalfStats {
            valid: self.n,
            mean_mm: (self.n > 0).then_some(self.mean),
            std_mm: (self.n > 1).then(|| (self.m2 / (self.n - 1) as f64).sqrt()),
        }
    }
}

/// Options of [`measure_recording`].
#[derive(Default)]
pub struct MeasureOptions<'a> {
    /// Frames decoded and measured together; 0 picks a size from the thread count.
    pub batch_size: usize,
    /// Writes overlays of some frames.
    pub overlay: Option<&'a OverlayWriter>,
    /// Places the frames in the robot's frame (joints given): the travel direction of each
    /// frame comes from the robot, and a [`PlacementRow`] per frame goes to `placement_sink`.
    pub placement: Option<&'a PlacementModel>,
    /// The planned path for `deviation_mm`; without it, the TCP path.
    pub planned_path: Option<&'a Polyline>,
    /// Runs the placement EKF over the placed centerline (`measure --ekf`).
    pub ekf: Option<&'a crate::estimation::ekf::EkfParams>,
    /// A wire-angle series: heading measurements for the EKF.
    pub wire_angles: Option<&'a crate::estimation::wire::WireAngles>,
    /// How beads are told apart (default: `[layer]` defaults).
    pub layer: Option<&'a crate::layer::beads::LayerParams>,
}

/// Measures every frame of `source` and writes one row per frame to `sink`, in order.
/// `progress` is called with the number of frames done after each batch.
///
/// # Errors
/// [`RunError`] when the source or the sink fails; bad frames are rows, not errors.
pub fn measure_recording(
    source: &mut dyn FrameSource,
    pipeline: &Pipeline,
    filter: &mut MeasurementFilter,
    sink: &mut dyn RowSink<WidthRow>,
    options: &MeasureOptions<'_>,
    mut placement_sink: Option<&mut dyn RowSink<PlacementRow>>,
    progress: &mut dyn FnMut(usize),
) -> Result<RunSummary, RunError> {
    use rayon::prelude::*;
    let batch = if options.batch_size > 0 { options.batch_size } else { 16 * rayon::current_num_threads() };
    let total = source.len_hint();
    let mut halves = [Welford::default(); 2];
    let mut summary = RunSummary::default();
    let mut tracker: Option<PlacementTracker> = None;
    let layer_defaults = crate::layer::beads::LayerParams::default();
    let mut splitter = crate::layer::beads::BeadSplitter::new(options.layer.unwrap_or(&layer_defaults));
    // Each bead's placed centerline points, for the step-over.
    let mut centerlines: Vec<Vec<nalgebra::Point3<f64>>> = Vec::new();
    loop {
        let frames = source.next_batch(batch)?;
        if frames.is_empty() {
            break;
        }
        type Kinematics = Option<Result<FrameKinematics, crate::kinematics::joints::JointReason>>;
        type Analysed = Result<(FrameAnalysis, Option<image::DynamicImage>), SinkError>;
        let results: Vec<(FrameRef, Kinematics, Analysed)> = frames
            .into_par_iter()
            .map(|f| {
                let kin = options.placement.map(|m| m.kinematics(f.time_s));
                let travel = kin.as_ref().and_then(|k| k.as_ref().ok()).and_then(|k| k.travel_direction_rad);
                let mut analysis = analyse(&f, pipeline, travel, options.overlay);
                // A tilted camera: the width is the distance of P1 and P2 on the substrate plane.
                if let (Some(model), Some(Ok(k)), Ok((a, _))) = (options.placement, kin.as_ref(), analysis.as_mut()) {
                    let w2 = a.w2.as_deref_mut();
                    let alternatives = w2.into_iter().flat_map(|w| [w.left.as_mut(), w.right.as_mut()]).flatten();
                    for outcome in std::iter::once(&mut a.outcome).chain(alternatives.map(|p| &mut p.outcome)) {
                        if let Ok(m) = outcome.as_mut() {
                            if let Some(w) = model.distance_on_plane_mm(k, m.p1, m.p2) {
                                m.width_mm = w;
                            }
                        }
                    }
                }
                (f, kin, analysis)
            })
            .collect();
        let mut overlays: Vec<(usize, image::DynamicImage, FrameAnalysis)> = Vec::new();
        for (frame, kin, analysis) in results {
            let (analysis, image) = analysis?;
            // Beads: a new one restarts the filter; frames with the arc off are not measured.
            let moving = match (options.placement, kin.as_ref()) {
                (Some(model), Some(Ok(k))) => Some(depositing_motion(model, k, pipeline, splitter.params())),
                _ => None,
            };
            let bead = splitter.push(frame.time_s, analysis.raw_level, moving);
            if bead.starts {
                filter.reset();
            }
            // W1 or W2: the earlier bead's side, once the bead is known.
            let side = splitter.previous_side(analysis.side_vote());
            let analysis = analysis.with_previous_bead(side);
            if let Some(image) = image {
                overlays.push((frame.index, image, analysis.clone()));
            }
            let mut row = if bead.arc_on {
                filter_row(&frame, &analysis, filter)
            } else {
                filter_row(&frame, &FrameAnalysis::failed(Reason::ArcOff), filter)
            };
            row.bead = bead.bead;
            if let (1, Some(w)) = (row.valid, row.width_filtered_mm) {
                splitter.record(frame.time_s, w);
            }
            if let (Some(model), Some(kin), Some(psink)) = (options.placement, kin, placement_sink.as_deref_mut()) {
                let speed_heading =
                    kin.as_ref().ok().and_then(|k| k.tcp_velocity_mm_s).map(|v| (v.xy().norm(), v.y.atan2(v.x)));
                let mut prow = placement_row(model, options.planned_path, &row, kin, pipeline);
                if let Some(params) = options.ekf {
                    tracker
                        .get_or_insert_with(|| PlacementTracker::new(params, options.wire_angles))
                        .push(&mut prow, speed_heading);
                }
                if let (1, Some(x), Some(y), Some(z), 1..) = (prow.valid, prow.x_mm, prow.y_mm, prow.z_mm, row.bead) {
                    if centerlines.len() < row.bead {
                        centerlines.resize(row.bead, Vec::new());
                    }
                    centerlines[row.bead - 1].push(nalgebra::Point3::new(x, y, z));
                }
                psink.write_row(&prow)?;
            }
            if row.valid == 1 {
                let half = match total {
                    Some(n) if frame.index >= n / 2 => 1,
                    _ => 0,
                };
                if let Some(v) = row.width_filtered_mm {
                    halves[half].push(v);
                }
                summary.valid += 1;
            } else {
                let code = row.reason.split(':').next().unwrap_or_default().to_string();
                *summary.reasons.entry(code).or_default() += 1;
            }
            summary.frames += 1;
            sink.write_row(&row)?;
        }
        if let Some(ov) = options.overlay {
            overlays.par_iter().try_for_each(|(index, image, analysis)| ov.write(*index, image, pipeline, analysis))?;
        }
        sink.flush()?;
        if let Some(psink) = placement_sink.as_deref_mut() {
            psink.flush()?;
        }
        progress(summary.frames);
    }
    summary.halves = [halves[0].stats(), halves[1].stats()];
    summary.beads = splitter.rows();
    summary.sides = splitter.side_decisions();
    if options.placement.is_some() {
        summary.layer = crate::layer::beads::step_overs(&summary.beads, &centerlines);
    }
    Ok(summary)
}

/// Whether the TCP moves as it does while depositing: at least `min_speed_mm_s`, and in the
/// image within `max_heading_off_deg` of the configured travel direction (the camera rides
/// behind the torch; a return move between beads goes the other way).
fn depositing_motion(
    model: &PlacementModel,
    kin: &FrameKinematics,
    pipeline: &Pipeline,
    params: &crate::layer::beads::LayerParams,
) -> bool {
    let Some(v) = kin.tcp_velocity_mm_s else {
        return true;
    };
    let speed = v.norm();
    if speed < params.min_speed_mm_s {
        return false;
    }
    let ahead = kin.tcp_mm + v / speed;
    let (Some(a), Some(b)) = (model.project(kin, &kin.tcp_mm), model.project(kin, &ahead)) else {
        return true;
    };
    let heading = (b.y - a.y).atan2(b.x - a.x);
    crate::estimation::wrap_pi(heading - pipeline.travel_direction_rad).abs() <= params.max_heading_off_deg.to_radians()
}

/// Decode and measure one frame (along `travel_rad` when the robot gives it); the image is
/// kept for the frames `overlay` draws, which are drawn once the bead's pattern is known.
fn analyse(
    frame: &FrameRef,
    pipeline: &Pipeline,
    travel_rad: Option<f64>,
    overlay: Option<&OverlayWriter>,
) -> Result<(FrameAnalysis, Option<image::DynamicImage>), SinkError> {
    let image = match frame.decode() {
        Ok(img) => img,
        Err(e) => return Ok((FrameAnalysis::failed(Reason::DecodeError(e.to_string())), None)),
    };
    let analysis = match travel_rad {
        Some(t) => pipeline.measure_along(&image, t),
        None => pipeline.measure(&image),
    };
    let keep = overlay.is_some_and(|o| o.wants(frame.index));
    Ok((analysis, keep.then_some(image)))
}

/// Step 11 on one frame's outcome, and its row.
pub fn filter_row(frame: &FrameRef, analysis: &FrameAnalysis, filter: &mut MeasurementFilter) -> WidthRow {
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
        reason: String::new(),
        bead: 0,
    };
    match &analysis.outcome {
        Ok(m) => {
            row.width_px = Some(m.width_px);
            row.width_mm = Some(m.width_mm);
            row.center_u = Some(m.center.x);
            row.center_v = Some(m.center.y);
            match filter.push(m.width_mm) {
                Verdict::Valid => row.valid = 1,
                Verdict::NewNormal => {
                    row.valid = 1;
                    row.reason = "new_normal".into();
                }
                Verdict::Outlier => row.reason = Reason::Outlier.code(),
            }
        }
        Err(reason) => row.reason = reason.code(),
    }
    row.width_filtered_mm = filter.output();
    row
}

/// The `placement.csv` row of a frame: its width row placed through its kinematics.
pub fn placement_row(
    model: &PlacementModel,
    planned_path: Option<&Polyline>,
    width: &WidthRow,
    kin: Result<FrameKinematics, crate::kinematics::joints::JointReason>,
    pipeline: &Pipeline,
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
        reason: String::new(),
        deviation_mm: None,
        travel_direction_deg: None,
        est_x_mm: None,
        est_y_mm: None,
    };
    let kin = match kin {
        Ok(k) => k,
        Err(reason) => {
            row.reason = reason.code();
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
        row.reason = if width.reason.is_empty() { "not_valid".into() } else { width.reason.clone() };
        return row;
    }
    let (Some(u), Some(v)) = (width.center_u, width.center_v) else {
        row.reason = "no_center".into();
        return row;
    };
    let Some(p) = model.locate(&kin, crate::base::grid::PointPx::new(u, v)) else {
        row.reason = "ray_misses_substrate".into();
        return row;
    };
    row.x_mm = Some(p.x);
    row.y_mm = Some(p.y);
    row.z_mm = Some(p.z);
    row.deviation_mm = match planned_path {
        Some(path) => path.deviation_mm(&p, &model.up(), None),
        None => model.tcp_path().deviation_mm(&p, &model.up(), Some(model.path_window(width.time_s))),
    };
    row.valid = 1;
    if width.reason == "new_normal" {
        row.reason = width.reason.clone();
    }
    row
}

/// The placement EKF over a recording (`measure --ekf`): the TCP's speed and turn rate are the
/// input `u = [v, ω]`, the placed centerline point the measurement (x and y; `H` is 2×3), and
/// with a wire-angle series also the bead heading it implies ([`crate::estimation::wire`]). It
/// starts at the first placed frame, heading along the TCP; frames without a placement only
/// predict; frames without joints are skipped.
struct PlacementTracker<'a> {
    params: crate::estimation::ekf::EkfParams,
    wire: Option<&'a crate::estimation::wire::WireAngles>,
    ekf: Option<crate::estimation::ekf::Ekf>,
    last: Option<(f64, f64)>,
}

impl<'a> PlacementTracker<'a> {
    fn new(params: &crate::estimation::ekf::EkfParams, wire: Option<&'a crate::estimation::wire::WireAngles>) -> Self {
        PlacementTracker { params: params.clone(), wire, ekf: None, last: None }
    }

    /// Filters one frame (`speed_heading`: TCP speed in the substrate plane and heading) and
    /// writes the estimate into its row.
    fn push(&mut self, row: &mut PlacementRow, speed_heading: Option<(f64, f64)>) {
        use crate::estimation::ekf::{Ekf, Measurement};
        let Some((v, heading)) = speed_heading else { return };
        let t = row.time_s;
        let z = match (row.valid, row.x_mm, row.y_mm) {
            (1, Some(x), Some(y)) => Some((x, y)),
            _ => None,
        };
        match (self.ekf.as_mut(), self.last) {
            (None, _) => {
                if let Some((x, y)) = z {
                    self.ekf = Some(Ekf::new(nalgebra::Vector3::new(x, y, heading), &self.params));
                }
            }
            (Some(f), Some((t0, h0))) if t > t0 => {
                let dt = t - t0;
                let omega = crate::estimation::wrap_pi(heading - h0) / dt;
                f.predict(&nalgebra::Vector2::new(v, omega), dt);
                // The wire's heading, over the frame interval around this frame.
                let theta =
                    self.wire.and_then(|w| w.bead_heading(t, dt.max(1e-3), v, heading, self.params.stick_out_mm));
                match z {
                    Some((x, y)) => f.update(&Measurement { x_mm: Some(x), y_mm: Some(y), theta_rad: theta }),
                    None => f.update(&Measurement { theta_rad: theta, ..Measurement::default() }),
                };
            }
            _ => {}
        }
        self.last = Some((t, heading));
        if let Some(f) = &self.ekf {
            row.est_x_mm = Some(f.x.x);
            row.est_y_mm = Some(f.x.y);
        }
    }
}
