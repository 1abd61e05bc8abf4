//! Synthetic deposition recordings with ground truth.
//!
//! A top view of the bead right behind the pool, as the dissertation's cameras see it
//! (Figures 2.14, 5.1, 7.13): the Xiris XVC-1000 (1280×1024, 8-bit, 35 mm lens, 6.8 µm pixels)
//! or the NIT Tachyon 16k (128×128, 14-bit counts in 16-bit words, 32 mm lens, 50 µm pixels),
//! both 285 mm above the substrate.
//!
//! Scene, in substrate millimetres. The torch moves along the travel direction `d` at
//! `travel_speed_mm_s`; the pool sits `pool_ahead_mm` ahead of C0. A bead point at image
//! position `s` along `d` (px from C0, + towards the pool) lies at `ξ = v·t + (s − s_pool)·gsd`
//! along the path and was deposited when the pool passed it, so a wire-feed step at time
//! `t_step` widens the bead for `ξ > v·t_step` (over `step_ramp_mm`). Its edges are at
//! `q = c(ξ) ± w(ξ)/2` across the path (`q` along `n = (sin φ, −cos φ)`, the pipeline's
//! measuring direction), so the truth at C0 is `w(ξ₀)`, `C = C0 + c(ξ₀)·n`, `ξ₀ = v·t − s_pool·gsd`.
//! Each edge is a step blurred by the optics (Gaussian, `edge_blur_px`): the true edge is its
//! inflection point.
//!
//! The edge profile ([`SynthEdge`], `SynthParams::edge`) varies how the bead's brightness
//! falls towards its toes, from the flat dome (the default) to a half-round cap
//! `√(1 − (off/h)²)` whose brightness meets the substrate's at the toe; how much the optics
//! blur an edge; and the infrared camera's image lag, a share of the previous frame's reading
//! left in each frame. Whatever the profile, the true edge (`truth.csv`) is the bead's toe,
//! where the bead meets the substrate: `|off| = h` in the sharp image, before the blur. For
//! the flat dome that is the blurred step's inflection point; for a rounded bead it lies
//! outside the steepest point of the blurred profile.
//!
//! Noises: the bead glows and cools with distance from the pool; arc glare around the pool
//! with CMT flicker; short-circuit flashes that saturate most of the frame (truth
//! `measurable = 0`); spatter streaks; drifting fumes that dim the scene; a slow light
//! variation; sensor noise (read plus shot). An earlier, cooler bead lies beside the current one.
//!
//! The bead's shading (substrate, glow, dome, arc-off light, sensor noise) is [`shading`]'s,
//! shared with the ray-cast robot deposition ([`deposition`]); both recordings are written by
//! [`writer`].

pub mod deposition;
mod error;
pub mod evaluate;
pub mod shading;
pub mod writer;

pub use error::SynthError;

use std::f64::consts::PI;
use std::path::Path;

use image::{DynamicImage, GrayImage, ImageBuffer, Luma};
use serde::Serialize;

use crate::base::grid::PointPx;
use crate::base::rng::{hash2, unit, Rng};
use crate::io::SinkError;
use crate::vision::camera::{CameraParams, PinholeCamera};
use shading::BeadShading;
use writer::{RecordingFiles, SynthRecording};
/// Which camera the recording imitates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SynthCamera {
    /// Xiris XVC-1000: 1280×1024 8-bit.
    Xiris,
    /// NIT Tachyon 16k: 128×128, 14-bit counts in 16-bit PNG.
    Nit,
    /// A 640×480 8-bit video camera with the Xiris' optics and pixels binned 2×2 (13.6 µm,
    /// 0.111 mm/px), the format of the dissertation's 30 frames/s recordings.
    Vga,
}

/// What to render.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthParams {
    /// Camera imitated.
    pub camera: SynthCamera,
    /// Frames to render.
    pub frames: usize,
    /// Frame rate, frames/s.
    pub fps: f64,
    /// Seed of every random choice; the same seed renders the same recording.
    pub seed: u64,
    /// Torch speed, mm/s.
    pub travel_speed_mm_s: f64,
    /// Bead width before the wire-feed step, mm.
    pub width_mm: f64,
    /// Bead width after the step, mm (equal to `width_mm` for a constant bead).
    pub step_width_mm: f64,
    /// When the width change reaches the measuring line, as a share of the recording (0 to 1).
    pub step_at: f64,
    /// Path length over which the width ramps to its new value, mm.
    pub step_ramp_mm: f64,
    /// Amplitude of the centerline wander, mm.
    pub wander_mm: f64,
    /// Wavelength of the wander along the path, mm.
    pub wander_period_mm: f64,
    /// Travel direction in the image, degrees (90 = +v).
    pub travel_direction_deg: f64,
    /// Draw an earlier bead beside the current one.
    pub neighbour: bool,
    /// Probability that a frame is a short-circuit flash.
    pub saturation_rate: f64,
    /// Noise sources on (glare, flicker, spatter, fumes, light, sensor noise).
    pub noise: bool,
    /// Beads in the recording (a layer): each `frames` long, `gap_frames` of arc-off between.
    /// The first bead meets the substrate on both edges (pattern W1); every later one lies
    /// beside the earlier bead (W2, `neighbour`).
    pub beads: usize,
    /// Arc-off frames between beads.
    pub gap_frames: usize,
    /// Layers of `beads` beads each (a pad): every layer after the first is deposited on the
    /// earlier one, whose bead crests and valleys then lie underneath and beside the bead.
    pub layers: usize,
    /// Distance between adjacent beads' centerlines, as a share of `width_mm` (0.667 is the
    /// flat overlapping model's optimum).
    pub step_over: f64,
    /// Where the earlier beads of a layer lie, as seen moving along the travel direction.
    pub previous_side: crate::vision::previous_bead::BeadSide,
    /// Brightness of the earlier bead over the substrate, working units; `None` is the cool
    /// bead of a single-bead recording (25 visible, 8 infrared). A warm earlier bead (the W2
    /// contrast) reads above the adaptive threshold and merges with the current bead in the mask.
    pub neighbour_glow: Option<f64>,
    /// The earlier bead's lit surface lifts the substrate beside it: the substrate beyond its
    /// edges gains this share of its glow, falling off by 1/e every [`HALO_LENGTH_MM`]
    /// (0: no halo).
    pub neighbour_halo: f64,
    /// Ripples on both beads (the solidified pool's arcs, [`RIPPLE_PITCH_MM`] apart along the
    /// path, bowed back by [`RIPPLE_BOW_MM`] towards the toes): each bead's glow swings by
    /// this share (0: smooth beads).
    pub ripples: f64,
    /// The edge profile: rounding towards the toes, optics blur, image lag.
    pub edge: SynthEdge,
    /// The scene's look beyond its geometry: the bead's polarity, a fume plume, a faint edge.
    pub look: SynthLook,
}

