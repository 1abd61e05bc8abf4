//! Steps 1 to 10 on one frame: [`Pipeline`] runs the stages of [`crate::vision`] in order
//! and says why a frame has no measurement ([`Reason`]).

use crate::vision::camera::{CameraParams, PinholeCamera};
use crate::vision::codec::BlockJumps;
use crate::vision::contrast::{self, ContrastMemo, EdgeEvidence, OneEdge, PairKind, Visibility, VisibilityParams};
use crate::vision::curvature;
use crate::vision::previous_bead::{BeadSide, CrossProfile, PreviousBeadSide, ProfileEdge, W2Params};
use crate::vision::roi::RoiParams;
use crate::vision::threshold::Polarity;
use crate::vision::{
    canny, edge_model, gaussian, gray, hough, line_filter, previous_bead, roi, subpixel, threshold, width,
};
use image::DynamicImage;
use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::PointPx;
use crate::vision::hough::HoughWindow;
use crate::vision::line_filter::FilteredLines;
use crate::vision::lines::{edge_normal_angle_rad, EdgeLine};
use crate::vision::roi::RoiRect;
use crate::vision::width::{EdgePair, WidthFailure};
use crate::vision::SetupError;

/// The `[measure]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureParams {
    /// C0: the measuring line passes through this frame pixel `[u, v]`.
    pub c0_px: [f64; 2],
    /// Travel direction in the image, degrees: 0 = +u (right), 90 = +v (down).
    pub travel_direction_deg: f64,
    /// Whether the bead is brighter or darker than the substrate.
    #[serde(default)]
    pub polarity: Polarity,
    /// Frames whose ROI has a larger share of saturated pixels are rejected, 0 to 1.
    #[serde(default = "default_max_saturated_fraction")]
    pub max_saturated_fraction: f64,
    /// A frame whose edge has less contrast at C0 than this share of its contrast along the
    /// line is rejected as `obscured` (a plume over the measuring line), 0 to 1 (0: never).
    /// An edge standing in for a side without a supported line (step 8c) needs this share the
    /// other way round: along its line, of its contrast at C0 and of the other edge's.
    #[serde(default = "default_min_local_contrast")]
    pub min_local_contrast: f64,
    /// A frame whose weaker edge has less contrast than this share of the stronger one's keeps
    /// only the stronger edge, paired with the filtered width (`one_edge`), 0 to 1 (0, the
    /// default: never).
    #[serde(default = "default_faint_edge_ratio")]
    pub faint_edge_ratio: f64,
    /// Half the length of edge line, either side of the measuring line, over which step 9b
    /// averages an edge's contrast at C0, px (more than 0).
    #[serde(default = "default_local_half_length_px")]
    pub local_half_length_px: f64,
}

impl MeasureParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check::finite("c0_px", &self.c0_px, format!("{:?}", self.c0_px))?;
        let travel = self.travel_direction_deg;
        check::finite("travel_direction_deg", &[travel], travel)?;
        let f = self.max_saturated_fraction;
        check::require((0.0..=1.0).contains(&f), "max_saturated_fraction", f, "must be between 0 and 1")?;
        let l = self.min_local_contrast;
        check::require((0.0..=1.0).contains(&l), "min_local_contrast", l, "must be between 0 and 1")?;
        let r = self.faint_edge_ratio;
        check::require((0.0..=1.0).contains(&r), "faint_edge_ratio", r, "must be between 0 and 1")?;
        check::positive("local_half_length_px", self.local_half_length_px)?;
        Ok(())
    }
}

fn default_max_saturated_fraction() -> f64 {
    0.2
}

fn default_min_local_contrast() -> f64 {
    0.4
}

fn default_faint_edge_ratio() -> f64 {
    0.0
}

fn default_local_half_length_px() -> f64 {
    contrast::DEFAULT_LOCAL_HALF_LENGTH_PX
}

impl Default for MeasureParams {
    /// C0 and travel of the default config (the Xiris camera of the second experiment).
    fn default() -> Self {
        MeasureParams {
            c0_px: [640.0, 563.2],
            travel_direction_deg: 90.0,
            polarity: Polarity::Bright,
            max_saturated_fraction: default_max_saturated_fraction(),
            min_local_contrast: default_min_local_contrast(),
            faint_edge_ratio: default_faint_edge_ratio(),
            local_half_length_px: default_local_half_length_px(),
        }
    }
}

/// Everything steps 1 to 10 need, one params struct per stage: the config builds it
/// (`Config::pipeline_params`) from its tables.
#[derive(Clone, Debug, PartialEq)]
pub struct PipelineParams {
    /// Camera model (step 10).
    pub camera: CameraParams,
    /// Region of interest (step 2).
    pub roi: RoiParams,
    /// Measuring line and bead polarity.
    pub measure: MeasureParams,
    /// Gray conversion (step 1).
    pub gray: gray::GrayParams,
    /// Gaussian smoothing (step 3).
    pub gaussian: gaussian::GaussianParams,
    /// Adaptive threshold (step 4).
    pub threshold: threshold::ThresholdParams,
    /// Canny edges (step 5).
    pub canny: canny::CannyParams,
    /// Hough lines (step 6).
    pub hough: hough::HoughParams,
    /// Line filtering (step 7).
    pub lines: line_filter::LineFilterParams,
    /// Width and centerline (step 8).
    pub width: width::WidthParams,
    /// Sub-pixel refinement (step 9).
    pub subpixel: subpixel::SubpixelParams,
    /// Frames whose ROI is darker than this raw level (0–255 of full scale) have the arc off
    /// and stop after step 1 (`[layer] arc_on_level`).
    pub arc_on_level: f64,
    /// Which W2 alternatives step 8b computes (`[layer] previous_bead_side`).
    pub previous_bead_side: PreviousBeadSide,
    /// The thresholds of step 8b.
    pub w2: W2Params,
}

/// The default `[layer] arc_on_level`: the arc is on at this raw ROI brightness, 0–255 of full
/// scale.
pub const DEFAULT_ARC_ON_LEVEL: f64 = 25.0;

impl Default for PipelineParams {
    /// The stages of the default config.
    fn default() -> Self {
        PipelineParams {
            camera: CameraParams::default(),
            roi: RoiParams::default(),
            measure: MeasureParams::default(),
            gray: Default::default(),
            gaussian: Default::default(),
            threshold: Default::default(),
            canny: Default::default(),
            hough: Default::default(),
            lines: Default::default(),
            width: Default::default(),
            subpixel: Default::default(),
            arc_on_level: DEFAULT_ARC_ON_LEVEL,
            previous_bead_side: PreviousBeadSide::default(),
            w2: W2Params::default(),
        }
    }
}

