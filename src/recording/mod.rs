//! The recording layer: a whole recording through the pipeline. Frames are decoded and
//! measured in parallel (rayon), a batch at a time (the parallel stage); then, in frame
//! order, each frame's bead is found, its W1 or W2 outcome kept, the measurement filter
//! (step 11) applied, the frame placed, and its rows written (the ordered stage).
//!
//! Memory holds one batch of results, the frames the workers are decoding and at most 64 rows
//! the filter's verdict on may still change (with their kinematics); beyond that it grows with
//! the recording only by the filtered width and time of each valid frame (16 bytes, kept per
//! bead for `beads.csv`'s medians and halves, unless they are read back from the rows written)
//! and, with placement, each placed centerline point (24 bytes, for the step-over).
//!
//! [`measure_recording`] writes to any [`RowSink`]s; [`folder::measure_into_folder`] is the
//! `measure` command's job: every output file of a run in one folder.

pub mod batch;
pub mod defects;
mod error;
pub mod folder;
mod free_edge;
pub mod live;
mod rows;
mod summary;
mod tracker;

pub use error::RunError;
pub use rows::{filter_row, one_edge_row, placement_row, WidthRow};
pub use summary::{HalfStats, RunSummary, UNREAD_REASONS};

use crate::config::calibration::WidthCalibration;
use crate::estimation::ekf::EkfParams;
use crate::estimation::wire::WireAngles;
use crate::io::sink::overlay::OverlayWriter;
use crate::io::sink::RowSink;
use crate::io::source::{FrameRef, FrameSource};
use crate::kinematics::joints::JointReason;
use crate::kinematics::placement::{FrameKinematics, PlacementModel, PlacementRow, Polyline};
use crate::layer::beads::{BeadSplitter, LayerParams, WidthPass};
use crate::vision::codec::CodecNoise;
use crate::vision::contrast::OneEdge;
use crate::vision::filter::{self, MeasurementFilter, Verdict};
use crate::vision::pipeline::PatternOutcome;
use crate::vision::previous_bead::BeadSide;
use crate::vision::scatter::ReadingScatter;
use crate::vision::{FrameAnalysis, Measurement, Pipeline, Reason};
use free_edge::FreeEdgeFallback;
use summary::SummaryBuilder;
use tracker::PlacementTracker;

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
    pub ekf: Option<&'a EkfParams>,
    /// A wire-angle series: heading measurements for the EKF.
    pub wire_angles: Option<&'a WireAngles>,
    /// How beads are told apart (default: `[layer]` defaults).
    pub layer: Option<&'a LayerParams>,
    /// The width correction of `[calibration]`, applied to every frame's width before the
    /// measurement filter (default: none).
    pub calibration: Option<&'a WidthCalibration>,
    /// The nominal bead width of `[spec]`, mm: `placement.csv`'s `width_error_mm` is the
    /// filtered width less it (default: none, the column empty).
    pub width_nominal_mm: Option<f64>,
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
    placement_sink: Option<&mut dyn RowSink<PlacementRow>>,
    progress: &mut dyn FnMut(usize),
) -> Result<RunSummary, RunError> {
    let control = RunControl { start: None, stop: None, after_batch: None, progress, replay: None };
    match measure_resumable(source, pipeline, filter, sink, options, placement_sink, control)? {
        Ended::Finished(summary) => Ok(*summary),
        // Without a stop flag the run is never stopped.
        Ended::Stopped { .. } => Ok(RunSummary::default()),
    }
}

/// The state of a run between two frames: the filter, the bead splitter, the placement EKF
/// and the summary so far. Saved by an interrupted run, it lets the run go on where it stopped
/// and end exactly as an uninterrupted run ends. Its size does not grow with the frames: the
/// beads' placed centerlines (for `layer.csv`) are not in it but in the placement rows
/// written, from which [`RunState::with_centerlines`] puts them back.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunState {
    filter: MeasurementFilter,
    splitter: BeadSplitter,
    tracker: Option<tracker::TrackerState>,
    /// Each bead's placed points (base frame, mm), only when given back for a resume.
    #[serde(skip)]
    centerlines: Vec<Vec<[f64; 3]>>,
    summary: SummaryBuilder,
    /// The rows held back while the filter's verdict on them may change, not yet written (at
    /// most 64).
    #[serde(default)]
    held: Vec<WidthRow>,
    /// The recording's block jumps so far, for a lossy codec's term. A state saved before it
    /// was kept resumes with none: its later rows' uncertainties differ from an uninterrupted
    /// run's until the counts are significant again.
    #[serde(default)]
    codec: CodecNoise,
    /// The readings' scatter so far, for a lossy source's term; a state saved before it was
    /// kept resumes with none (as the codec's).
    #[serde(default)]
    scatter: ReadingScatter,
    /// The rule's W2 readings in a row that the filter would reject, for the swap to another
    /// boundary (a state saved before it was kept resumes with none).
    #[serde(default)]
    swap: BoundarySwap,
    /// The bead's accepted W2 readings, for a rejected one's free edge (a state saved before
    /// it was kept resumes with none).
    #[serde(default)]
    free_edge: FreeEdgeFallback,
    /// Each held row's free-edge row, written in its place if its verdict stands (parallel to
    /// `held`; none in a state saved before it was kept).
    #[serde(default)]
    held_free_edge: Vec<Option<WidthRow>>,
}