/// How the scene looks beyond its geometry. The default renders the generator's own look (a
/// bright bead, no plume, both edges alike).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthLook {
    /// The bead darker than its arc-lit surroundings: every level of the scene mirrored,
    /// `DARK_MIRROR_LEVEL − v` (the substrate about 145, the bead about 40), before the
    /// arc's glare (so flashes still saturate), the fumes and the plume.
    pub dark: bool,
    /// Share of the bead's frames a fume plume crosses the ROI, 0 to 1: episodes of
    /// [`PLUME_EPISODE_FRAMES`] frames, each with this probability, in which a gray blob of
    /// radius [`PLUME_RADIUS_MM`] and opacity [`PLUME_OPACITY`] drifts across the bead at a
    /// random place along the travel. A frame whose plume core (within
    /// [`PLUME_COVER_SHARE`] of the radius) lies over a true edge point is not measurable
    /// (truth `measurable = 0`).
    pub plume: f64,
    /// The contrast of the bead's edge on the `−n` side (its right, seen along the travel), a
    /// share of the bead's glow, 0 to 1: the glow falls linearly from the centerline to that
    /// share at the toe (1: both edges alike). Not combined with `edge.rounding`.
    pub faint_edge: f64,
}

impl Default for SynthLook {
    fn default() -> Self {
        SynthLook { dark: false, plume: 0.0, faint_edge: 1.0 }
    }
}

/// The bead's edge profile. The default renders the generator's own profile (the flat dome,
/// the camera's blur, no lag); the true edge is the toe whatever the profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthEdge {
    /// How the bead's brightness falls towards its toes, 0 to 1: its glow times
    /// `(1 − k) + k·√(1 − r²)` over the dome (`r` the offset over the half width): 0 is the
    /// flat dome (a step at the toe), 1 a half-round cap whose brightness falls to the
    /// substrate's at the toe, 0.5 half of each.
    pub rounding: f64,
    /// The optics' blur of an edge, σ, px; `None` is the camera's own (0.7 px Xiris, 0.6 px NIT).
    pub blur_px: Option<f64>,
    /// Image lag, 0 to 1: the share of the previous frame's reading (clipped to the sensor's
    /// range, noise included) left in each frame, as a bolometer's slow response leaves it.
    /// The first frame has none.
    pub lag: f64,
}

impl Default for SynthEdge {
    fn default() -> Self {
        SynthEdge { rounding: 0.0, blur_px: None, lag: 0.0 }
    }
}

impl SynthParams {
    /// The default scene for `camera`: 240 frames at 55 fps, 6.5 mm stepping to 7.5 mm at
    /// half time, ±0.4 mm wander, travel tilted 3° off +v, a neighbour bead, 4 % flashes.
    pub fn new(camera: SynthCamera) -> Self {
        SynthParams {
            camera,
            frames: 240,
            fps: 55.0,
            seed: 1,
            travel_speed_mm_s: 10.0,
            width_mm: 6.5,
            step_width_mm: 7.5,
            step_at: 0.5,
            step_ramp_mm: 8.0,
            wander_mm: 0.4,
            wander_period_mm: 60.0,
            travel_direction_deg: 93.0,
            neighbour: true,
            saturation_rate: 0.04,
            noise: true,
            beads: 1,
            gap_frames: 0,
            layers: 1,
            step_over: 0.85,
            previous_side: crate::vision::previous_bead::BeadSide::Left,
            neighbour_glow: None,
            neighbour_halo: 0.0,
            ripples: 0.0,
            edge: SynthEdge::default(),
            look: SynthLook::default(),
        }
    }

    /// These settings as one bead recorded on its own beside an earlier bead on `side`, at
    /// step-over 0.667 w: the earlier bead still lit, its brightness over the substrate
    /// `share` (0 to 1) of the current bead's at C0 ([`glow_at_c0`]), its light
    /// lifting the substrate beside it (a halo of 0.3 of its glow), ripples of ±4 % on both
    /// beads.
    pub fn beside_earlier_bead(self, share: f64, side: crate::vision::previous_bead::BeadSide) -> Self {
        SynthParams {
            beads: 1,
            layers: 1,
            neighbour: true,
            step_over: 0.667,
            previous_side: side,
            neighbour_glow: Some(share * glow_at_c0()),
            neighbour_halo: 0.3,
            ripples: 0.04,
            ..self
        }
    }

    /// These settings as a layer recording: `beads` beads per layer, `layers` layers, at
    /// step-over 0.667 w with the earlier bead warm (the W2 contrast) on the right, 30 arc-off
    /// frames between beads.
    pub fn into_layer(self, beads: usize, layers: usize) -> Self {
        SynthParams {
            beads,
            layers,
            gap_frames: 30,
            step_over: 0.667,
            previous_side: crate::vision::previous_bead::BeadSide::Right,
            neighbour_glow: Some(match self.camera {
                SynthCamera::Xiris | SynthCamera::Vga => 70.0,
                SynthCamera::Nit => 45.0,
            }),
            ..self
        }
    }

    /// Beads in the recording, all layers.
    pub fn bead_count(&self) -> usize {
        self.beads.max(1) * self.layers.max(1)
    }

    /// Frames in the whole recording: the beads and the gaps between them.
    pub fn total_frames(&self) -> usize {
        self.bead_count() * self.frames + (self.bead_count() - 1) * self.gap_frames
    }

    /// Bead `bead` (1-based, all layers): its layer and its place in the layer, both 0-based.
    pub fn layer_position(&self, bead: usize) -> (usize, usize) {
        let per = self.beads.max(1);
        (bead.saturating_sub(1) / per, bead.saturating_sub(1) % per)
    }

    /// The side of bead `bead`'s earlier neighbour in its layer; `None` for a layer's first bead.
    pub fn neighbour_side(&self, bead: usize) -> Option<crate::vision::previous_bead::BeadSide> {
        let single = self.bead_count() == 1;
        let (_, j) = self.layer_position(bead);
        (self.neighbour && (single || j >= 1)).then_some(self.previous_side)
    }
}

/// The current bead's glow over the substrate on its centerline at C0, with the arc on and
/// without noise, working units: what [`SynthParams::beside_earlier_bead`]'s share is of.
pub fn glow_at_c0() -> f64 {
    shading::HOT_GLOW * (-POOL_AHEAD_MM / shading::COOLING_LENGTH_MM).exp()
}

/// Where a frame falls in a layer recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayerPhase {
    /// Bead `bead` (1-based), its `local`-th frame.
    Bead {
        /// 1-based bead number.
        bead: usize,
        /// Frame within the bead.
        local: usize,
    },
    /// Arc off after bead `after`, `since` frames after it ended.
    Gap {
        /// The bead before the gap.
        after: usize,
        /// Frames since that bead's last frame (1 for the first gap frame).
        since: usize,
    },
}