/// The `reason` column of `width.csv`: why a frame is not valid, or ([`Reason::NewNormal`]) a
/// note on a valid reading. It stays this value until a row is written; the text is
/// [`Reason::code`], and [`Reason::from_code`] reads it back.
#[derive(Clone, Debug, PartialEq)]
pub enum Reason {
    /// The file could not be decoded.
    DecodeError(String),
    /// The frame's size differs from the recording's.
    SizeMismatch {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// A pixel layout the gray stage does not take.
    UnsupportedFormat(String),
    /// Too much of the ROI is saturated (short circuit, arc flash).
    Saturated {
        /// Share of saturated ROI pixels.
        fraction: f64,
    },
    /// No edge on one or both sides of C0.
    NoEdgePair,
    /// Something (a plume of fumes) covers the measuring line: an edge has lost its contrast
    /// there, though the rest of its line shows it.
    Obscured,
    /// One edge is too faint to place and the filter has no width yet to pair the other with.
    FaintEdge,
    /// Valid: one edge was too faint to place; the reading is the stronger edge and the
    /// filtered width (its `width_u_mm` larger, the filter not fed).
    OneEdge,
    /// The edge pair is narrower or wider than plausible.
    ImplausibleWidth,
    /// The measurement filter rejected the reading.
    Outlier,
    /// The measurement filter holds its output: the bead's first readings do not agree yet.
    WarmUp,
    /// The arc is off (between the beads of a layer): nothing to measure.
    ArcOff,
    /// Valid: the filter stored the reading although it was an outlier, because the change
    /// was sustained (a wire-feed step).
    NewNormal,
}

impl Reason {
    /// The text written to `width.csv`, e.g. `no_edge_pair`, `decode_error: …`.
    pub fn code(&self) -> String {
        match self {
            Reason::DecodeError(msg) => format!("decode_error: {msg}"),
            Reason::SizeMismatch { width, height } => format!("size_mismatch: {width}x{height}"),
            Reason::UnsupportedFormat(f) => format!("unsupported_format: {f}"),
            Reason::Saturated { fraction } => format!("saturated: {:.0}% of ROI", fraction * 100.0),
            _ => self.kind().into(),
        }
    }

    /// The code without its detail: `decode_error`, `saturated`, `no_edge_pair`, …
    pub fn kind(&self) -> &'static str {
        match self {
            Reason::DecodeError(_) => "decode_error",
            Reason::SizeMismatch { .. } => "size_mismatch",
            Reason::UnsupportedFormat(_) => "unsupported_format",
            Reason::Saturated { .. } => "saturated",
            Reason::NoEdgePair => "no_edge_pair",
            Reason::Obscured => "obscured",
            Reason::FaintEdge => "faint_edge",
            Reason::OneEdge => "one_edge",
            Reason::ImplausibleWidth => "implausible_width",
            Reason::Outlier => "outlier",
            Reason::WarmUp => "warm_up",
            Reason::ArcOff => "arc_off",
            Reason::NewNormal => "new_normal",
        }
    }

    /// The reason whose [`Reason::code`] is `text`; `None` for text no reason writes. A
    /// saturated share comes back rounded to the percent it was written with.
    pub fn from_code(text: &str) -> Option<Reason> {
        let (kind, detail) = match text.split_once(": ") {
            Some((k, d)) => (k, Some(d)),
            None => (text, None),
        };
        let reason = match (kind, detail) {
            ("decode_error", Some(d)) => Reason::DecodeError(d.to_string()),
            ("size_mismatch", Some(d)) => {
                let (w, h) = d.split_once('x')?;
                Reason::SizeMismatch { width: w.parse().ok()?, height: h.parse().ok()? }
            }
            ("unsupported_format", Some(d)) => Reason::UnsupportedFormat(d.to_string()),
            ("saturated", Some(d)) => {
                let percent: f64 = d.strip_suffix("% of ROI")?.parse().ok()?;
                Reason::Saturated { fraction: percent / 100.0 }
            }
            ("no_edge_pair", None) => Reason::NoEdgePair,
            ("obscured", None) => Reason::Obscured,
            ("faint_edge", None) => Reason::FaintEdge,
            ("one_edge", None) => Reason::OneEdge,
            ("implausible_width", None) => Reason::ImplausibleWidth,
            ("outlier", None) => Reason::Outlier,
            ("warm_up", None) => Reason::WarmUp,
            ("arc_off", None) => Reason::ArcOff,
            ("new_normal", None) => Reason::NewNormal,
            _ => return None,
        };
        Some(reason)
    }
}

crate::base::code::serde_via_code!(Reason);

/// A measured frame, frame pixels and millimetres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// `|P1P2|`, px.
    pub width_px: f64,
    /// Width on the substrate, mm.
    pub width_mm: f64,
    /// P1, frame px.
    pub p1: PointPx,
    /// P2, frame px.
    pub p2: PointPx,
    /// Centerline point C, frame px.
    pub center: PointPx,
    /// Whether both edges were refined to sub-pixel.
    pub refined: bool,
    /// Standard uncertainty of `width_px`, px: the two edges' (independent) combined, with
    /// step 9d's where it moved each edge onto its own bend.
    pub width_u_px: f64,
    /// Standard uncertainty of step 9d's move of both edges onto their shared bend, px (0
    /// where it did not move them alike): the centre's alone, the width keeps it out.
    pub bend_u_px: f64,
    /// Each edge's own standard uncertainty of its place (P1's, P2's), px, before step 11's
    /// terms: what a reading laid from one of them keeps ([`Measurement::edge`]).
    pub edge_u_px: [f64; 2],
    /// For a W2 reading whose boundary to the earlier bead is a weak step (step 8b: an earlier
    /// bead about as bright as the new one's toe), that boundary's contrast at C0 as a share of
    /// its contrast along its line (step 9b's local share, the smaller of the line as placed
    /// and as refined; infinite where it has none); `None` for any other reading.
    pub weak_boundary_share: Option<f64>,
    /// Both edges' jumps at a block codec's boundaries (refined edges only), for the codec's
    /// term step 11 adds ([`Measurement::with_codec_term`]).
    pub block_jumps: BlockJumps,
}

impl Measurement {
    /// Standard uncertainty of the centre C across the bead, px: the midpoint of the two
    /// independent edges (half of `width_u_px`) and step 9d's move, combined.
    pub fn center_u_px(&self) -> f64 {
        (0.5 * self.width_u_px).hypot(self.bend_u_px)
    }

    /// The measurement with a lossy codec's standard uncertainty of each edge's place,
    /// `edge_u_px` ([`crate::vision::codec::CodecNoise::edge_u_px`]), in its width's (the
    /// `edges` measured, independent: 2, or 1 for a reading laid from its stronger edge) and so
    /// in its centre's.
    pub fn with_codec_term(self, edge_u_px: f64, edges: u32) -> Measurement {
        self.with_width_term(f64::from(edges).sqrt() * edge_u_px)
    }

    /// The measurement with a further standard uncertainty of its width, `u_px`, in quadrature
    /// (the readings' scatter on a lossy source: [`crate::vision::scatter::ReadingScatter`]),
    /// and so in its centre's.
    pub fn with_width_term(self, u_px: f64) -> Measurement {
        Measurement { width_u_px: self.width_u_px.hypot(u_px), ..self }
    }

    /// The edge at P1 (`is_p1`) or P2 as a reading's one edge, looking across the bead to the
    /// other, with its own uncertainty and step 9d's shared move's; `None` where the two
    /// coincide.
    pub fn edge(&self, is_p1: bool) -> Option<OneEdge> {
        let (point, other) = if is_p1 { (self.p1, self.p2) } else { (self.p2, self.p1) };
        let d = (other.x - point.x).hypot(other.y - point.y);
        (d > 0.0).then(|| OneEdge {
            point,
            inward: PointPx::new((other.x - point.x) / d, (other.y - point.y) / d),
            is_p1,
            refined: self.refined,
            u_px: self.edge_u_px[usize::from(!is_p1)].hypot(self.bend_u_px),
        })
    }

    /// Standard uncertainty of `width_mm`, mm: `width_u_px` at this measurement's own scale
    /// (`width_mm / width_px`, the camera model's, or the substrate plane's once placed).
    pub fn width_u_mm(&self) -> f64 {
        if self.width_px > 0.0 {
            self.width_u_px * self.width_mm / self.width_px
        } else {
            f64::INFINITY
        }
    }
}