impl RunState {
    /// Frames the run has taken: its rows written, or held in the state.
    pub fn frames(&self) -> usize {
        self.summary.frames() + self.held.len()
    }

    /// The state with the beads' placed centerlines of the frames done: each valid placed
    /// frame's point `(bead, [x, y, z])` in frame order, bead from 1 (as `placement.csv` and
    /// `width.csv` hold them).
    pub fn with_centerlines(mut self, points: impl IntoIterator<Item = (usize, [f64; 3])>) -> RunState {
        self.centerlines.clear();
        for (bead, p) in points.into_iter().filter(|(bead, _)| *bead >= 1) {
            if self.centerlines.len() < bead {
                self.centerlines.resize(bead, Vec::new());
            }
            self.centerlines[bead - 1].push(p);
        }
        self
    }
}

/// How a run is steered from outside: where it starts, when it stops, what it reports.
pub struct RunControl<'c> {
    /// The state of an interrupted run to go on from: its frames are skipped in the source.
    pub start: Option<RunState>,
    /// Set from outside (Ctrl-C) to stop the run after the batch in hand.
    pub stop: Option<&'c std::sync::atomic::AtomicBool>,
    /// Called after each batch's rows are written and before they are flushed, with a way to
    /// take the state after them and how long the sinks' files will be once flushed.
    pub after_batch: Option<AfterBatch<'c>>,
    /// Called with the number of frames done after each batch.
    pub progress: &'c mut dyn FnMut(usize),
    /// A pass over the valid frames of the rows written (the width sink's, read back once
    /// the run has ended), for `beads.csv`: with it the run keeps nothing per frame for the
    /// beads' figures; without it, each valid frame's width (16 bytes). A run resumed from the
    /// state of a run that had a pass needs one too (that state holds no widths).
    pub replay: Option<&'c mut WidthPass<'c, RunError>>,
}

/// What a run calls after each batch: it is given a way to take the run's state (taken only
/// when it saves it) and the sinks' [`RowSink::staged_bytes`].
pub type AfterBatch<'c> = &'c mut dyn FnMut(&dyn Fn() -> RunState, StagedBytes) -> Result<(), RunError>;

/// How long the width and the placement sinks' files will be once a batch's rows are flushed
/// ([`RowSink::staged_bytes`]; `None`: the sink cannot say, or there is none).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StagedBytes {
    /// The width rows' file.
    pub width: Option<u64>,
    /// The placement rows' file.
    pub placement: Option<u64>,
}

/// How a run ended.
#[derive(Debug)]
pub enum Ended {
    /// Every frame measured.
    Finished(Box<RunSummary>),
    /// Stopped from outside after `frames` frames, in this state (without the beads' placed
    /// centerlines: give them back with [`RunState::with_centerlines`] to go on).
    Stopped {
        /// Frames done.
        frames: usize,
        /// The state to go on from.
        state: Box<RunState>,
    },
}

/// [`measure_recording`], steered by `control`: started from a saved state, stopped from
/// outside, its state offered after each batch.
///
/// # Errors
/// [`RunError`] when the source, the sink or `after_batch` fails; bad frames are rows.
pub fn measure_resumable(
    source: &mut dyn FrameSource,
    pipeline: &Pipeline,
    filter: &mut MeasurementFilter,
    sink: &mut dyn RowSink<WidthRow>,
    options: &MeasureOptions<'_>,
    mut placement_sink: Option<&mut dyn RowSink<PlacementRow>>,
    control: RunControl<'_>,
) -> Result<Ended, RunError> {
    use rayon::prelude::*;
    let RunControl { start, stop, mut after_batch, progress, replay } = control;
    let batch = if options.batch_size > 0 { options.batch_size } else { 16 * rayon::current_num_threads() };
    let mut ordered = match start {
        None => OrderedStage::new(pipeline, filter, options, source.len_hint(), replay.is_none()),
        Some(state) => {
            skip_frames(source, state.frames(), batch)?;
            OrderedStage::resumed(pipeline, filter, options, state)
        }
    };
    loop {
        if stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst)) {
            return Ok(Ended::Stopped { frames: ordered.frames(), state: Box::new(ordered.state()) });
        }
        let frames = source.next_batch(batch)?;
        if frames.is_empty() {
            break;
        }
        ordered.lossy = source.lossy();
        let analysed = analyse_batch(frames, pipeline, options);
        let mut overlays: Vec<(usize, image::DynamicImage, FrameAnalysis)> = Vec::new();
        for (frame, kin, analysis) in analysed {
            let (analysis, image) = analysis;
            let (rows, analysis) = ordered.push(&frame, kin, analysis);
            write_rows(&rows, sink, placement_sink.as_deref_mut())?;
            if let Some(image) = image {
                overlays.push((frame.index, image, analysis));
            }
        }
        if let Some(ov) = options.overlay {
            overlays.par_iter().try_for_each(|(index, image, analysis)| ov.write(*index, image, pipeline, analysis))?;
        }
        // The state is saved before the rows reach the files: a kill in between leaves the
        // files shorter than the state says, and the run goes on from the state before.
        if let Some(save) = after_batch.as_deref_mut() {
            let placement = match placement_sink.as_deref_mut() {
                Some(psink) => psink.staged_bytes()?,
                None => None,
            };
            save(&|| ordered.state(), StagedBytes { width: sink.staged_bytes()?, placement })?;
        }
        sink.flush()?;
        if let Some(psink) = placement_sink.as_deref_mut() {
            psink.flush()?;
        }
        progress(ordered.frames());
    }
    write_rows(&ordered.end(), sink, placement_sink.as_deref_mut())?;
    sink.flush()?;
    if let Some(psink) = placement_sink {
        psink.flush()?;
    }
    Ok(Ended::Finished(Box::new(ordered.finish(replay)?)))
}