/// Ground truth of one frame: a row of `truth.csv`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthRow {
    /// 0-based index.
    pub frame: usize,
    /// Frame file name.
    pub file: String,
    /// Capture time, s.
    pub time_s: f64,
    /// 0 for short-circuit flashes, which no algorithm should measure.
    pub measurable: u8,
    /// Width on the measuring line, mm.
    pub width_mm: f64,
    /// Width on the measuring line, px.
    pub width_px: f64,
    /// Centerline point on the measuring line, frame px.
    pub center_u: f64,
    /// Centerline point on the measuring line, frame px.
    pub center_v: f64,
    /// Bead number (1-based), 0 between beads with the arc off.
    pub bead: usize,
    /// Where the bead's earlier neighbour lies (`left`, `right`), `none` for a W1 bead or a gap.
    pub previous_side: String,
}

/// The fixed geometry of one camera's recording.
#[derive(Clone, Debug)]
pub struct SynthScene {
    /// Render settings.
    pub params: SynthParams,
    /// Frame size, px.
    pub frame_width: u32,
    /// Frame size, px.
    pub frame_height: u32,
    /// Camera model.
    pub camera: CameraParams,
    /// ROI `[x, y, width, height]`, px.
    pub roi: [u32; 4],
    /// C0, frame px.
    pub c0: PointPx,
    gsd_mm: f64,
    shading: BeadShading,
}

/// Where one camera's recording is laid out in its frame.
struct CameraLayout {
    /// Frame size, px.
    frame_width: u32,
    /// Frame size, px.
    frame_height: u32,
    /// The camera model.
    camera: CameraParams,
    /// ROI `[x, y, width, height]`, px.
    roi: [u32; 4],
    /// C0, frame px.
    c0: [f64; 2],
    /// The optics' blur of an edge, σ, px.
    edge_blur_px: f64,
}

/// The Xiris XVC-1000: C0 below the frame's centre, the ROI around it.
const XIRIS_LAYOUT: CameraLayout = CameraLayout {
    frame_width: 1280,
    frame_height: 1024,
    camera: CameraParams::XIRIS,
    roi: [400, 380, 480, 360],
    c0: [640.0, 560.0],
    edge_blur_px: 0.7,
};

/// The NIT Tachyon 16k.
const NIT_LAYOUT: CameraLayout = CameraLayout {
    frame_width: 128,
    frame_height: 128,
    camera: CameraParams::NIT,
    roi: [16, 24, 96, 72],
    c0: [64.0, 60.0],
    edge_blur_px: 0.6,
};

/// The 640×480 video camera: the Xiris layout at half scale, cut to 480 rows.
const VGA_LAYOUT: CameraLayout = CameraLayout {
    frame_width: 640,
    frame_height: 480,
    camera: CameraParams { pixel_size_um: 13.6, ..CameraParams::XIRIS },
    roi: [200, 190, 240, 180],
    c0: [320.0, 280.0],
    edge_blur_px: 0.6,
};

/// [`SynthLook::dark`]: a level `v` of the bright scene becomes `DARK_MIRROR_LEVEL − v`.
pub const DARK_MIRROR_LEVEL: f64 = 180.0;
/// [`SynthLook::plume`]: frames per plume episode.
pub const PLUME_EPISODE_FRAMES: usize = 20;
/// [`SynthLook::plume`]: the plume's radius, mm (its core; the opacity falls from
/// [`PLUME_OPACITY`] to half of it there, over about [`PLUME_SOFT_SHARE`] of the radius).
pub const PLUME_RADIUS_MM: f64 = 3.0;
/// [`SynthLook::plume`]: the plume's opacity in its core.
pub const PLUME_OPACITY: f64 = 0.92;
/// See [`PLUME_RADIUS_MM`].
pub const PLUME_SOFT_SHARE: f64 = 0.12;
/// [`SynthLook::plume`]: a true edge point within this share of the plume's radius from its
/// centre is hidden (opacity over 0.77 of the light: the edge keeps less than a quarter of
/// its contrast), and its frame not measurable.
pub const PLUME_COVER_SHARE: f64 = 0.8;
/// [`SynthLook::plume`]: the plume's own gray level, working units (between the bead's and
/// the substrate's either way round).
pub const PLUME_LEVEL: f64 = 95.0;
/// See [`SALT_TIME_JITTER`].
const SALT_PLUME: u64 = 0x91_0E;

/// The pool's distance ahead of C0 along the travel direction, mm.
const POOL_AHEAD_MM: f64 = 16.6;
/// Salts of the per-frame hashes, so each random choice draws its own numbers.
const SALT_TIME_JITTER: u64 = 0x7453;
/// See [`SALT_TIME_JITTER`].
const SALT_FLASH: u64 = 0xF1A5;
/// See [`SALT_TIME_JITTER`].
const SALT_FUMES: u64 = 0xF00;
/// Capture time jitter, full width, s (±0.5 ms).
const TIME_JITTER_S: f64 = 0.001;
/// The wander `c(ξ)`: its main sine's share of the amplitude, and the share of the harmonic
/// at [`WANDER_HARMONIC_PERIOD`] of the wavelength, shifted by [`WANDER_HARMONIC_PHASE_RAD`].
const WANDER_MAIN_SHARE: f64 = 0.8;
/// See [`WANDER_MAIN_SHARE`].
const WANDER_HARMONIC_SHARE: f64 = 0.2;
/// See [`WANDER_MAIN_SHARE`].
const WANDER_HARMONIC_PERIOD: f64 = 0.45;
/// See [`WANDER_MAIN_SHARE`].
const WANDER_HARMONIC_PHASE_RAD: f64 = 1.0;
/// The shortest width ramp, mm (a zero ramp is a step).
const MIN_RAMP_MM: f64 = 1e-6;
/// The earlier bead's centerline: the current wander taken this far further along the path,
/// mm, at [`NEIGHBOUR_WANDER_SHARE`] of its amplitude.
const NEIGHBOUR_WANDER_LEAD_MM: f64 = 11.0;
/// See [`NEIGHBOUR_WANDER_LEAD_MM`].
const NEIGHBOUR_WANDER_SHARE: f64 = 0.5;
/// How far the earlier bead's halo ([`SynthParams::neighbour_halo`]) reaches over the
/// substrate: it falls by 1/e over this distance from the bead's edge, mm.
pub const HALO_LENGTH_MM: f64 = 1.5;
/// Distance between ripples along the path ([`SynthParams::ripples`]), mm.
pub const RIPPLE_PITCH_MM: f64 = 1.1;
/// How far a ripple bows back along the path from a bead's crest to its toes, mm.
pub const RIPPLE_BOW_MM: f64 = 0.8;
/// The earlier bead's ripples lie this share of a pitch off the current bead's.
const RIPPLE_PHASE_EARLIER: f64 = 0.37;
/// Spacing of the bead profile tables along the travel direction, px.
const PROFILE_STEP_PX: f64 = 0.25;
/// The slow light variation: relative swing, period (s) and per-frame jitter (standard
/// deviation, relative).
const LIGHT_SWING: f64 = 0.08;
/// See [`LIGHT_SWING`].
const LIGHT_PERIOD_S: f64 = 3.0;
/// See [`LIGHT_SWING`].
const LIGHT_JITTER: f64 = 0.02;
/// The CMT arc's flicker of the glare: `FLICKER_BASE + FLICKER_SWING·|sin(2π·f·t)|` plus a
/// per-frame jitter, `f` in Hz.
const FLICKER_HZ: f64 = 70.0;
/// See [`FLICKER_HZ`].
const FLICKER_BASE: f64 = 0.6;
/// See [`FLICKER_HZ`].
const FLICKER_SWING: f64 = 0.4;
/// See [`FLICKER_HZ`] (standard deviation).
const FLICKER_JITTER: f64 = 0.1;
/// Drifting fumes: how many blobs, their radius (mm), their drift (share of the frame per s,
/// full width) and their dimming (least, and the spread above it).
const FUME_BLOBS: u64 = 3;
/// See [`FUME_BLOBS`].
const FUME_RADIUS_MM: f64 = 8.0;
/// See [`FUME_BLOBS`].
const FUME_DRIFT_PER_S: f64 = 0.3;
/// See [`FUME_BLOBS`].
const FUME_DIMMING_MIN: f64 = 0.12;
/// See [`FUME_BLOBS`].
const FUME_DIMMING_SPREAD: f64 = 0.1;
/// Spatter: fewer streaks than this a frame, each `SPATTER_LENGTH_MIN_MM` plus up to
/// `SPATTER_LENGTH_SPREAD_MM` long, `SPATTER_BRIGHTNESS_MIN` plus up to
/// `SPATTER_BRIGHTNESS_SPREAD` bright (working units).
const SPATTER_STREAKS_MAX: f64 = 7.0;
/// See [`SPATTER_STREAKS_MAX`].
const SPATTER_LENGTH_MIN_MM: f64 = 0.2;
/// See [`SPATTER_STREAKS_MAX`].
const SPATTER_LENGTH_SPREAD_MM: f64 = 0.6;
/// See [`SPATTER_STREAKS_MAX`].
const SPATTER_BRIGHTNESS_MIN: f64 = 180.0;
/// See [`SPATTER_STREAKS_MAX`].
const SPATTER_BRIGHTNESS_SPREAD: f64 = 80.0;
/// Spatter samples per px of streak length.
const SPATTER_SAMPLES_PER_PX: f64 = 2.0;