/// Everything one frame produced: the measurement or its reason, and what an overlay draws.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameAnalysis {
    /// The measurement, or why there is none.
    pub outcome: Result<Measurement, Reason>,
    /// Hough lines after step 7, ROI px.
    pub lines: FilteredLines,
    /// The two edges used, after refinement, ROI px.
    pub edges: Option<EdgePair>,
    /// The ROI's raw brightness, 0–255 of full scale ([`gray::GrayRoi::raw_level`]); `None`
    /// for frames that were not converted.
    pub raw_level: Option<f64>,
    /// The W2 alternatives (`[layer] previous_bead_side` other than `none`): what the frame
    /// measures with the earlier bead on either side, and which side the image suggests.
    /// [`FrameAnalysis::with_previous_bead`] picks one once the bead is known.
    pub w2: Option<Box<W2Analysis>>,
    /// With a faint edge (outcome [`Reason::FaintEdge`]): the stronger edge, which the
    /// recording pairs with the filtered width.
    pub one_edge: Option<OneEdge>,
}

/// One way of measuring a frame: the outcome and the edges it used.
#[derive(Clone, Debug, PartialEq)]
pub struct PatternOutcome {
    /// The measurement, or why there is none.
    pub outcome: Result<Measurement, Reason>,
    /// The two edges used, after refinement, ROI px.
    pub edges: Option<EdgePair>,
}

/// A frame measured as a W2 bead (step 8b).
#[derive(Clone, Debug, PartialEq)]
pub struct W2Analysis {
    /// What the cross profile says about the sides.
    pub evidence: previous_bead::SideEvidence,
    /// With the earlier bead on the left (`None`: not computed).
    pub left: Option<PatternOutcome>,
    /// With the earlier bead on the right.
    pub right: Option<PatternOutcome>,
    /// With the earlier bead on the left beyond another boundary the cross profile offers
    /// ([`previous_bead::CrossProfile::w2_other_edges`]), the measured ones, nearest C0 first.
    pub left_others: Vec<PatternOutcome>,
    /// The same with the earlier bead on the right.
    pub right_others: Vec<PatternOutcome>,
}

impl FrameAnalysis {
    /// An analysis with no lines, for frames that never reached the pipeline.
    pub fn failed(reason: Reason) -> Self {
        FrameAnalysis {
            outcome: Err(reason),
            lines: FilteredLines::default(),
            edges: None,
            raw_level: None,
            w2: None,
            one_edge: None,
        }
    }

    /// This frame's vote on where its bead's earlier neighbour lies: `Some(side)` (`side`
    /// `None`: no earlier bead seen) when the W2 stage ran and the frame measured as W1 or as
    /// either W2 alternative; `None` otherwise (a bead's first frames, before the bead
    /// reaches C0, show no bead at all).
    pub fn side_vote(&self) -> Option<Option<BeadSide>> {
        let w2 = self.w2.as_ref()?;
        let alternative = |p: &Option<PatternOutcome>| p.as_ref().is_some_and(|p| p.outcome.is_ok());
        (self.outcome.is_ok() || alternative(&w2.left) || alternative(&w2.right)).then_some(w2.evidence.side)
    }

    /// The W2 readings of this frame beyond the cross profile's other boundaries on `side`
    /// ([`W2Analysis::left_others`]), measured; none without the W2 stage.
    pub fn other_boundaries(&self, side: BeadSide) -> &[PatternOutcome] {
        match (self.w2.as_deref(), side) {
            (Some(w), BeadSide::Left) => &w.left_others,
            (Some(w), BeadSide::Right) => &w.right_others,
            (None, _) => &[],
        }
    }

    /// This frame with `p` as its outcome and edges.
    pub fn with_pattern(mut self, p: PatternOutcome) -> FrameAnalysis {
        self.outcome = p.outcome;
        self.edges = p.edges;
        self
    }

    /// This frame measured with the earlier bead on `side` (W2), or as it is (W1, `None`). A
    /// frame whose W2 alternative for `side` was not computed stays as it is.
    pub fn with_previous_bead(mut self, side: Option<BeadSide>) -> FrameAnalysis {
        let chosen = match (side, self.w2.as_mut()) {
            (Some(BeadSide::Left), Some(w)) => w.left.take(),
            (Some(BeadSide::Right), Some(w)) => w.right.take(),
            _ => None,
        };
        if let Some(p) = chosen {
            self.outcome = p.outcome;
            self.edges = p.edges;
        }
        self
    }
}

/// What the travel direction sets for one frame: the edge normal and the Hough window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameGeometry {
    /// Travel direction φ in the image, rad.
    pub travel_direction_rad: f64,
    /// Edge normal angle θ_c, rad.
    pub theta_c_rad: f64,
    /// Hough accumulator for this ROI and direction.
    pub hough_window: HoughWindow,
}

impl FrameGeometry {
    /// The geometry of travel direction `travel` (rad, in the image) in `roi`, with the Hough
    /// settings `h`.
    pub fn new(h: &hough::HoughParams, roi: &RoiRect, travel: f64) -> FrameGeometry {
        let theta_c = edge_normal_angle_rad(travel);
        // The ROI's extent along travel: the length of a travel-direction chord.
        let (dx, dy) = (travel.cos().abs(), travel.sin().abs());
        let extent = (roi.width as f64 / dx.max(1e-9)).min(roi.height as f64 / dy.max(1e-9));
        let vote_threshold = h.vote_threshold.unwrap_or((h.vote_fraction * extent).floor() as u32);
        let window = h.theta_window_deg.to_radians();
        let hough_window = HoughWindow {
            rho_step_px: h.rho_resolution_px,
            theta_step_rad: h.theta_resolution_deg.to_radians(),
            theta_min_rad: theta_c - window,
            // A hair past the end so that θ_c + window is voted for despite rounding.
            theta_max_rad: theta_c + window + 1e-9,
            vote_threshold,
            max_lines: h.max_lines,
        };
        FrameGeometry { travel_direction_rad: travel, theta_c_rad: theta_c, hough_window }
    }
}

/// Steps 1 to 10 set up for one recording: config checked against the frame size.
#[derive(Clone, Debug)]
pub struct Pipeline {
    params: PipelineParams,
    /// The ROI in the frame.
    pub roi: RoiRect,
    /// C0 in ROI px.
    pub c0_roi: PointPx,
    /// Travel direction φ in the image, rad.
    pub travel_direction_rad: f64,
    /// Edge normal angle θ_c, rad.
    pub theta_c_rad: f64,
    /// Hough accumulator for this ROI.
    pub hough_window: HoughWindow,
    /// The ROI's width and height, px: a width's end points lie within it, and its diagonal
    /// is the widest plausible bead when `width.max_width_px` is 0.
    roi_size_px: [f64; 2],
    /// The camera.
    pub camera: PinholeCamera,
    /// How much step 3's smoothing inflates the variance of a mean of step 9's points along
    /// an edge (`GaussianParams::noise_inflation` at `step_px`).
    noise_inflation: f64,
    frame_width: u32,
    frame_height: u32,
}