/// Final rows to the sinks, each frame's placement row before its width row.
fn write_rows(
    rows: &[FinalRows],
    sink: &mut dyn RowSink<WidthRow>,
    mut placement_sink: Option<&mut (dyn RowSink<PlacementRow> + '_)>,
) -> Result<(), RunError> {
    for r in rows {
        if let (Some(prow), Some(psink)) = (&r.placement, placement_sink.as_deref_mut()) {
            psink.write_row(prow)?;
        }
        sink.write_row(&r.width)?;
    }
    Ok(())
}

/// Takes the first `n` frames out of `source` unmeasured (a resumed run's frames done).
fn skip_frames(source: &mut dyn FrameSource, n: usize, batch: usize) -> Result<(), RunError> {
    let mut left = n;
    while left > 0 {
        let got = source.next_batch(left.min(batch))?.len();
        if got == 0 {
            break;
        }
        left -= got;
    }
    Ok(())
}

/// A frame of the parallel stage: its kinematics (with placement) and its analysis, with the
/// decoded image when an overlay draws it.
type Analysed = (FrameRef, Option<Result<FrameKinematics, JointReason>>, (FrameAnalysis, Option<image::DynamicImage>));

/// The parallel stage: each frame decoded and measured along its travel direction (from the
/// robot's motion, with placement), its widths taken on the substrate plane.
fn analyse_batch(frames: Vec<FrameRef>, pipeline: &Pipeline, options: &MeasureOptions<'_>) -> Vec<Analysed> {
    use rayon::prelude::*;
    let one = |f: FrameRef| {
        let kin = options.placement.map(|m| m.kinematics(f.time_s));
        let travel = kin.as_ref().and_then(|k| k.as_ref().ok()).and_then(|k| k.travel_direction_rad);
        let mut analysis = analyse(&f, pipeline, travel, options.overlay);
        if let (Some(model), Some(Ok(k))) = (options.placement, kin.as_ref()) {
            widths_on_substrate_plane(model, k, &mut analysis.0);
        }
        if let Some(calibration) = options.calibration.filter(|c| !c.is_identity()) {
            calibrated_widths(calibration, &mut analysis.0);
        }
        (f, kin, analysis)
    };
    // A live source hands out single frames: measured here, without waking the pool.
    if frames.len() == 1 {
        return frames.into_iter().map(one).collect();
    }
    frames.into_par_iter().map(one).collect()
}

/// Every measurement of a frame's analysis: its outcome's and the W2 alternatives' (both
/// sides' and their other boundaries').
fn measurements(analysis: &mut FrameAnalysis) -> impl Iterator<Item = &mut crate::vision::Measurement> {
    let w2 = analysis.w2.as_deref_mut();
    let alternatives = w2.into_iter().flat_map(|w| {
        let others = w.left_others.iter_mut().chain(w.right_others.iter_mut());
        [w.left.as_mut(), w.right.as_mut()].into_iter().flatten().chain(others)
    });
    std::iter::once(&mut analysis.outcome).chain(alternatives.map(|p| &mut p.outcome)).filter_map(|o| o.as_mut().ok())
}

/// A tilted camera: every outcome's width (W1 and both W2 alternatives) becomes the distance
/// of P1 and P2 on the substrate plane.
fn widths_on_substrate_plane(model: &PlacementModel, kin: &FrameKinematics, analysis: &mut FrameAnalysis) {
    for m in measurements(analysis) {
        if let Some(w) = model.distance_on_plane_mm(kin, m.p1, m.p2) {
            m.width_mm = w;
        }
    }
}

/// `[calibration]`: every outcome's width (W1 and both W2 alternatives), once in mm on the
/// substrate, becomes `scale · width + offset_mm`. Here, in the parallel stage before the
/// ordered one, the filter, the bead splitter, the one-edge rows and every output see
/// calibrated widths only. The width's uncertainty follows the measurement's own scale
/// (`width_mm / width_px`), so it is scaled with it.
fn calibrated_widths(calibration: &WidthCalibration, analysis: &mut FrameAnalysis) {
    for m in measurements(analysis) {
        m.width_mm = calibration.apply(m.width_mm);
    }
}

/// The cross profile's other boundary on `side` of a W2 frame whose reading the filter would
/// keep (within `outlier_tolerance_mm` of its queue's median), the nearest the median if
/// several: beside an earlier bead as bright as the current one the boundary is a step of a
/// few levels, and a frame alone may take the current bead's dome or the earlier bead's far
/// edge for it, where the bead's width so far tells them apart. `None` during the warm-up or
/// when no other boundary's reading would be kept.
fn boundary_nearest_the_filter(
    analysis: &FrameAnalysis,
    side: BeadSide,
    filter: &MeasurementFilter,
) -> Option<PatternOutcome> {
    let tolerance_mm = filter.params().outlier_tolerance_mm;
    let distance = |p: &PatternOutcome| p.outcome.as_ref().ok().and_then(|m| filter.distance_mm(m.width_mm));
    analysis
        .other_boundaries(side)
        .iter()
        .filter_map(|p| distance(p).filter(|&d| d <= tolerance_mm).map(|d| (d, p)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, p)| p.clone())
}

/// Step 8b's other boundaries as the recording goes: a W2 frame is measured beyond
/// [`boundary_nearest_the_filter`]'s boundary where there is one, but not while the rule's
/// last `sfilter_size` readings were all rejected and agree among themselves as a sustained
/// change's outliers must ([`filter::agree`]): a real change of the width, which the rule
/// reads and another boundary near the old width may seem to deny, then reaches the filter as
/// the run of outliers it needs; a rule that jumps between boundaries keeps being swapped.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
struct BoundarySwap {
    /// The rule's rejected readings in a row, of this bead, newest last (at most
    /// `sfilter_size`), mm; a kept one empties it, a frame without one leaves it.
    rejected_mm: std::collections::VecDeque<f64>,
}

impl BoundarySwap {
    /// `analysis` (W2, the earlier bead on `side`) measured beyond another boundary where the
    /// filter would reject the rule's reading, or as it is, and whether it was swapped.
    fn choose(&mut self, analysis: FrameAnalysis, side: BeadSide, filter: &MeasurementFilter) -> (FrameAnalysis, bool) {
        let n2 = filter.params().sfilter_size.max(1);
        let rule_mm = analysis.outcome.as_ref().ok().map(|m| m.width_mm);
        match rule_mm.and_then(|w| filter.passes(w).map(|kept| (w, kept))) {
            Some((w, false)) => {
                self.rejected_mm.push_back(w);
                if self.rejected_mm.len() > n2 {
                    self.rejected_mm.pop_front();
                }
            }
            Some((_, true)) => {
                self.rejected_mm.clear();
                return (analysis, false);
            }
            None => return (analysis, false),
        }
        let tolerance_mm = filter.params().outlier_tolerance_mm;
        if self.rejected_mm.len() == n2 && filter::agree(self.rejected_mm.iter().copied(), tolerance_mm) {
            return (analysis, false);
        }
        match boundary_nearest_the_filter(&analysis, side, filter) {
            Some(p) => (analysis.with_pattern(p), true),
            None => (analysis, false),
        }
    }
}

/// A frame's rows once final: its `width.csv` row and, with placement, its `placement.csv` row.
struct FinalRows {
    width: WidthRow,
    placement: Option<PlacementRow>,
}

/// A frame whose row waits for the filter's final verdict: the row as it stands, and the
/// frame's kinematics for its placement once the row is final.
struct HeldRow {
    row: WidthRow,
    kin: Option<Result<FrameKinematics, JointReason>>,
    /// A rejected W2 reading's free edge with the filtered width ([`free_edge`]), written in
    /// the row's place if the filter's verdict on it stands.
    free_edge: Option<WidthRow>,
}

/// A final row: a rejected W2 reading's free-edge row where there is one, else the row.
fn standing(row: WidthRow, free_edge: Option<WidthRow>) -> WidthRow {
    match free_edge {
        Some(r) if row.reason == Some(Reason::Outlier) => r,
        _ => row,
    }
}

/// Rows held back at most: an older one is written as it stands.
const HELD_ROWS_MAX: usize = 64;

/// The ordered stage: the state carried from frame to frame.
struct OrderedStage<'a, 'f> {
    pipeline: &'a Pipeline,
    filter: &'f mut MeasurementFilter,
    options: &'a MeasureOptions<'a>,
    splitter: BeadSplitter,
    tracker: Option<PlacementTracker<'a>>,
    /// Each bead's placed centerline points, for the step-over.
    centerlines: Vec<Vec<nalgebra::Point3<f64>>>,
    summary: SummaryBuilder,
    /// From the oldest reading whose verdict the filter may still change (the warm-up's, or
    /// an outlier a sustained change may take along), every row not yet final, in frame order.
    held: std::collections::VecDeque<HeldRow>,
    /// The measured frames' block jumps so far: a lossy codec's share of each reading's
    /// uncertainty.
    codec: CodecNoise,
    /// The accepted readings' scatter so far: on a lossy source, the share of each reading's
    /// uncertainty its fit does not show.
    scatter: ReadingScatter,
    /// Whether every frame of the source went through a lossy codec ([`FrameSource::lossy`]);
    /// a frame that is a JPEG image (a bag's) is lossy on its own.
    lossy: bool,
    /// Step 8b's other boundaries taken where the filter would reject the rule's.
    swap: BoundarySwap,
    /// The bead's accepted W2 readings, for a rejected one's free edge.
    free_edge: FreeEdgeFallback,
}

impl<'a, 'f> OrderedStage<'a, 'f> {
    fn new(
        pipeline: &'a Pipeline,
        filter: &'f mut MeasurementFilter,
        options: &'a MeasureOptions<'a>,
        total: Option<usize>,
        keep_widths: bool,
    ) -> Self {
        let layer = options.layer.cloned().unwrap_or_default();
        let splitter = if keep_widths { BeadSplitter::keeping_widths(&layer) } else { BeadSplitter::new(&layer) };
        OrderedStage {
            pipeline,
            filter,
            options,
            splitter,
            tracker: None,
            centerlines: Vec::new(),
            summary: SummaryBuilder::new(total),
            held: std::collections::VecDeque::new(),
            codec: CodecNoise::default(),
            scatter: ReadingScatter::default(),
            lossy: false,
            swap: BoundarySwap::default(),
            free_edge: FreeEdgeFallback::default(),
        }
    }

    /// The stage of an interrupted run, from its saved state.
    fn resumed(
        pipeline: &'a Pipeline,
        filter: &'f mut MeasurementFilter,
        options: &'a MeasureOptions<'a>,
        state: RunState,
    ) -> Self {
        *filter = state.filter;
        let tracker = match (options.ekf, state.tracker) {
            (Some(params), Some(t)) => Some(PlacementTracker::resumed(params, options.wire_angles, t)),
            _ => None,
        };
        let centerlines = state
            .centerlines
            .iter()
            .map(|b| b.iter().map(|p| nalgebra::Point3::new(p[0], p[1], p[2])).collect())
            .collect();
        // The kinematics of a frame are a function of its time: found again as they were.
        let mut free_edges = state.held_free_edge.into_iter();
        let held = state
            .held
            .into_iter()
            .map(|row| HeldRow {
                kin: options.placement.map(|m| m.kinematics(row.time_s)),
                row,
                free_edge: free_edges.next().flatten(),
            })
            .collect();
        OrderedStage {
            pipeline,
            filter,
            options,
            splitter: state.splitter,
            tracker,
            centerlines,
            summary: state.summary,
            held,
            codec: state.codec,
            scatter: state.scatter,
            lossy: false,
            swap: state.swap,
            free_edge: state.free_edge,
        }
    }

    /// The state to go on from.
    fn state(&self) -> RunState {
        RunState {
            filter: self.filter.clone(),
            splitter: self.splitter.clone(),
            tracker: self.tracker.as_ref().map(|t| t.state().clone()),
            centerlines: Vec::new(),
            summary: self.summary.clone(),
            held: self.held.iter().map(|h| h.row.clone()).collect(),
            codec: self.codec.clone(),
            scatter: self.scatter.clone(),
            swap: self.swap.clone(),
            free_edge: self.free_edge.clone(),
            held_free_edge: self.held.iter().map(|h| h.free_edge.clone()).collect(),
        }
    }

    /// One frame, in order: its bead, its pattern and step 11; the rows made final by it (its
    /// own, or none while the filter's verdict on it may change, or the held ones with it),
    /// and its analysis with the bead's pattern (W1 or W2) chosen: what an overlay draws.
    fn push(
        &mut self,
        frame: &FrameRef,
        kin: Option<Result<FrameKinematics, JointReason>>,
        analysis: FrameAnalysis,
    ) -> (Vec<FinalRows>, FrameAnalysis) {
        // Beads: a new one restarts the filter; frames with the arc off are not measured.
        let moving = match (self.options.placement, kin.as_ref()) {
            (Some(model), Some(Ok(k))) => Some(depositing_motion(model, k, self.pipeline, self.splitter.params())),
            _ => None,
        };
        let bead = self.splitter.push(frame.time_s, analysis.raw_level, moving);
        let mut done = Vec::new();
        if bead.starts {
            // The last bead's held rows as they stand: the filter starts again.
            self.write_held(self.held.len(), &mut done);
            self.filter.reset();
            self.scatter.restart_trend();
            self.swap = BoundarySwap::default();
            self.free_edge = FreeEdgeFallback::default();
        }
        // W1 or W2: the earlier bead's side, once the bead is known.
        let side = self.splitter.previous_side(analysis.side_vote());
        let mut analysis = analysis.with_previous_bead(side);
        let mut swapped = false;
        if let Some(side) = side {
            (analysis, swapped) = self.swap.choose(analysis, side, self.filter);
        }
        let lossy = self.lossy || frame.data.is_jpeg();
        let stated_u_px = match &mut analysis.outcome {
            Ok(m) => self.uncertainty_terms(m, lossy),
            Err(_) => None,
        };
        let one_edge = match (&analysis.outcome, analysis.one_edge, self.filter.output()) {
            (Err(Reason::FaintEdge), Some(edge), Some(w_mm)) => Some(self.laid_from(edge, w_mm, lossy)),
            _ => None,
        };
        let (mut row, verdict) = if let (true, Some(m)) = (bead.arc_on, one_edge) {
            (one_edge_row(frame, &m, self.filter), None)
        } else if bead.arc_on {
            filter_row(frame, &analysis, self.filter)
        } else {
            filter_row(frame, &FrameAnalysis::failed(Reason::ArcOff), self.filter)
        };
        row.bead = bead.bead;
        let free_edge = match (side, &analysis.outcome, verdict) {
            (Some(side), Ok(m), Some(verdict)) => self.free_edge_row(frame, side, m, verdict, lossy, bead.bead),
            _ => None,
        };
        // A swapped reading was chosen for lying near the filter's median: no evidence of scatter.
        if let (Some(u_px), Ok(m), Some(verdict), false) = (stated_u_px, &analysis.outcome, verdict, swapped) {
            self.feed_scatter(frame.time_s, m.width_px, u_px, verdict);
        }
        if self.held.is_empty() && self.filter.undecided() == 0 {
            let row = standing(row, free_edge);
            done.push(self.finish_row(row, kin));
        } else {
            if matches!(verdict, Some(Verdict::Started | Verdict::NewNormal)) {
                self.revise_held(verdict == Some(Verdict::Started));
            }
            let between_beads = row.bead == 0;
            self.held.push_back(HeldRow { row, kin, free_edge });
            // Between beads nothing can revise them: the next bead starts the filter again.
            let n = if between_beads { self.held.len() } else { self.settled() };
            self.write_held(n, &mut done);
        }
        (done, analysis)
    }

    /// The filter's `verdict` on W2 reading `m` (the earlier bead on `side`) to the free-edge
    /// fallback ([`free_edge`]), and for a rejected one the row of its free edge with the
    /// filtered width, of bead `bead`, where the free edge stands in.
    fn free_edge_row(
        &mut self,
        frame: &FrameRef,
        side: BeadSide,
        m: &Measurement,
        verdict: Verdict,
        lossy: bool,
        bead: usize,
    ) -> Option<WidthRow> {
        let edge = self.free_edge.judge(side, m, verdict, self.filter, self.pipeline.camera.mm_per_px())?;
        let w_mm = self.filter.output()?;
        let mut row = one_edge_row(frame, &self.laid_from(edge, w_mm, lossy), self.filter);
        row.bead = bead;
        Some(row)
    }

    /// A reading laid from `edge` across a bead `w_mm` wide (the filtered width), with step 11's
    /// terms for its one edge: the codec's, and on a `lossy` source the scatter's share.
    fn laid_from(&self, edge: OneEdge, w_mm: f64, lossy: bool) -> Measurement {
        let m = edge.with_width(w_mm, self.pipeline.camera.mm_per_px());
        let scatter = if lossy { self.scatter.excess_u_px() / std::f64::consts::SQRT_2 } else { 0.0 };
        m.with_codec_term(self.codec.edge_u_px(), 1).with_width_term(scatter)
    }

    /// Step 11's terms of a reading's uncertainty beyond its frame's fits: a lossy codec's, from
    /// this frame's block jumps and the earlier frames', and on a `lossy` source the readings'
    /// scatter beyond what they state. Returns the reading's uncertainty without the scatter
    /// (what the scatter is judged against), px, on a lossy source.
    fn uncertainty_terms(&mut self, m: &mut crate::vision::Measurement, lossy: bool) -> Option<f64> {
        self.codec.push(&m.block_jumps);
        *m = m.with_codec_term(self.codec.edge_u_px(), 2);
        if !lossy {
            return None;
        }
        let stated_u_px = m.width_u_px;
        *m = m.with_width_term(self.scatter.excess_u_px());
        Some(stated_u_px)
    }

    /// A reading of `width_px` at `time_s` (its uncertainty without the scatter `u_px`) into
    /// the scatter, as the filter judged it when it came: a valid one (or the warm-up's start)
    /// joins the trend; a sustained change starts the trend again from it; an outlier or a
    /// held one does not count.
    fn feed_scatter(&mut self, time_s: f64, width_px: f64, u_px: f64, verdict: Verdict) {
        match verdict {
            Verdict::Valid | Verdict::Started => self.scatter.accept(time_s, width_px, u_px),
            Verdict::NewNormal => {
                self.scatter.restart_trend();
                self.scatter.accept(time_s, width_px, u_px);
            }
            Verdict::Outlier | Verdict::Held => {}
        }
    }

    /// The latest reading took earlier ones into the filter's queue (the warm-up `started`, or
    /// a sustained change): those held rows become valid (`new_normal` after a change, and with
    /// them the change's other outliers that pass against its new queue: a ramp's first), at the
    /// warm-up's end the held readings it weighed and left out are judged by the outlier test
    /// against the queue it started (one older than the `queue_size` it weighs stays
    /// `warm_up`), and every held row carries the filter's new
    /// output but a `one_edge` row, whose width was laid from the output before.
    fn revise_held(&mut self, started: bool) {
        let output = self.filter.output();
        let weighed = self.filter.params().queue_size;
        let revised = self.filter.revised();
        let sustained = self.filter.sustained();
        let mut age = 0;
        for held in self.held.iter_mut().rev() {
            if held.row.fed_the_filter() {
                age += 1;
                if revised.contains(&age) || sustained.contains(&age) {
                    held.row.valid = 1;
                    held.row.reason = if started { None } else { Some(Reason::NewNormal) };
                } else if started && age < weighed {
                    // Left out of the agreeing set: judged like any later reading.
                    if held.row.width_mm.and_then(|w| self.filter.passes(w)) == Some(true) {
                        held.row.valid = 1;
                        held.row.reason = None;
                    } else {
                        held.row.reason = Some(Reason::Outlier);
                    }
                }
            }
            if held.row.reason != Some(Reason::OneEdge) {
                held.row.width_filtered_mm = output;
            }
        }
    }

    /// How many held rows, from the oldest, are final: rows before the oldest reading whose
    /// verdict the filter may still change, and rows beyond [`HELD_ROWS_MAX`].
    fn settled(&self) -> usize {
        let undecided = self.filter.undecided();
        let mut readings = self.held.iter().filter(|h| h.row.fed_the_filter()).count();
        let mut n = 0;
        for h in &self.held {
            let fed = h.row.fed_the_filter();
            if fed && readings <= undecided && self.held.len() - n <= HELD_ROWS_MAX {
                break;
            }
            readings -= usize::from(fed);
            n += 1;
        }
        n
    }

    /// The oldest `n` held rows, made final, onto `done`.
    fn write_held(&mut self, n: usize, done: &mut Vec<FinalRows>) {
        for _ in 0..n {
            let Some(h) = self.held.pop_front() else { break };
            done.push(self.finish_row(standing(h.row, h.free_edge), h.kin));
        }
    }

    /// A row made final: its bead's widths, its placement and the summary take it.
    fn finish_row(&mut self, row: WidthRow, kin: Option<Result<FrameKinematics, JointReason>>) -> FinalRows {
        if let (1, Some(w)) = (row.valid, row.width_filtered_mm) {
            self.splitter.record(row.bead, row.time_s, w);
        }
        if let Some(Err(reason)) = &kin {
            self.summary.push_joint_reason(reason);
        }
        let placement = match (self.options.placement, kin) {
            (Some(model), Some(kin)) => Some(self.place(model, &row, kin)),
            _ => None,
        };
        self.summary.push(&row);
        FinalRows { width: row, placement }
    }

    /// At the end of the recording: the rows still held, as they stand.
    fn end(&mut self) -> Vec<FinalRows> {
        let mut done = Vec::new();
        self.write_held(self.held.len(), &mut done);
        done
    }

    /// The frame's `placement.csv` row, filtered by the EKF with `--ekf`; its placed point
    /// joins its bead's centerline.
    fn place(
        &mut self,
        model: &PlacementModel,
        row: &WidthRow,
        kin: Result<FrameKinematics, JointReason>,
    ) -> PlacementRow {
        let speed_heading =
            kin.as_ref().ok().and_then(|k| k.tcp_velocity_mm_s).map(|v| (v.xy().norm(), v.y.atan2(v.x)));
        let mut prow =
            placement_row(model, self.options.planned_path, row, kin, self.pipeline, self.options.width_nominal_mm);
        if let Some(params) = self.options.ekf {
            let wire = self.options.wire_angles;
            self.tracker.get_or_insert_with(|| PlacementTracker::new(params, wire)).push(&mut prow, speed_heading);
        }
        if let (1, Some(x), Some(y), Some(z), 1..) = (prow.valid, prow.x_mm, prow.y_mm, prow.z_mm, row.bead) {
            if self.centerlines.len() < row.bead {
                self.centerlines.resize(row.bead, Vec::new());
            }
            self.centerlines[row.bead - 1].push(nalgebra::Point3::new(x, y, z));
        }
        prow
    }

    /// Frames taken so far (their rows made, or held).
    fn frames(&self) -> usize {
        self.summary.frames() + self.held.len()
    }

    /// The run's summary: the rows' counts, the beads (from `replay`'s passes over the rows
    /// written, else from the widths kept), their sides and step-over.
    fn finish(self, replay: Option<&mut WidthPass<'_, RunError>>) -> Result<RunSummary, RunError> {
        let mut summary = self.summary.finish();
        summary.beads = match replay {
            Some(pass) => self.splitter.rows_from(pass)?,
            None => self.splitter.rows(),
        };
        summary.sides = self.splitter.side_decisions();
        if self.options.placement.is_some() {
            summary.layer = crate::layer::beads::step_overs(&summary.beads, &self.centerlines);
        }
        Ok(summary)
    }
}

/// Whether the TCP moves as it does while depositing: at least `min_speed_mm_s`, and in the
/// image within `max_heading_off_deg` of the configured travel direction (the camera rides
/// behind the torch; a return move between beads goes the other way).
fn depositing_motion(model: &PlacementModel, kin: &FrameKinematics, pipeline: &Pipeline, params: &LayerParams) -> bool {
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
) -> (FrameAnalysis, Option<image::DynamicImage>) {
    // Within the decode budget: the workers together hold at most DECODE_BUDGET_BYTES of
    // decoded pixels, however many there are.
    let decoded = match frame.decode_within_budget() {
        Ok(d) => d,
        Err(crate::io::FrameError::SizeMismatch { width, height }) => {
            return (FrameAnalysis::failed(Reason::SizeMismatch { width, height }), None)
        }
        Err(e) => return (FrameAnalysis::failed(Reason::DecodeError(e.to_string())), None),
    };
    let analysis = match travel_rad {
        Some(t) => pipeline.measure_along(&decoded.image, t),
        None => pipeline.measure(&decoded.image),
    };
    let keep = overlay.is_some_and(|o| o.wants(frame.index));
    (analysis, keep.then(|| decoded.into_image()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::grid::PointPx;
    use crate::vision::codec::BlockJumps;
    use crate::vision::filter::{settled_at, FilterParams};
    use crate::vision::pipeline::W2Analysis;
    use crate::vision::previous_bead::SideEvidence;
    use crate::vision::Measurement;

    fn outcome(width_mm: f64) -> PatternOutcome {
        let m = Measurement {
            width_px: 10.0 * width_mm,
            width_mm,
            p1: PointPx::new(0.0, 0.0),
            p2: PointPx::new(10.0 * width_mm, 0.0),
            center: PointPx::new(5.0 * width_mm, 0.0),
            refined: true,
            width_u_px: 0.1,
            bend_u_px: 0.0,
            edge_u_px: [0.07, 0.07],
            weak_boundary_share: None,
            block_jumps: BlockJumps::default(),
        };
        PatternOutcome { outcome: Ok(m), edges: None }
    }

    /// A W2 frame, the earlier bead on the left: the rule's reading and the other boundaries'.
    fn frame(rule_mm: f64, others_mm: &[f64]) -> FrameAnalysis {
        let w2 = W2Analysis {
            evidence: SideEvidence { side: Some(BeadSide::Left), left_contrast: 0.5, right_contrast: 0.0 },
            left: Some(outcome(rule_mm)),
            right: None,
            left_others: others_mm.iter().map(|&w| outcome(w)).collect(),
            right_others: Vec::new(),
        };
        let analysis = FrameAnalysis { w2: Some(Box::new(w2)), ..FrameAnalysis::failed(Reason::NoEdgePair) };
        analysis.with_previous_bead(Some(BeadSide::Left))
    }

    fn width(a: &FrameAnalysis) -> f64 {
        a.outcome.as_ref().unwrap().width_mm
    }

    #[test]
    fn a_rejected_reading_takes_the_other_boundary_the_filter_keeps_nearest_its_median() {
        let f = settled_at(6.5);
        let (a, swapped) = BoundarySwap::default().choose(frame(7.4, &[6.9, 6.6, 8.0]), BeadSide::Left, &f);
        assert!(swapped);
        assert_eq!(width(&a), 6.6);
        // Kept as it is: a reading the filter keeps, none kept among the others, the warm-up.
        for (rule, others, filter) in [
            (6.7, vec![6.5], settled_at(6.5)),
            (7.4, vec![7.2, 5.8], settled_at(6.5)),
            (7.4, vec![6.5], MeasurementFilter::new(FilterParams::default())),
        ] {
            let (a, swapped) = BoundarySwap::default().choose(frame(rule, &others), BeadSide::Left, &filter);
            assert!(!swapped && width(&a) == rule, "{rule} {others:?}");
        }
    }

    /// A step the rule reads while another boundary lies at the old width: the swap stops once
    /// the rule has been rejected `sfilter_size` times in a row, and the filter confirms the step.
    #[test]
    fn a_step_the_rule_reads_reaches_the_filter() {
        let mut f = settled_at(6.5);
        let n2 = f.params().sfilter_size;
        let mut swap = BoundarySwap::default();
        let mut verdicts = Vec::new();
        for i in 0..2 * n2 {
            let (a, swapped) = swap.choose(frame(7.5, &[6.5]), BeadSide::Left, &f);
            assert_eq!(swapped, i < n2 - 1, "frame {i}");
            verdicts.push(f.push(width(&a)));
        }
        assert_eq!(verdicts.iter().filter(|&&v| v == Verdict::NewNormal).count(), 1, "{verdicts:?}");
        assert!((f.output().unwrap() - 7.5).abs() < 1e-9);
        // Once the rule is kept again the run starts over.
        assert!(!swap.choose(frame(7.5, &[7.4]), BeadSide::Left, &f).1);
        assert!(swap.rejected_mm.is_empty());
    }

    /// A rule that jumps between the dome's fall and the far edge never reads a change: the
    /// other boundary the filter keeps is taken on every frame.
    #[test]
    fn a_rule_that_jumps_between_boundaries_keeps_being_swapped() {
        let mut f = settled_at(6.5);
        let mut swap = BoundarySwap::default();
        for i in 0..20 {
            let rule = if i % 2 == 0 { 5.4 } else { 8.3 };
            let (a, swapped) = swap.choose(frame(rule, &[6.55]), BeadSide::Left, &f);
            assert!(swapped, "frame {i}");
            assert_eq!(f.push(width(&a)), Verdict::Valid);
        }
    }

    /// A held row's free-edge row is written in its place only while the filter's verdict on
    /// it stands (`outlier`): revised into the queue (`new_normal`, valid) it keeps its reading.
    #[test]
    fn a_free_edge_row_stands_only_for_an_outlier() {
        let row = |reason: Option<Reason>, width_mm: f64| WidthRow {
            frame: 7,
            file: "f".into(),
            time_s: 0.1,
            valid: u8::from(reason != Some(Reason::Outlier)),
            width_px: Some(10.0 * width_mm),
            width_mm: Some(width_mm),
            center_u: Some(1.0),
            center_v: Some(2.0),
            width_filtered_mm: Some(6.5),
            reason,
            bead: 1,
            width_u_mm: Some(0.01),
            center_u_px: Some(0.1),
        };
        let free = row(Some(Reason::OneEdge), 6.5);
        assert_eq!(standing(row(Some(Reason::Outlier), 7.6), Some(free.clone())), free);
        for reason in [None, Some(Reason::NewNormal)] {
            assert_eq!(standing(row(reason.clone(), 7.6), Some(free.clone())), row(reason, 7.6));
        }
        assert_eq!(standing(row(Some(Reason::Outlier), 7.6), None), row(Some(Reason::Outlier), 7.6));
    }

    /// A run stopped in the middle of a swap's run of rejections goes on from its saved state
    /// (as `RunState` keeps it) to the same choices.
    #[test]
    fn the_swap_resumes_from_its_saved_state() {
        let mut f = settled_at(6.5);
        let mut whole = BoundarySwap::default();
        let mut choices = Vec::new();
        let mut resumed = None;
        for i in 0..10 {
            if i == 3 {
                resumed = Some(serde_json::from_str::<BoundarySwap>(&serde_json::to_string(&whole).unwrap()).unwrap());
            }
            let (a, swapped) = whole.choose(frame(7.5, &[6.5]), BeadSide::Left, &f);
            choices.push(swapped);
            f.push(width(&a));
        }
        let mut f = settled_at(6.5);
        let mut swap = BoundarySwap::default();
        for (i, &expected) in choices.iter().enumerate() {
            if i == 3 {
                swap = resumed.take().unwrap();
            }
            let (a, swapped) = swap.choose(frame(7.5, &[6.5]), BeadSide::Left, &f);
            assert_eq!(swapped, expected, "frame {i}");
            f.push(width(&a));
        }
    }
}