/// The travel geometry in the frame: directions and the pool.
struct Travel {
    /// Travel direction `d`, unit, frame px.
    d: (f64, f64),
    /// Measuring direction `n = (sin φ, −cos φ)`, unit.
    n: (f64, f64),
    /// The pool's distance ahead of C0 along `d`, px.
    s_pool: f64,
    /// The pool, frame px.
    pool: (f64, f64),
}

/// The light of one frame.
struct FrameLight {
    /// The bead's own clock, s.
    t: f64,
    /// Whether the arc burns.
    arc_on: bool,
    /// The light level ([`shading::light_level`]).
    lit: f64,
    /// The bead's glow left ([`shading::afterglow`]; 1 with the arc on).
    afterglow: f64,
    /// The slow light variation with its jitter (1 without noise).
    light: f64,
    /// The glare at the pool, working units.
    glare_amp: f64,
}

/// The bead along the travel direction, tabulated every [`PROFILE_STEP_PX`] over the frame
/// diagonal: centre `c`, width `w` and the earlier bead's centre, px across the travel.
struct BeadProfile {
    s_lo: f64,
    steps: usize,
    center_px: Vec<f64>,
    width_px: Vec<f64>,
    neighbour_center_px: Vec<f64>,
}

impl BeadProfile {
    /// Linear interpolation in `table` at `s` px along the travel (clamped to the table).
    fn lookup(&self, table: &[f64], s: f64) -> f64 {
        let f = ((s - self.s_lo) / PROFILE_STEP_PX).clamp(0.0, (self.steps - 2) as f64);
        let i = f as usize;
        let a = f - i as f64;
        table[i] * (1.0 - a) + table[i + 1] * a
    }
}

/// The beads beside and under the current one, px across the travel from C0.
struct BeadsBeside {
    /// Whether the earlier bead of the layer lies beside this one.
    neighbour: bool,
    /// Half the nominal width, px.
    half_nominal: f64,
    /// A cooled bead's glow over the substrate ([`shading::COOL_GLOW_VISIBLE`] or
    /// [`shading::COOL_GLOW_INFRARED`]).
    cool_glow: f64,
    /// The earlier bead's glow over the substrate.
    neighbour_glow: f64,
    /// [`SynthParams::neighbour_halo`].
    halo: f64,
    /// [`HALO_LENGTH_MM`], px.
    halo_length_px: f64,
    /// [`SynthParams::ripples`].
    ripples: f64,
    /// Older beads of the layer beside the earlier one (cool).
    older: Vec<f64>,
    /// Crests of the earlier layer underneath, staggered half a step.
    under: Vec<f64>,
}

/// Drifting fume blobs, separable Gaussians so that each costs two table reads a pixel.
struct Fumes {
    /// Per blob: its dimming, its profile along x (per column) and along y (per row).
    blobs: Vec<(f64, Vec<f64>, Vec<f64>)>,
}

impl Fumes {
    /// The share of the light the fumes let through at pixel `(x, y)`.
    fn transmission(&self, x: usize, y: usize) -> f64 {
        let mut fume = 1.0;
        for (strength, fx, fy) in &self.blobs {
            fume -= strength * fx[x] * fy[y];
        }
        fume
    }
}

/// A fume plume ([`SynthLook::plume`]) over one frame: its centre, frame px, and its core's
/// radius, px.
#[derive(Clone, Copy, Debug)]
struct Plume {
    x: f64,
    y: f64,
    radius_px: f64,
}

impl Plume {
    /// The plume's opacity at `(x, y)`: [`PLUME_OPACITY`] in its core, half of it on the
    /// core's radius, falling off over [`PLUME_SOFT_SHARE`] of the radius.
    fn opacity(&self, x: f64, y: f64) -> f64 {
        let rho = (x - self.x).hypot(y - self.y);
        PLUME_OPACITY / (1.0 + ((rho - self.radius_px) / (PLUME_SOFT_SHARE * self.radius_px)).exp())
    }
}

/// Everything one frame's pixels are shaded from.
struct FrameScene {
    travel: Travel,
    light: FrameLight,
    profile: BeadProfile,
    beside: BeadsBeside,
    fumes: Fumes,
    plume: Option<Plume>,
}

impl SynthScene {
    /// Lays out the scene of `params`.
    pub fn new(params: SynthParams) -> Self {
        let layout = match params.camera {
            SynthCamera::Xiris => XIRIS_LAYOUT,
            SynthCamera::Nit => NIT_LAYOUT,
            SynthCamera::Vga => VGA_LAYOUT,
        };
        let CameraLayout { frame_width, frame_height, camera, roi, c0, edge_blur_px } = layout;
        let gsd_mm = PinholeCamera::new(&camera, frame_width, frame_height).mm_per_px();
        let shading = BeadShading::in_pixels(gsd_mm, params.edge.blur_px.unwrap_or(edge_blur_px));
        SynthScene { params, frame_width, frame_height, camera, roi, c0: PointPx::new(c0[0], c0[1]), gsd_mm, shading }
    }