impl Pipeline {
    /// Checks `params` against `frame_width × frame_height` frames.
    ///
    /// # Errors
    /// [`SetupError`] if the ROI leaves the frame or C0 the ROI.
    pub fn new(params: &PipelineParams, frame_width: u32, frame_height: u32) -> Result<Pipeline, SetupError> {
        let roi = roi::resolve_roi(&params.roi, frame_width, frame_height)?;
        let [u, v] = params.measure.c0_px;
        let c0_roi = roi.to_roi(PointPx::new(u, v));
        if !roi.contains_roi_point(c0_roi) {
            return Err(SetupError::C0OutsideRoi { c0: params.measure.c0_px, roi: params.roi });
        }
        let travel = params.measure.travel_direction_deg.to_radians();
        let geometry = FrameGeometry::new(&params.hough, &roi, travel);
        Ok(Pipeline {
            camera: PinholeCamera::new(&params.camera, frame_width, frame_height),
            params: params.clone(),
            roi,
            c0_roi,
            travel_direction_rad: geometry.travel_direction_rad,
            theta_c_rad: geometry.theta_c_rad,
            hough_window: geometry.hough_window,
            roi_size_px: [f64::from(roi.width), f64::from(roi.height)],
            noise_inflation: params.gaussian.noise_inflation(params.subpixel.sample_step_px()),
            frame_width,
            frame_height,
        })
    }

    /// The params in effect.
    pub fn params(&self) -> &PipelineParams {
        &self.params
    }

    /// How much step 3's smoothing inflates the variance of a mean of step 9's points along an
    /// edge, the least inflation of each refined edge's line fit
    /// ([`subpixel::refine_edge`]'s `noise_inflation`).
    pub fn noise_inflation(&self) -> f64 {
        self.noise_inflation
    }

    /// Runs steps 1 to 10 on one decoded frame, with the configured travel direction.
    pub fn measure(&self, frame: &DynamicImage) -> FrameAnalysis {
        let geometry = FrameGeometry {
            travel_direction_rad: self.travel_direction_rad,
            theta_c_rad: self.theta_c_rad,
            hough_window: self.hough_window,
        };
        self.measure_with(frame, &geometry)
    }

    /// Runs steps 1 to 10 with the travel direction of this frame, `travel_direction_rad` in
    /// the image (e.g. from the robot's motion): it steers the threshold band, the Hough θ
    /// window, the line filter and the measuring line.
    pub fn measure_along(&self, frame: &DynamicImage, travel_direction_rad: f64) -> FrameAnalysis {
        self.measure_with(frame, &FrameGeometry::new(&self.params.hough, &self.roi, travel_direction_rad))
    }

    fn measure_with(&self, frame: &DynamicImage, geometry: &FrameGeometry) -> FrameAnalysis {
        if frame.width() != self.frame_width || frame.height() != self.frame_height {
            return FrameAnalysis::failed(Reason::SizeMismatch { width: frame.width(), height: frame.height() });
        }
        WORKSPACE.with(|ws| {
            let mut buffers = ws.take();
            let analysis = self.measure_in(frame, geometry, &mut buffers);
            ws.set(buffers);
            analysis
        })
    }

    /// Steps 1 to 10, the working images built in `ws`'s buffers and handed back to it.
    fn measure_in(&self, frame: &DynamicImage, geometry: &FrameGeometry, ws: &mut Workspace) -> FrameAnalysis {
        let c = &self.params;
        // 1–2. Gray ROI.
        let gray = match gray::to_gray_reusing(frame, &self.roi, &c.gray, std::mem::take(&mut ws.gray)) {
            Ok(g) => g,
            Err(gray::GrayError::UnsupportedFormat(f)) => return FrameAnalysis::failed(Reason::UnsupportedFormat(f)),
        };
        let raw_level = Some(gray.raw_level);
        // The arc is off (between beads): nothing to measure, steps 3–10 are skipped.
        if gray.raw_level < c.arc_on_level {
            ws.gray = gray.plane.data;
            return FrameAnalysis { raw_level, ..FrameAnalysis::failed(Reason::ArcOff) };
        }
        if gray.saturated_fraction > c.measure.max_saturated_fraction {
            ws.gray = gray.plane.data;
            return FrameAnalysis {
                raw_level,
                ..FrameAnalysis::failed(Reason::Saturated { fraction: gray.saturated_fraction })
            };
        }
        // 3–4. Smoothing and adaptive threshold, fused row by row.
        let (smoothed, thresholded) = threshold::smooth_and_threshold(
            &gray.plane,
            &c.gaussian,
            self.c0_roi,
            geometry.travel_direction_rad,
            c.measure.polarity,
            &c.threshold,
            std::mem::take(&mut ws.smoothed),
            std::mem::take(&mut ws.mask),
        );
        ws.gray = gray.plane.data;
        let mask = thresholded.mask;
        // 5. Edges.
        let edges = canny::canny_reusing(&mask, &c.canny, std::mem::take(&mut ws.edges));
        ws.mask = mask.data;
        // 6. Lines.
        let lines = hough::hough_lines_reusing(&edges, &geometry.hough_window, &mut ws.accumulator);
        let analysis = self.lines_to_width(&lines, &edges, &smoothed, geometry.theta_c_rad);
        ws.edges = edges.data;
        ws.smoothed = smoothed.data;
        FrameAnalysis { raw_level, ..analysis }
    }

    /// Step 9 on one edge line whose inside is `polarity` (the bead's own, or the opposite
    /// where an earlier bead is brighter than the current bead's toe): the line moved onto the
    /// intensity edge (a stronger edge looked for up to `reach_px` outside it), whether that
    /// worked (without, the line as it is) and how well its place is known.
    fn refine_as(
        &self,
        line: EdgeLine,
        smoothed: &crate::base::grid::Plane,
        polarity: Polarity,
        reach_px: f64,
    ) -> RefinedEdge {
        let c = &self.params;
        let unrefined = RefinedEdge { line, found: line, refinement: None, correction: None, polarity };
        if !c.subpixel.enabled {
            return unrefined;
        }
        let mm_per_px = self.camera.mm_per_px();
        let origin = self.roi.to_frame(PointPx::new(0.0, 0.0));
        match subpixel::refine_edge(
            smoothed,
            &line,
            self.c0_roi,
            polarity,
            mm_per_px,
            reach_px,
            origin,
            self.noise_inflation,
            &c.subpixel,
        ) {
            Some(edge) => {
                RefinedEdge { line: edge.line, found: line, refinement: Some(edge), correction: None, polarity }
            }
            None => unrefined,
        }
    }

    /// Step 9c on a refined gradient edge of a pair: `line` moved onto the toe by the offset
    /// the bead's sloping brightness gives its gradient maximum (`other` the pair's other
    /// edge); as it is when the correction is off, the edge unrefined or toe-fitted, or the
    /// levels give no offset. An edge refined with the opposite polarity (a W2 boundary where
    /// the earlier bead is the brighter) is moved the same way: the current bead's falloff
    /// towards its toe pushes that boundary's gradient maximum outwards (on the 0.445 mm/px
    /// camera by about half a pixel).
    fn slope_corrected(
        &self,
        line: RefinedEdge,
        other: &RefinedEdge,
        smoothed: &crate::base::grid::Plane,
    ) -> RefinedEdge {
        let p = &self.params.subpixel;
        let applies = p.enabled && p.slope_correction && p.edge == subpixel::EdgeModel::Gradient;
        if !(applies && line.refined()) {
            return line;
        }
        let sigma_start_px = self.params.gaussian.sigma_px.hypot(subpixel::OPTICS_SIGMA_START_PX);
        // An edge refined with the opposite polarity is a rising boundary to an earlier bead
        // (`w2_outcome`): it keeps `outside_share`, as beyond it lies that bead's dome.
        let opposite_polarity = line.polarity != self.params.measure.polarity;
        let outside_share = if opposite_polarity { p.outside_share } else { p.slope_outside_share };
        let profile = subpixel::SlopeProfile { sigma_start_px, outside_share };
        let offset = subpixel::slope_offset(smoothed, &line.line, &other.line, self.c0_roi, line.polarity, profile, p);
        match offset {
            Some(o) => RefinedEdge {
                line: subpixel::moved_outwards(&line.line, self.c0_roi, o.offset_px),
                correction: Some(o),
                ..line
            },
            None => line,
        }
    }