    /// Substrate millimetres per pixel.
    pub fn mm_per_px(&self) -> f64 {
        self.gsd_mm
    }

    fn time_s(&self, index: usize) -> f64 {
        let jitter = (unit(hash2(self.params.seed ^ SALT_TIME_JITTER, index as u64)) - 0.5) * TIME_JITTER_S;
        (index as f64 / self.params.fps + jitter).max(0.0)
    }

    /// Centre offset `c(ξ)`, mm.
    fn center_mm(&self, xi_mm: f64) -> f64 {
        let p = &self.params;
        let l = p.wander_period_mm.max(1.0);
        p.wander_mm
            * (WANDER_MAIN_SHARE * (2.0 * PI * xi_mm / l).sin()
                + WANDER_HARMONIC_SHARE
                    * (2.0 * PI * xi_mm / (WANDER_HARMONIC_PERIOD * l) + WANDER_HARMONIC_PHASE_RAD).sin())
    }

    /// Width `w(ξ)`, mm.
    fn width_at_mm(&self, xi_mm: f64) -> f64 {
        let p = &self.params;
        // The change reaches C0 at `step_at` of the recording.
        let t_step = p.step_at * p.frames as f64 / p.fps;
        let xi_step = p.travel_speed_mm_s * t_step - self.pool_px() * self.gsd_mm;
        let ramp = p.step_ramp_mm.max(MIN_RAMP_MM);
        let u = ((xi_mm - xi_step) / ramp + 0.5).clamp(0.0, 1.0);
        let smooth = u * u * (3.0 - 2.0 * u);
        p.width_mm + (p.step_width_mm - p.width_mm) * smooth
    }

    fn is_flash(&self, index: usize) -> bool {
        matches!(self.phase(index), LayerPhase::Bead { .. })
            && self.params.noise
            && unit(hash2(self.params.seed ^ SALT_FLASH, index as u64)) < self.params.saturation_rate
    }

    /// Which bead frame `index` belongs to.
    pub fn phase(&self, index: usize) -> LayerPhase {
        let p = &self.params;
        let period = p.frames + p.gap_frames;
        let (b, local) = (index / period.max(1), index % period.max(1));
        if local < p.frames {
            LayerPhase::Bead { bead: b + 1, local }
        } else {
            LayerPhase::Gap { after: b + 1, since: local - p.frames + 1 }
        }
    }

    /// The bead's own clock: time since its first frame, s.
    fn bead_time_s(&self, index: usize) -> f64 {
        let local = match self.phase(index) {
            LayerPhase::Bead { local, .. } => local,
            LayerPhase::Gap { .. } => self.params.frames.saturating_sub(1),
        };
        let first = index - local.min(index);
        self.time_s(index) - self.time_s(first)
    }

    /// The fume plume over frame `index` ([`SynthLook::plume`]), if one crosses it.
    fn plume(&self, index: usize) -> Option<Plume> {
        let p = &self.params;
        if p.look.plume <= 0.0 || !matches!(self.phase(index), LayerPhase::Bead { .. }) {
            return None;
        }
        let episode = index / PLUME_EPISODE_FRAMES;
        let mut r = Rng::new(hash2(p.seed ^ SALT_PLUME, episode as u64));
        if r.uniform() >= p.look.plume {
            return None;
        }
        let radius_px = PLUME_RADIUS_MM / self.gsd_mm;
        // Along the travel within 0.6 radii of the measuring line, across the bead from one
        // side to the other.
        let s_p = (r.uniform() - 0.5) * 1.2 * radius_px;
        let sign = if r.uniform() < 0.5 { -1.0 } else { 1.0 };
        let reach = 0.5 * p.width_mm.max(p.step_width_mm) / self.gsd_mm + 2.0 * radius_px;
        let k = (index % PLUME_EPISODE_FRAMES) as f64 + 0.5;
        let q_p = sign * reach * (2.0 * k / PLUME_EPISODE_FRAMES as f64 - 1.0);
        let t = self.travel();
        let (x, y) = (self.c0.x + s_p * t.d.0 + q_p * t.n.0, self.c0.y + s_p * t.d.1 + q_p * t.n.1);
        Some(Plume { x, y, radius_px })
    }

    /// The truth of frame `index`.
    pub fn truth(&self, index: usize) -> TruthRow {
        let (bead, measurable) = match self.phase(index) {
            LayerPhase::Bead { bead, .. } => (bead, !self.is_flash(index)),
            LayerPhase::Gap { .. } => (0, false),
        };
        let t_global = self.time_s(index);
        let t = self.bead_time_s(index);
        let pool_px = self.pool_px();
        let xi0 = self.params.travel_speed_mm_s * t - pool_px * self.gsd_mm;
        let w = self.width_at_mm(xi0);
        let c = self.center_mm(xi0) / self.gsd_mm;
        let phi = self.params.travel_direction_deg.to_radians();
        let n = (phi.sin(), -phi.cos());
        // A plume whose core lies over a true edge point hides that edge.
        let half = 0.5 * w / self.gsd_mm;
        let covered = self.plume(index).is_some_and(|pl| {
            [c - half, c + half].iter().any(|&q| {
                let (x, y) = (self.c0.x + q * n.0, self.c0.y + q * n.1);
                (x - pl.x).hypot(y - pl.y) <= PLUME_COVER_SHARE * pl.radius_px
            })
        });
        let measurable = measurable && !covered;
        TruthRow {
            frame: index,
            file: self.file_name(index),
            time_s: t_global,
            measurable: u8::from(measurable),
            width_mm: w,
            width_px: w / self.gsd_mm,
            center_u: self.c0.x + c * n.0,
            center_v: self.c0.y + c * n.1,
            bead,
            previous_side: match (bead, self.params.neighbour_side(bead)) {
                (0, _) | (_, None) => "none".into(),
                (_, Some(side)) => side.code().into(),
            },
        }
    }

    /// File name of frame `index`.
    pub fn file_name(&self, index: usize) -> String {
        writer::frame_file_name(index)
    }

    /// The pool's distance ahead of C0, px.
    fn pool_px(&self) -> f64 {
        POOL_AHEAD_MM / self.gsd_mm
    }

    /// Renders frame `index`.
    pub fn render(&self, index: usize) -> DynamicImage {
        let lag = self.params.edge.lag.clamp(0.0, 1.0);
        if lag > 0.0 && index > 0 {
            // The sensor's reading, clipped to its range, lags: a share of the previous
            // frame's stays.
            let full = self.full_scale();
            let (now, before) = (self.levels(index), self.levels(index - 1));
            let mixed: Vec<f64> = now
                .iter()
                .zip(&before)
                .map(|(a, b)| (1.0 - lag) * a.clamp(0.0, full) + lag * b.clamp(0.0, full))
                .collect();
            return self.encode(&mixed);
        }
        self.encode(&self.levels(index))
    }

    /// The sensor's full scale, working units.
    fn full_scale(&self) -> f64 {
        match self.params.camera {
            SynthCamera::Xiris | SynthCamera::Vga => 255.0,
            SynthCamera::Nit => (shading::NIT_FULL_SCALE - shading::NIT_DARK_COUNTS) / shading::NIT_COUNTS_PER_UNIT,
        }
    }

    /// The working levels of frame `index`, sensor noise included.
    fn levels(&self, index: usize) -> Vec<f64> {
        let p = &self.params;
        let mut rng = Rng::new(hash2(p.seed, index as u64));
        // 1. The frame's light and the bead around C0.
        let travel = self.travel();
        let light = self.frame_light(index, &mut rng);
        let profile = self.bead_profile(light.t, &travel);
        let beside = self.beads_beside(index);
        let fumes = if p.noise { self.fumes(light.t) } else { Fumes { blobs: Vec::new() } };
        let plume = self.plume(index);
        let frame = FrameScene { travel, light, profile, beside, fumes, plume };
        // 2. Every pixel's level.
        let (w, h) = (self.frame_width as usize, self.frame_height as usize);
        let mut out = vec![0f64; w * h];
        for y in 0..h {
            for x in 0..w {
                out[y * w + x] = self.shade(x, y, &frame);
            }
        }
        // 3. Spatter and sensor noise, then the camera's counts.
        if p.noise && frame.light.arc_on {
            self.add_spatter(&mut out, &mut rng);
        }
        if p.noise {
            for v in out.iter_mut() {
                *v = shading::sensor_noise(*v, &mut rng);
            }
        }
        out
    }

    /// The travel direction, the measuring direction and the pool in the frame.
    fn travel(&self) -> Travel {
        let phi = self.params.travel_direction_deg.to_radians();
        let d = (phi.cos(), phi.sin());
        let n = (phi.sin(), -phi.cos());
        let s_pool = self.pool_px();
        let pool = (self.c0.x + s_pool * d.0, self.c0.y + s_pool * d.1);
        Travel { d, n, s_pool, pool }
    }

    /// The light of frame `index`: arc on or off, the slow variation, the glare. Draws the
    /// light's and the flicker's jitter from `rng` (with noise on).
    fn frame_light(&self, index: usize, rng: &mut Rng) -> FrameLight {
        let p = &self.params;
        let arc_off_frames = match self.phase(index) {
            LayerPhase::Bead { .. } => 0,
            LayerPhase::Gap { since, .. } => since,
        };
        let arc_on = arc_off_frames == 0;
        // Without the arc the scene is dark: no reflected arc light, only the cooling bead's
        // own glow, fading over about a second.
        let lit = shading::light_level(arc_on);
        let afterglow = if arc_on { 1.0 } else { shading::afterglow(arc_off_frames as f64 / p.fps) };
        let t = self.bead_time_s(index);
        let light = if p.noise {
            1.0 + LIGHT_SWING * (2.0 * PI * t / LIGHT_PERIOD_S).sin() + LIGHT_JITTER * rng.normal()
        } else {
            1.0
        };
        let flicker = if p.noise {
            FLICKER_BASE + FLICKER_SWING * (2.0 * PI * FLICKER_HZ * t).sin().abs() + FLICKER_JITTER * rng.normal()
        } else {
            0.0
        };
        let glare_amp = if !arc_on {
            0.0
        } else if self.is_flash(index) {
            shading::FLASH_GLARE
        } else {
            shading::FLICKERING_GLARE * flicker.max(0.0)
        };
        FrameLight { t, arc_on, lit, afterglow, light, glare_amp }
    }

    /// The bead's centre and width, and the earlier bead's centre, along the travel at bead
    /// time `t`, over the frame diagonal either side of C0.
    fn bead_profile(&self, t: f64, travel: &Travel) -> BeadProfile {
        let p = &self.params;
        let gsd = self.gsd_mm;
        // The earlier beads' side along n: left is +n.
        let side_n = p.previous_side.sign_along_n();
        let diag = (self.frame_width as f64).hypot(self.frame_height as f64);
        let s_lo = -diag;
        let steps = (2.0 * diag / PROFILE_STEP_PX) as usize + 2;
        let mut center_px = Vec::with_capacity(steps);
        let mut width_px = Vec::with_capacity(steps);
        let mut neighbour_center_px = Vec::with_capacity(steps);
        for i in 0..steps {
            let s = s_lo + i as f64 * PROFILE_STEP_PX;
            let xi = p.travel_speed_mm_s * t + (s - travel.s_pool) * gsd;
            center_px.push(self.center_mm(xi) / gsd);
            width_px.push(self.width_at_mm(xi) / gsd);
            // The earlier bead, deposited `step_over` away with the same nominal width.
            neighbour_center_px.push(
                side_n
                    * (self.center_mm(xi + NEIGHBOUR_WANDER_LEAD_MM) * NEIGHBOUR_WANDER_SHARE
                        + p.step_over * p.width_mm)
                    / gsd,
            );
        }
        BeadProfile { s_lo, steps, center_px, width_px, neighbour_center_px }
    }

    /// The beads of the layer beside frame `index`'s bead and the layer underneath it.
    fn beads_beside(&self, index: usize) -> BeadsBeside {
        let p = &self.params;
        let gsd = self.gsd_mm;
        let bead = match self.phase(index) {
            LayerPhase::Bead { bead, .. } => bead,
            LayerPhase::Gap { after, .. } => after,
        };
        let (layer, place) = p.layer_position(bead);
        let side_n = p.previous_side.sign_along_n();
        let cool_glow = match p.camera {
            SynthCamera::Xiris | SynthCamera::Vga => shading::COOL_GLOW_VISIBLE,
            SynthCamera::Nit => shading::COOL_GLOW_INFRARED,
        };
        let step_px = p.step_over * p.width_mm / gsd;
        // Older beads of the layer beside the earlier one (cooler with age), and the earlier
        // layer underneath: crests staggered half a step, valleys where they meet.
        let older: Vec<f64> = (2..=place).map(|k| side_n * k as f64 * step_px).collect();
        let under: Vec<f64> = if layer >= 1 {
            (0..p.beads.max(1)).map(|i| side_n * (place as f64 - i as f64 - 0.5) * step_px).collect()
        } else {
            Vec::new()
        };
        BeadsBeside {
            neighbour: p.neighbour_side(bead).is_some(),
            half_nominal: 0.5 * p.width_mm / gsd,
            cool_glow,
            neighbour_glow: p.neighbour_glow.unwrap_or(cool_glow),
            halo: p.neighbour_halo,
            halo_length_px: HALO_LENGTH_MM / gsd,
            ripples: p.ripples,
            older,
            under,
        }
    }