    /// Steps 9c, 9d, 8 (width) and 10 on two refined edges, `line1` on the `−n` side.
    fn pair_outcome(
        &self,
        line1: RefinedEdge,
        line2: RefinedEdge,
        theta_c_rad: f64,
        smoothed: &crate::base::grid::Plane,
    ) -> PatternOutcome {
        // 9c. Each gradient edge onto the toe.
        let (line1, line2) =
            (self.slope_corrected(line1, &line2, smoothed), self.slope_corrected(line2, &line1, smoothed));
        // 9d. The pair's mid-line onto the arc its edges share at the measuring line, or each
        // edge onto its own where they bend apart.
        let bend = match (line1.refinement, line2.refinement) {
            (Some(e1), Some(e2)) => curvature::bend_shift([&e1.line, &e2.line], [&e1.moments, &e2.moments]),
            _ => None,
        };
        let pair = match bend {
            Some(b) => EdgePair {
                line1: curvature::shifted(&line1.line, b.offsets_px[0]),
                line2: curvature::shifted(&line2.line, b.offsets_px[1]),
            },
            None => EdgePair { line1: line1.line, line2: line2.line },
        };
        let sample = match width::measure_width(&pair, self.c0_roi, theta_c_rad, self.roi_size_px, &self.params.width) {
            Ok(s) => s,
            Err(f) => return PatternOutcome { outcome: Err(width_reason(f)), edges: Some(pair) },
        };
        // 10. Millimetres through the pinhole model.
        let p1 = self.roi.to_frame(sample.p1);
        let p2 = self.roi.to_frame(sample.p2);
        let unrefined_u_px = self.params.subpixel.unrefined_u_px;
        let measurement = Measurement {
            width_px: sample.width_px,
            width_mm: self.camera.distance_between_mm(p1, p2),
            p1,
            p2,
            center: self.roi.to_frame(sample.center),
            refined: line1.refined() && line2.refined(),
            width_u_px: line1
                .u_px(unrefined_u_px)
                .hypot(line2.u_px(unrefined_u_px))
                .hypot(bend.map_or(0.0, |b| b.width_u_px)),
            bend_u_px: bend.map_or(0.0, |b| b.u_px),
            edge_u_px: [line1.u_px(unrefined_u_px), line2.u_px(unrefined_u_px)],
            weak_boundary_share: None,
            block_jumps: [line1.refinement, line2.refinement]
                .iter()
                .flatten()
                .fold(BlockJumps::default(), |jumps, e| jumps.merged(&e.block_jumps)),
        };
        PatternOutcome { outcome: Ok(measurement), edges: Some(pair) }
    }