    /// The fume blobs at bead time `t`, each drifting from its own random start.
    fn fumes(&self, t: f64) -> Fumes {
        let (w, h) = (self.frame_width as usize, self.frame_height as usize);
        let fume_r = FUME_RADIUS_MM / self.gsd_mm;
        let blobs = (0..FUME_BLOBS)
            .map(|k| {
                let mut r = Rng::new(hash2(self.params.seed ^ SALT_FUMES, k));
                let (u0, v0) = (r.uniform() * w as f64, r.uniform() * h as f64);
                let (vu, vv) = (
                    (r.uniform() - 0.5) * FUME_DRIFT_PER_S * w as f64,
                    (r.uniform() - 0.5) * FUME_DRIFT_PER_S * h as f64,
                );
                let (mu, mv) = (u0 + vu * t, v0 + vv * t);
                let strength = FUME_DIMMING_MIN + FUME_DIMMING_SPREAD * r.uniform();
                let gx = (0..w).map(|x| (-((x as f64 - mu).powi(2)) / (2.0 * fume_r * fume_r)).exp()).collect();
                let gy = (0..h).map(|y| (-((y as f64 - mv).powi(2)) / (2.0 * fume_r * fume_r)).exp()).collect();
                (strength, gx, gy)
            })
            .collect();
        Fumes { blobs }
    }

    /// The level of pixel `(x, y)` before spatter and sensor noise, working units: the
    /// substrate, the beads beside and under, the current bead, then glare and fumes.
    #[inline]
    fn shade(&self, x: usize, y: usize, frame: &FrameScene) -> f64 {
        let FrameScene { travel, light, profile, beside, fumes, plume } = frame;
        let sh = &self.shading;
        let (d, n, lit) = (travel.d, travel.n, light.lit);
        let half_nominal = beside.half_nominal;
        let (rx, ry) = (x as f64 - self.c0.x, y as f64 - self.c0.y);
        let s = rx * d.0 + ry * d.1;
        let q = rx * n.0 + ry * n.1;
        let mut v = lit * sh.substrate(x as f64, y as f64);
        // Earlier bead: cool and barely above the substrate in a single-bead recording;
        // warm in a layer (W2). It hides what lies beside it.
        let cn = profile.lookup(&profile.neighbour_center_px, s);
        let e_n = if beside.neighbour { sh.coverage(half_nominal, q - cn) } else { 0.0 };
        // The earlier layer: bead crests (a dome each), the highest one shows.
        let mut crest = 0.0f64;
        for &qi in &beside.under {
            let r = (q - qi) / half_nominal;
            crest = crest.max(sh.coverage(half_nominal, q - qi) * shading::dome(r, shading::UNDER_DOME_FALLOFF));
        }
        v += lit * beside.cool_glow * crest * (1.0 - e_n);
        // Older beads of the layer, cool.
        for &qo in &beside.older {
            let e = sh.coverage(half_nominal, q - qo) * (1.0 - e_n);
            v = shading::cover(v, lit * (shading::SUBSTRATE_LEVEL + beside.cool_glow), e);
        }
        v += lit * beside.neighbour_glow * e_n;
        // Its lit surface: a halo on the substrate beyond it, ripples on it.
        if beside.neighbour && (beside.halo > 0.0 || beside.ripples > 0.0) {
            let off = q - cn;
            let beyond = (off.abs() - half_nominal).max(0.0);
            let halo = beside.halo * (-beyond / beside.halo_length_px).exp() * (1.0 - e_n);
            let ripple = beside.ripples * e_n * self.ripple(light.t, s - travel.s_pool, off / half_nominal, true);
            v += lit * beside.neighbour_glow * (halo + ripple);
        }
        // The current bead, behind the pool.
        if s < travel.s_pool {
            let back = travel.s_pool - s;
            let c = profile.lookup(&profile.center_px, s);
            let half = 0.5 * profile.lookup(&profile.width_px, s);
            let e = sh.coverage(half, q - c);
            let rounding = self.params.edge.rounding;
            if rounding > 0.0 {
                // The rounded bead's glow is blurred with its edge: the substrate under it
                // covers the background, the glow adds the blurred cross-section.
                let glow = sh.hot_glow(back, light.afterglow);
                let u = half - (q - c).abs();
                v = shading::cover(v, lit * shading::SUBSTRATE_LEVEL, e)
                    + glow * shading::blurred_rounded_shape(u, half, sh.edge_blur, rounding);
            } else if e > 0.0 {
                let mut glow = sh.hot_glow(back, light.afterglow);
                let r = (q - c) / half;
                if beside.ripples > 0.0 {
                    glow *= 1.0 + beside.ripples * self.ripple(light.t, -back, r, false);
                }
                let faint = self.params.look.faint_edge;
                if faint < 1.0 && r < 0.0 {
                    glow *= 1.0 - (1.0 - faint) * (-r).min(1.0);
                }
                let bead = shading::bead_level(lit * shading::SUBSTRATE_LEVEL, glow, r);
                v = shading::cover(v, bead, e);
            }
        }
        if self.params.look.dark {
            v = lit * DARK_MIRROR_LEVEL - v;
        }
        if self.params.noise {
            let (gx, gy) = (x as f64 - travel.pool.0, y as f64 - travel.pool.1);
            v += sh.glare(light.glare_amp, gx, gy);
            v *= fumes.transmission(x, y) * light.light;
        }
        if let Some(pl) = plume {
            let a = pl.opacity(x as f64, y as f64);
            v = v * (1.0 - a) + a * PLUME_LEVEL * light.light;
        }
        v
    }

    /// The ripple pattern, −1 to 1, at bead time `t` on a point `ahead` px along the travel
    /// from the pool (negative behind it) and `r` half widths off a bead's centerline; the
    /// `earlier` bead's ripples lie [`RIPPLE_PHASE_EARLIER`] of a pitch off the current one's.
    fn ripple(&self, t: f64, ahead: f64, r: f64, earlier: bool) -> f64 {
        let xi = self.params.travel_speed_mm_s * t + ahead * self.gsd_mm + RIPPLE_BOW_MM * (r * r).min(1.0);
        let phase = if earlier { RIPPLE_PHASE_EARLIER } else { 0.0 };
        (2.0 * PI * (xi / RIPPLE_PITCH_MM + phase)).cos()
    }