    /// Step 8b: the frame as a W2 bead with the earlier bead on each possible side; the edge
    /// on the other side is the nearest supported line there (`nearest`, refined: on the `−n`
    /// side, on the `+n` side), the edge on the earlier bead's side the cross profile's first
    /// step. Each alternative measured gets step 9b's cover test (`memo`); on a `hidden`
    /// measuring line (step 9b) the other boundaries are not measured: they would be
    /// `obscured` with the rule's.
    fn w2_analysis(
        &self,
        hidden: bool,
        nearest: (Option<RefinedEdge>, Option<RefinedEdge>),
        profile: Option<&CrossProfile>,
        smoothed: &crate::base::grid::Plane,
        theta_c_rad: f64,
        memo: &mut ContrastMemo<'_>,
    ) -> Option<Box<W2Analysis>> {
        let c = &self.params;
        let sides: &[BeadSide] = match c.previous_bead_side {
            PreviousBeadSide::None => return None,
            PreviousBeadSide::Auto => &[BeadSide::Left, BeadSide::Right],
            PreviousBeadSide::Left => &[BeadSide::Left],
            PreviousBeadSide::Right => &[BeadSide::Right],
        };
        let profile = profile?;
        let mut out = W2Analysis {
            evidence: profile.neighbour_side(&c.w2),
            left: None,
            right: None,
            left_others: Vec::new(),
            right_others: Vec::new(),
        };
        for &side in sides {
            let measure = |edge: ProfileEdge, memo: &mut ContrastMemo<'_>| {
                self.w2_outcome(edge, nearest, smoothed, theta_c_rad, memo)
            };
            let chosen = profile.w2_edge(side, &c.w2);
            let result = match chosen {
                Some(edge) => measure(edge, memo),
                None => PatternOutcome { outcome: Err(Reason::NoEdgePair), edges: None },
            };
            // (None beside a bead's own edge: the profile offers other boundaries only where
            // its first strong step lies as far out as an earlier bead's far edge.)
            let others: Vec<PatternOutcome> = if hidden {
                Vec::new()
            } else {
                profile
                    .w2_other_edges(side, chosen, &c.w2)
                    .into_iter()
                    .map(|edge| measure(edge, memo))
                    .filter(|p| p.outcome.is_ok())
                    .collect()
            };
            match side {
                BeadSide::Left => (out.left, out.left_others) = (Some(result), others),
                BeadSide::Right => (out.right, out.right_others) = (Some(result), others),
            }
        }
        Some(Box::new(out))
    }

    /// One W2 alternative: the earlier bead beyond the cross profile's `edge`, the other edge
    /// the nearest supported line on the free side (`nearest`, refined), with step 9b's cover
    /// test (`memo`).
    fn w2_outcome(
        &self,
        edge: ProfileEdge,
        nearest: (Option<RefinedEdge>, Option<RefinedEdge>),
        smoothed: &crate::base::grid::Plane,
        theta_c_rad: f64,
        memo: &mut ContrastMemo<'_>,
    ) -> PatternOutcome {
        let c = &self.params;
        // A rising weak boundary (an earlier bead brighter than the toe) has its contrast
        // where the two beads' levels differ, which changes along travel with the current
        // bead's glow: at C0 it is small by nature, so only the free edge is judged for cover.
        let rising_boundary = edge.weak && edge.rising;
        let polarity = match (edge.rising, c.measure.polarity) {
            (false, p) => p,
            (true, Polarity::Bright) => Polarity::Dark,
            (true, Polarity::Dark) => Polarity::Bright,
        };
        let own = self.refine_as(self.profile_line(edge, theta_c_rad), smoothed, polarity, 0.0);
        // line1 is on the −n side (right), line2 on the +n side (left); the free edge is the
        // nearest line on the other side, and that side's own nearest line (if any) on this one.
        let (line1, line2, free, own_side) = match (edge.side, nearest) {
            (BeadSide::Left, (Some(line1), own_side)) => (line1, own, line1, own_side),
            (BeadSide::Right, (own_side, Some(line2))) => (own, line2, line2, own_side),
            _ => return PatternOutcome { outcome: Err(Reason::NoEdgePair), edges: None },
        };
        // A free edge that stands in for a missing line (step 8c) is measured only where it
        // shows along its line, against the Hough line on the earlier bead's side where there
        // is one (the boundary `own` is weak by nature beside a warm earlier bead).
        let reference = own_side.filter(RefinedEdge::voted).unwrap_or(own);
        if !self.shows_along(memo, free, reference) {
            return PatternOutcome { outcome: Err(Reason::NoEdgePair), edges: None };
        }
        let mut p = self.pair_outcome(line1, line2, theta_c_rad, smoothed);
        if let (Ok(m), true) = (&mut p.outcome, edge.weak) {
            let mut share = |l: &EdgeLine| memo.contrast(l).map_or(f64::INFINITY, |c| c.local_share());
            m.weak_boundary_share = Some(share(&own.found).min(share(&own.line)));
        }
        // Step 9b's cover test (a W2 alternative is not judged for a faint edge).
        let judged: &[RefinedEdge] = if rising_boundary { &[free] } else { &[line1, line2] };
        if p.outcome.is_ok() && judged.iter().any(|&e| self.edge_covered(memo, e)) {
            p.outcome = Err(Reason::Obscured);
        }
        p
    }

    /// The line across the measuring line at the cross profile's `edge`, along travel (no
    /// votes: it is not a Hough line).
    fn profile_line(&self, edge: ProfileEdge, theta_c_rad: f64) -> EdgeLine {
        let n = PointPx::new(theta_c_rad.cos(), theta_c_rad.sin());
        let t = edge.t_px();
        let at = PointPx::new(self.c0_roi.x + t * n.x, self.c0_roi.y + t * n.y);
        EdgeLine { rho_px: at.x * n.x + at.y * n.y, theta_rad: theta_c_rad, votes: 0 }
    }

    /// Step 8c: the nearest lines, a side without a supported line given the cross profile's
    /// first strong step there (`w2_min_step` of that side's strongest step), refined with the
    /// bead's polarity, when the other side has its line; as they are on a `hidden` measuring
    /// line (step 9b) or without a profile. A plume or a glare beside an edge can leave too
    /// few edge pixels near C0 for step 8's support where the edge itself is there; such a
    /// stand-in must show along its line ([`Pipeline::shows_along`]) to be measured.
    fn with_stand_in(
        &self,
        nearest: (Option<RefinedEdge>, Option<RefinedEdge>),
        hidden: bool,
        profile: Option<&CrossProfile>,
        smoothed: &crate::base::grid::Plane,
        theta_c_rad: f64,
    ) -> (Option<RefinedEdge>, Option<RefinedEdge>) {
        let Some(profile) = profile.filter(|_| !hidden) else { return nearest };
        let c = &self.params;
        let stand_in = |side: BeadSide| {
            let distance_px = profile.first_step(side, c.w2.w2_min_step * profile.strongest_step(side))?;
            let edge = ProfileEdge { side, distance_px, rising: false, weak: false };
            Some(self.refine_as(self.profile_line(edge, theta_c_rad), smoothed, c.measure.polarity, 0.0))
        };
        // line1 (the first) is on the −n side (right), line2 on the +n side (left).
        match nearest {
            (None, Some(line2)) => (stand_in(BeadSide::Right), Some(line2)),
            (Some(line1), None) => (Some(line1), stand_in(BeadSide::Left)),
            both_or_neither => both_or_neither,
        }
    }

    /// Whether `edge` is an edge along its line as well as at C0: a Hough line is; a stand-in
    /// from the cross profile (step 8c) where its contrast along the line, as found and as
    /// refined, is at least `min_local_contrast` of its contrast at C0 (what step 9b asks the
    /// other way round: a plume's rim or a blob beside the bead steps at C0 and little
    /// elsewhere) and of the pair's `other` edge's along its line (two levels of noise step
    /// alike at C0 and along).
    fn shows_along(&self, memo: &mut ContrastMemo<'_>, edge: RefinedEdge, other: RefinedEdge) -> bool {
        if edge.voted() {
            return true;
        }
        let share = self.params.measure.min_local_contrast;
        let Some(reference) = memo.contrast(&other.line).map(|k| k.along) else { return false };
        let along = |line: &EdgeLine, memo: &mut ContrastMemo<'_>| {
            memo.contrast(line).is_some_and(|k| k.along >= share * k.at_c0.max(reference))
        };
        along(&edge.found, memo) && along(&edge.line, memo)
    }

    /// Steps 7 to 10 on the lines of one frame.
    fn lines_to_width(
        &self,
        lines: &[EdgeLine],
        edges: &crate::base::grid::Mask,
        smoothed: &crate::base::grid::Plane,
        theta_c_rad: f64,
    ) -> FrameAnalysis {
        let c = &self.params;
        // 7. Line filter.
        let filtered = line_filter::filter_lines(lines, theta_c_rad, &c.lines);
        // 8. Nearest edge on each side of C0 that the edge map supports there.
        let (neg, pos) = width::nearest_edges(&filtered.accepted, edges, self.c0_roi, theta_c_rad, &c.width);
        // 9. Sub-pixel refinement of each edge, once (both patterns share the free edge); each
        // edge of the nearest pair also looks outside itself, within `reach_share` of the
        // pair's width, for a stronger edge (a faint edge the threshold missed).
        let n = PointPx::new(theta_c_rad.cos(), theta_c_rad.sin());
        let at_c0 = |line: Option<EdgeLine>| line.and_then(|l| width::intersect(&l, self.c0_roi, n));
        let reach_px = match (at_c0(neg), at_c0(pos)) {
            (Some(ta), Some(tb)) => c.subpixel.reach_share * (tb - ta).abs(),
            _ => 0.0,
        };
        let polarity = c.measure.polarity;
        let nearest = (
            neg.map(|l| self.refine_as(l, smoothed, polarity, reach_px)),
            pos.map(|l| self.refine_as(l, smoothed, polarity, reach_px)),
        );
        // 9b. What the frame shows of the edges at C0 (`contrast::pair_visibility`), each
        // line's contrast computed once for all patterns. A nearest line as found that has
        // lost its contrast at C0 means a covered measuring line: it hides the W2
        // alternatives' edges too, and a side without an edge makes the frame `obscured`.
        let mut memo = ContrastMemo::new(smoothed, self.c0_roi, n, c.measure.local_half_length_px);
        let hidden = [neg, pos].iter().flatten().any(|l| memo.covered(l, c.measure.min_local_contrast));
        // The cross profile, where step 8b or 8c reads it.
        let one_side_missing = neg.is_some() != pos.is_some();
        let profile = (c.previous_bead_side != PreviousBeadSide::None || (one_side_missing && !hidden)).then(|| {
            previous_bead::cross_profile(
                smoothed,
                self.c0_roi,
                theta_c_rad,
                c.measure.polarity,
                c.width.support_half_length_px,
            )
        });
        // 8c. A side without a supported line from the cross profile.
        let nearest = self.with_stand_in(nearest, hidden, profile.as_ref(), smoothed, theta_c_rad);
        // 8b. The same frame as a W2 bead (the bead's place in the layer is known later).
        let mut w2 = self.w2_analysis(hidden, nearest, profile.as_ref(), smoothed, theta_c_rad, &mut memo);
        let mut w1 = match nearest {
            (Some(line1), Some(line2))
                if self.shows_along(&mut memo, line1, line2) && self.shows_along(&mut memo, line2, line1) =>
            {
                self.pair_outcome(line1, line2, theta_c_rad, smoothed)
            }
            _ => PatternOutcome { outcome: Err(Reason::NoEdgePair), edges: None },
        };
        let mut one_edge = None;
        if w1.outcome.is_ok() && hidden {
            w1.outcome = Err(Reason::Obscured);
        }
        if let (true, Some(w)) = (hidden, w2.as_deref_mut()) {
            for p in [w.left.as_mut(), w.right.as_mut()].into_iter().flatten() {
                if matches!(p.outcome, Ok(_) | Err(Reason::NoEdgePair)) {
                    p.outcome = Err(Reason::Obscured);
                }
            }
        }
        if let (Ok(_), (Some(line1), Some(line2))) = (&w1.outcome, nearest) {
            match self.visibility(&mut memo, line1, line2) {
                Visibility::Clear => {}
                Visibility::Obscured => w1.outcome = Err(Reason::Obscured),
                Visibility::Faint { strong_is_p1 } => {
                    w1.outcome = Err(Reason::FaintEdge);
                    let (strong, weak) = if strong_is_p1 { (line1, line2) } else { (line2, line1) };
                    let strong = self.slope_corrected(strong, &weak, smoothed);
                    one_edge = self.one_edge(strong, strong_is_p1, n);
                }
            }
        }
        if let (Err(Reason::NoEdgePair), true) = (&w1.outcome, hidden) {
            w1.outcome = Err(Reason::Obscured);
        }
        FrameAnalysis { outcome: w1.outcome, lines: filtered, edges: w1.edges, raw_level: None, w2, one_edge }
    }

    /// Step 9b on the W1 pair of refined edges, `line1` on the `−n` side (the W2 alternatives
    /// are judged for cover alone, edge by edge: [`Pipeline::edge_covered`]).
    fn visibility(&self, memo: &mut ContrastMemo<'_>, line1: RefinedEdge, line2: RefinedEdge) -> Visibility {
        let m = &self.params.measure;
        let params = VisibilityParams {
            min_local_contrast: m.min_local_contrast,
            faint_edge_ratio: m.faint_edge_ratio,
            local_half_length_px: m.local_half_length_px,
        };
        let evidence = |e: RefinedEdge| EdgeEvidence { found: e.found, refined: e.line };
        contrast::pair_visibility(memo, [evidence(line1), evidence(line2)], PairKind::W1, &params)
    }

    /// Whether one edge, as found or as refined, has lost its contrast at C0 (step 9b's cover
    /// test on that edge alone).
    fn edge_covered(&self, memo: &mut ContrastMemo<'_>, edge: RefinedEdge) -> bool {
        let evidence = EdgeEvidence { found: edge.found, refined: edge.line };
        memo.edge_covered(&evidence, self.params.measure.min_local_contrast)
    }

    /// The stronger edge of a pair whose other edge is faint, where it crosses the measuring
    /// line (along `n`, unit) in the frame; `None` when it does not cross it.
    fn one_edge(&self, strong: RefinedEdge, is_p1: bool, n: PointPx) -> Option<OneEdge> {
        let t = width::intersect(&strong.line, self.c0_roi, n)?;
        let point = self.roi.to_frame(PointPx::new(self.c0_roi.x + t * n.x, self.c0_roi.y + t * n.y));
        // P1 lies on the −n side: the bead is towards +n from it.
        let inward = if is_p1 { n } else { PointPx::new(-n.x, -n.y) };
        let u_px = strong.u_px(self.params.subpixel.unrefined_u_px);
        Some(OneEdge { point, inward, is_p1, refined: strong.refined(), u_px })
    }
}

/// An edge line after steps 9 and 9c: the line, the line as found, step 9's edge (`None`: the
/// line stayed as found), step 9c's move and the polarity it was refined with.
#[derive(Clone, Copy, Debug, PartialEq)]
struct RefinedEdge {
    line: EdgeLine,
    /// The line before step 9.
    found: EdgeLine,
    refinement: Option<subpixel::SubpixelEdge>,
    /// Step 9c's move of the refined line outwards with the levels it was read from (`None`:
    /// not measured).
    correction: Option<edge_model::GradientOffset>,
    /// The bead's own, or the opposite where an earlier bead is brighter than the toe.
    polarity: Polarity,
}

impl RefinedEdge {
    fn refined(&self) -> bool {
        self.refinement.is_some()
    }

    /// Whether the line came from the Hough vote (the lines steps 8b and 8c place from the
    /// cross profile have no votes).
    fn voted(&self) -> bool {
        self.found.votes > 0
    }

    /// The standard uncertainty of the line's place at the measuring line, px
    /// (`unrefined_u_px` for a line as found).
    fn u_px(&self, unrefined_u_px: f64) -> f64 {
        let (moved, u, sensitivity) =
            self.correction.map_or((0.0, 0.0, 0.0), |o| (o.offset_px, o.offset_u_px, o.slope_sensitivity_px2()));
        self.refinement.map_or(unrefined_u_px, |e| e.offset_u_px(moved, u, sensitivity))
    }
}

/// Buffers reused from frame to frame on one thread: allocating and faulting in a few MB of
/// fresh pages per frame cost as much as a pipeline stage.
#[derive(Default)]
struct Workspace {
    gray: Vec<f32>,
    smoothed: Vec<f32>,
    mask: Vec<u8>,
    edges: Vec<u8>,
    accumulator: Vec<i32>,
}

thread_local! {
    static WORKSPACE: std::cell::Cell<Workspace> = std::cell::Cell::new(Workspace::default());
}