    /// Spatter: short bright streaks flying out of the pool, drawn into `out` from `rng`.
    fn add_spatter(&self, out: &mut [f64], rng: &mut Rng) {
        let (w, h) = (self.frame_width as usize, self.frame_height as usize);
        let count = (rng.uniform() * SPATTER_STREAKS_MAX) as usize;
        for _ in 0..count {
            let (cx, cy) = (rng.uniform() * w as f64, rng.uniform() * h as f64);
            let ang = rng.uniform() * PI;
            let len = (SPATTER_LENGTH_MIN_MM + SPATTER_LENGTH_SPREAD_MM * rng.uniform()) / self.gsd_mm;
            let bright = SPATTER_BRIGHTNESS_MIN + SPATTER_BRIGHTNESS_SPREAD * rng.uniform();
            let steps = (len * SPATTER_SAMPLES_PER_PX).ceil() as usize + 1;
            for k in 0..steps {
                let f = k as f64 / steps as f64 - 0.5;
                let (px, py) = (cx + f * len * ang.cos(), cy + f * len * ang.sin());
                // Each sample lights a 2×2 block.
                for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (ix, iy) = (px as isize + ox, py as isize + oy);
                    if ix >= 0 && iy >= 0 && (ix as usize) < w && (iy as usize) < h {
                        let i = iy as usize * w + ix as usize;
                        out[i] = out[i].max(bright);
                    }
                }
            }
        }
    }

    /// The working levels as the camera's frame: 8-bit gray or 14-bit counts.
    fn encode(&self, out: &[f64]) -> DynamicImage {
        let (w, h) = (self.frame_width, self.frame_height);
        match self.params.camera {
            SynthCamera::Xiris | SynthCamera::Vga => {
                let data = out.iter().map(|&v| shading::gray8(v)).collect();
                DynamicImage::ImageLuma8(GrayImage::from_raw(w, h, data).unwrap_or_default())
            }
            SynthCamera::Nit => {
                let data: Vec<u16> = out.iter().map(|&v| shading::nit_counts(v)).collect();
                DynamicImage::ImageLuma16(ImageBuffer::<Luma<u16>, Vec<u16>>::from_raw(w, h, data).unwrap_or_default())
            }
        }
    }

    /// The config that fits the recording: camera, ROI and measuring line; defaults elsewhere.
    pub fn config_toml(&self) -> String {
        let p = &self.params;
        let [x, y, rw, rh] = self.roi;
        let mut s = format!(
            "# Written by `beadscope synth` for a {} recording; keys not given take their defaults\n\
             # (`beadscope config` prints them all).\n\n\
             [camera]\nfocal_length_mm = {:?}\npixel_size_um = {:?}\ndistance_mm = {:?}\n\n\
             [roi]\nx = {x}\ny = {y}\nwidth = {rw}\nheight = {rh}\n\n\
             [measure]\nc0_px = [{:?}, {:?}]\ntravel_direction_deg = {:?}\npolarity = \"{}\"\n",
            match p.camera {
                SynthCamera::Xiris => "Xiris XVC-1000 (1280×1024, 8-bit)",
                SynthCamera::Nit => "NIT Tachyon 16k (128×128, 14-bit)",
                SynthCamera::Vga => "640×480 video camera (8-bit, Xiris optics, 2×2 binned pixels)",
            },
            self.camera.focal_length_mm,
            self.camera.pixel_size_um,
            self.camera.distance_mm,
            self.c0.x,
            self.c0.y,
            p.travel_direction_deg,
            if p.look.dark { "dark" } else { "bright" },
        );
        if p.camera == SynthCamera::Nit {
            s.push_str("\n[gray]\nsaturation_level = 16383   # 14-bit counts\n");
        }
        s
    }
}

impl SynthRecording for SynthScene {
    type Truth = TruthRow;

    fn frame_count(&self) -> usize {
        self.params.total_frames()
    }

    fn frame_time_s(&self, index: usize) -> f64 {
        self.time_s(index)
    }

    fn render_frame(&self, index: usize) -> DynamicImage {
        self.render(index)
    }

    fn frame_truth(&self, index: usize) -> TruthRow {
        self.truth(index)
    }

    fn config(&self) -> String {
        self.config_toml()
    }
}

/// What [`write_recording`] wrote.
pub type SynthOutput = RecordingFiles<TruthRow>;

/// Renders a recording into `out_dir`: `frames/frame_NNNNNN.png`, `frames/timestamps.csv`,
/// `config.toml` and `truth.csv`. Frames render in parallel.
///
/// # Errors
/// [`SinkError`] if a file cannot be written.
pub fn write_recording(scene: &SynthScene, out_dir: &Path) -> Result<SynthOutput, SinkError> {
    writer::write_frames_and_truth(scene, out_dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_follows_the_step() {
        let scene = SynthScene::new(SynthParams::new(SynthCamera::Xiris));
        let first = scene.truth(0);
        let last = scene.truth(scene.params.frames - 1);
        assert!((first.width_mm - 6.5).abs() < 1e-9, "{}", first.width_mm);
        assert!((last.width_mm - 7.5).abs() < 1e-9, "{}", last.width_mm);
        assert!((first.width_px - 6.5 / scene.mm_per_px()).abs() < 1e-9);
    }

    #[test]
    fn an_earlier_bead_lifts_the_substrate_beyond_it_and_both_beads_ripple() {
        use crate::vision::previous_bead::BeadSide;
        let mut p = SynthParams::new(SynthCamera::Nit).beside_earlier_bead(0.6, BeadSide::Right);
        p.noise = false;
        p.frames = 2;
        let plain = SynthParams { neighbour_halo: 0.0, ripples: 0.0, ..p.clone() };
        assert_eq!(p.neighbour_glow, Some(0.6 * glow_at_c0()));
        let counts = |params: &SynthParams, x: u32, y: u32| match SynthScene::new(params.clone()).render(0) {
            DynamicImage::ImageLuma16(img) => f64::from(img.get_pixel(x, y)[0]),
            other => panic!("{other:?}"),
        };
        // On the measuring line (travel 93°, the earlier bead on −n, about 9.8 px from the
        // centre, its far edge at 17 px): 20 px out is substrate, 3 px beyond that edge.
        let (beyond, on_earlier, on_current) = ((44, 59), (53, 59), (64, 60));
        let lift = (counts(&p, beyond.0, beyond.1) - counts(&plain, beyond.0, beyond.1)) / shading::NIT_COUNTS_PER_UNIT;
        let expected = 0.3 * 0.6 * glow_at_c0() * (-3.0 * 0.445 / HALO_LENGTH_MM).exp();
        assert!(lift > 0.5 * expected && lift < 1.5 * expected, "halo {lift:.2} units, about {expected:.2}");
        for (x, y) in [on_earlier, on_current] {
            let ripple = (counts(&p, x, y) - counts(&plain, x, y)).abs() / shading::NIT_COUNTS_PER_UNIT;
            assert!(ripple > 0.0 && ripple <= 0.04 * glow_at_c0() + 1.0, "ripple at ({x}, {y}): {ripple:.2} units");
        }
        // The defaults draw neither.
        let d = SynthParams::new(SynthCamera::Nit);
        assert_eq!((d.neighbour_halo, d.ripples), (0.0, 0.0));
    }

    #[test]
    fn rendering_is_deterministic() {
        let mut p = SynthParams::new(SynthCamera::Nit);
        p.frames = 3;
        let scene = SynthScene::new(p);
        assert_eq!(scene.render(1), scene.render(1));
        assert_ne!(scene.render(1), scene.render(2));
    }
}