fn width_reason(f: WidthFailure) -> Reason {
    match f {
        WidthFailure::NoEdgePair => Reason::NoEdgePair,
        WidthFailure::ImplausibleWidth => Reason::ImplausibleWidth,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::special::erf;
    use image::{GrayImage, Luma};

    /// A band of `width_px` along travel direction `travel_deg` through `(cx + offset, cy)`,
    /// edges blurred by σ = 0.8 px, bead 200 on substrate 40 (or inverted for dark).
    fn band_frame(width_px: f64, travel_deg: f64, offset_px: f64, dark: bool) -> DynamicImage {
        let (w, h) = (240u32, 180u32);
        let phi = travel_deg.to_radians();
        let n = (phi.sin(), -phi.cos());
        let (cx, cy) = (120.0 + offset_px, 90.0);
        let step = |d: f64| 0.5 * (1.0 + erf(d / (0.8 * std::f64::consts::SQRT_2)));
        DynamicImage::ImageLuma8(GrayImage::from_fn(w, h, |x, y| {
            let q = (x as f64 - cx) * n.0 + (y as f64 - cy) * n.1;
            let inside = step(width_px / 2.0 - q.abs());
            let v = if dark { 200.0 - 160.0 * inside } else { 40.0 + 160.0 * inside };
            Luma([v.round() as u8])
        }))
    }

    fn config(travel_deg: f64, dark: bool, subpixel: bool) -> PipelineParams {
        let mut c = PipelineParams {
            roi: roi::RoiParams { x: 10, y: 10, width: 220, height: 160 },
            ..PipelineParams::default()
        };
        c.measure.c0_px = [120.0, 90.0];
        c.measure.travel_direction_deg = travel_deg;
        c.measure.polarity = if dark { threshold::Polarity::Dark } else { threshold::Polarity::Bright };
        c.subpixel.enabled = subpixel;
        c
    }

    #[test]
    fn analytic_bands_measure_within_a_third_of_a_pixel() {
        for &travel in &[82.0, 90.0, 93.5, 99.0] {
            for &width in &[24.3, 57.75, 101.5] {
                for &dark in &[false, true] {
                    let frame = band_frame(width, travel, 3.3, dark);
                    let p = Pipeline::new(&config(travel, dark, true), 240, 180).unwrap();
                    let m = p
                        .measure(&frame)
                        .outcome
                        .unwrap_or_else(|r| panic!("travel {travel} width {width} dark {dark}: {r:?}"));
                    assert!(
                        (m.width_px - width).abs() <= 0.3,
                        "travel {travel} width {width} dark {dark}: measured {}",
                        m.width_px
                    );
                    assert!(m.refined);
                    // The centre lies 3.3 px off C0 along the measuring direction.
                    let off = m.center.distance(PointPx::new(120.0, 90.0));
                    assert!((off - 3.3).abs() <= 0.3, "centre offset {off}");
                }
            }
        }
    }

    #[test]
    fn dissertation_pipeline_without_subpixel_is_within_hough_quantisation() {
        for &travel in &[86.0, 90.0, 95.0] {
            let frame = band_frame(57.75, travel, 0.0, false);
            let p = Pipeline::new(&config(travel, false, false), 240, 180).unwrap();
            let m = p.measure(&frame).outcome.unwrap();
            assert!(!m.refined);
            assert!((m.width_px - 57.75).abs() <= 2.0, "travel {travel}: {}", m.width_px);
        }
    }

    #[test]
    fn saturated_and_empty_frames_have_reasons() {
        let p = Pipeline::new(&config(90.0, false, true), 240, 180).unwrap();
        let white = DynamicImage::ImageLuma8(GrayImage::from_pixel(240, 180, Luma([255])));
        assert!(matches!(p.measure(&white).outcome, Err(Reason::Saturated { .. })));
        let flat = DynamicImage::ImageLuma8(GrayImage::from_pixel(240, 180, Luma([90])));
        assert_eq!(p.measure(&flat).outcome, Err(Reason::NoEdgePair));
        let small = DynamicImage::ImageLuma8(GrayImage::new(100, 100));
        assert!(matches!(p.measure(&small).outcome, Err(Reason::SizeMismatch { width: 100, height: 100 })));
    }

    #[test]
    fn reasons_read_back_from_their_code() {
        let all = [
            Reason::DecodeError("PNG truncated: x".into()),
            Reason::SizeMismatch { width: 100, height: 80 },
            Reason::UnsupportedFormat("Rgba32F".into()),
            Reason::Saturated { fraction: 0.35 },
            Reason::NoEdgePair,
            Reason::Obscured,
            Reason::FaintEdge,
            Reason::OneEdge,
            Reason::ImplausibleWidth,
            Reason::Outlier,
            Reason::WarmUp,
            Reason::ArcOff,
            Reason::NewNormal,
        ];
        for r in all {
            let back = Reason::from_code(&r.code()).unwrap_or_else(|| panic!("{} does not read back", r.code()));
            assert_eq!(back.code(), r.code());
            assert_eq!(back.kind(), r.kind());
            assert!(r.code().starts_with(r.kind()));
        }
        assert_eq!(Reason::from_code("saturated: 35% of ROI"), Some(Reason::Saturated { fraction: 0.35 }));
        for bad in ["", "no_edge_pair: x", "saturated: lots", "size_mismatch: 3", "what"] {
            assert_eq!(Reason::from_code(bad), None, "{bad}");
        }
    }

    #[test]
    fn setup_rejects_c0_outside_the_roi() {
        let mut c = config(90.0, false, true);
        c.measure.c0_px = [5.0, 5.0];
        assert!(matches!(Pipeline::new(&c, 240, 180), Err(SetupError::C0OutsideRoi { .. })));
        assert!(matches!(Pipeline::new(&c, 100, 100), Err(SetupError::RoiOutsideFrame { .. })));
    }

    /// The smoothed plane step 3 would hand on for a bead band of `width_px` across travel
    /// 90° in `config`'s ROI (ROI px, C0 at (110, 80)), edges blurred by σ = 1 px, bead 200 on
    /// substrate 40; with `blob` the +n edge is there only within 6 px of C0 along travel, the
    /// bead's level reaching three times as far out elsewhere (a step at C0 and none along).
    fn band_plane(width_px: f64, blob: bool) -> crate::base::grid::Plane {
        let (w, h) = (220usize, 160usize);
        let step = |d: f64| 0.5 * (1.0 + erf(d / std::f64::consts::SQRT_2));
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                // Travel 90°: n = (1, 0), along travel the rows.
                let q = x - 110.0;
                let half = if blob && q > 0.0 && (y - 80.0).abs() > 6.0 { 1.5 * width_px } else { width_px / 2.0 };
                (40.0 + 160.0 * step(half - q.abs())) as f32
            })
            .collect();
        crate::base::grid::Plane::from_vec(w, h, data).unwrap()
    }

    /// A side without its line gets the profile's step there, refined onto the edge (within
    /// 0.2 px), as a line without votes that shows along its line; none on a hidden measuring
    /// line; a step at C0 that does not go on along the line does not show, but with
    /// `min_local_contrast = 0` it does; a Hough line always does.
    #[test]
    fn a_side_without_its_line_stands_in_where_it_shows_along() {
        let mut c = config(90.0, false, true);
        let p = Pipeline::new(&c, 240, 180).unwrap();
        let theta = edge_normal_angle_rad(90f64.to_radians());
        let n = PointPx::new(theta.cos(), theta.sin());
        // A Hough line (50 votes) across the measuring line `distance_px` out on `side`.
        let hough_line = |side: BeadSide, distance_px: i64| EdgeLine {
            votes: 50,
            ..p.profile_line(ProfileEdge { side, distance_px, rising: false, weak: false }, theta)
        };
        let width = 40.0;
        assert!(n.x > 0.99, "travel 90°: n along +x");
        for (blob, shows) in [(false, true), (true, false)] {
            let plane = band_plane(width, blob);
            let profile = previous_bead::cross_profile(&plane, p.c0_roi, theta, c.measure.polarity, 15.0);
            // The Hough line on the −n side, none on the +n side.
            let voted = p.refine_as(hough_line(BeadSide::Right, 20), &plane, c.measure.polarity, 0.0);
            let nearest = (Some(voted), None);
            let (line1, line2) = p.with_stand_in(nearest, false, Some(&profile), &plane, theta);
            assert_eq!(line1, Some(voted), "blob {blob}: the voted side as it was");
            let stand_in = line2.unwrap_or_else(|| panic!("blob {blob}: a stand-in on the +n side"));
            assert!(!stand_in.voted());
            let t = width::intersect(&stand_in.line, p.c0_roi, n).unwrap();
            if !blob {
                assert!((t - width / 2.0).abs() <= 0.2, "the stand-in at t = {t}");
            }
            let mut memo = ContrastMemo::new(&plane, p.c0_roi, n, c.measure.local_half_length_px);
            assert_eq!(p.shows_along(&mut memo, stand_in, voted), shows, "blob {blob}");
            assert!(p.shows_along(&mut memo, voted, stand_in), "blob {blob}: a Hough line shows");
            assert_eq!(p.with_stand_in(nearest, true, Some(&profile), &plane, theta), nearest, "hidden");
        }
        c.measure.min_local_contrast = 0.0;
        let p0 = Pipeline::new(&c, 240, 180).unwrap();
        let plane = band_plane(width, true);
        let profile = previous_bead::cross_profile(&plane, p0.c0_roi, theta, c.measure.polarity, 15.0);
        let voted = p0.refine_as(hough_line(BeadSide::Right, 20), &plane, c.measure.polarity, 0.0);
        let (_, stand_in) = p0.with_stand_in((Some(voted), None), false, Some(&profile), &plane, theta);
        let mut memo = ContrastMemo::new(&plane, p0.c0_roi, n, c.measure.local_half_length_px);
        assert!(p0.shows_along(&mut memo, stand_in.unwrap(), voted), "every stand-in shows without step 9b");
    }
}
