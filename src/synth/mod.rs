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
//! Noises: the bead glows and cools with distance from the pool; arc glare around the pool
//! with CMT flicker; short-circuit flashes that saturate most of the frame (truth
//! `measurable = 0`); spatter streaks; drifting fumes that dim the scene; a slow light
//! variation; sensor noise (read plus shot). An earlier, cooler bead lies beside the current one.

pub mod deposition;
pub mod evaluate;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use image::{DynamicImage, GrayImage, ImageBuffer, Luma};
use serde::Serialize;

use crate::base::grid::PointPx;
use crate::base::rng::{hash2, unit, Rng};
use crate::base::special::blurred_step;
use crate::io::SinkError;
use crate::vision::camera::{CameraParams, PinholeCamera};

/// Which camera the recording imitates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SynthCamera {
    /// Xiris XVC-1000: 1280×1024 8-bit.
    Xiris,
    /// NIT Tachyon 16k: 128×128, 14-bit counts in 16-bit PNG.
    Nit,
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
                SynthCamera::Xiris => 70.0,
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
    edge_blur_px: f64,
}

impl SynthScene {
    /// Lays out the scene of `params`.
    pub fn new(params: SynthParams) -> Self {
        let (frame_width, frame_height, camera, roi, c0, edge_blur_px) = match params.camera {
            SynthCamera::Xiris => {
                (1280, 1024, CameraParams::XIRIS, [400, 380, 480, 360], PointPx::new(640.0, 560.0), 0.7)
            }
            SynthCamera::Nit => (128, 128, CameraParams::NIT, [16, 24, 96, 72], PointPx::new(64.0, 60.0), 0.6),
        };
        let gsd_mm = PinholeCamera::new(&camera, frame_width, frame_height).mm_per_px();
        SynthScene { params, frame_width, frame_height, camera, roi, c0, gsd_mm, edge_blur_px }
    }

    /// Substrate millimetres per pixel.
    pub fn mm_per_px(&self) -> f64 {
        self.gsd_mm
    }

    fn time_s(&self, index: usize) -> f64 {
        let jitter = (unit(hash2(self.params.seed ^ 0x7453, index as u64)) - 0.5) * 0.001;
        (index as f64 / self.params.fps + jitter).max(0.0)
    }

    /// Centre offset `c(ξ)`, mm.
    fn center_mm(&self, xi_mm: f64) -> f64 {
        let p = &self.params;
        let l = p.wander_period_mm.max(1.0);
        p.wander_mm * (0.8 * (2.0 * PI * xi_mm / l).sin() + 0.2 * (2.0 * PI * xi_mm / (0.45 * l) + 1.0).sin())
    }

    /// Width `w(ξ)`, mm.
    fn width_at_mm(&self, xi_mm: f64) -> f64 {
        let p = &self.params;
        // The change reaches C0 at `step_at` of the recording.
        let t_step = p.step_at * p.frames as f64 / p.fps;
        let xi_step = p.travel_speed_mm_s * t_step - self.pool_and_cooling_px().0 * self.gsd_mm;
        let ramp = p.step_ramp_mm.max(1e-6);
        let u = ((xi_mm - xi_step) / ramp + 0.5).clamp(0.0, 1.0);
        let smooth = u * u * (3.0 - 2.0 * u);
        p.width_mm + (p.step_width_mm - p.width_mm) * smooth
    }

    fn is_flash(&self, index: usize) -> bool {
        matches!(self.phase(index), LayerPhase::Bead { .. })
            && self.params.noise
            && unit(hash2(self.params.seed ^ 0xF1A5, index as u64)) < self.params.saturation_rate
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

    /// The truth of frame `index`.
    pub fn truth(&self, index: usize) -> TruthRow {
        let (bead, measurable) = match self.phase(index) {
            LayerPhase::Bead { bead, .. } => (bead, !self.is_flash(index)),
            LayerPhase::Gap { .. } => (0, false),
        };
        let t_global = self.time_s(index);
        let t = self.bead_time_s(index);
        let (pool_px, _) = self.pool_and_cooling_px();
        let xi0 = self.params.travel_speed_mm_s * t - pool_px * self.gsd_mm;
        let w = self.width_at_mm(xi0);
        let c = self.center_mm(xi0) / self.gsd_mm;
        let phi = self.params.travel_direction_deg.to_radians();
        let n = (phi.sin(), -phi.cos());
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
        format!("frame_{index:06}.png")
    }

    /// Pool distance ahead of C0 and cooling length, px.
    fn pool_and_cooling_px(&self) -> (f64, f64) {
        (16.6 / self.gsd_mm, 27.7 / self.gsd_mm)
    }

    /// Renders frame `index`.
    pub fn render(&self, index: usize) -> DynamicImage {
        let p = &self.params;
        let mut rng = Rng::new(hash2(p.seed, index as u64));
        let (bead, arc_off_frames) = match self.phase(index) {
            LayerPhase::Bead { bead, .. } => (bead, 0),
            LayerPhase::Gap { after, since } => (after, since),
        };
        let arc_on = arc_off_frames == 0;
        // Without the arc the scene is dark: no reflected arc light, only the cooling bead's
        // own glow, fading over about a second.
        let lit = if arc_on { 1.0 } else { 0.12 };
        let afterglow = if arc_on { 1.0 } else { 0.3 * (-(arc_off_frames as f64) / p.fps).exp() };
        let noise = p.noise;
        let neighbour = p.neighbour_side(bead);
        let (layer, place) = p.layer_position(bead);
        // The earlier beads' side along n: left is +n.
        let side_n = p.previous_side.sign_along_n();
        let t = self.bead_time_s(index);
        let (w, h) = (self.frame_width as usize, self.frame_height as usize);
        let phi = p.travel_direction_deg.to_radians();
        let d = (phi.cos(), phi.sin());
        let n = (phi.sin(), -phi.cos());
        let (s_pool, cooling) = self.pool_and_cooling_px();
        let pool = (self.c0.x + s_pool * d.0, self.c0.y + s_pool * d.1);
        let gsd = self.gsd_mm;

        // Per-frame values.
        let flash = self.is_flash(index);
        let light = if noise { 1.0 + 0.08 * (2.0 * PI * t / 3.0).sin() + 0.02 * rng.normal() } else { 1.0 };
        let flicker = if noise { 0.6 + 0.4 * (2.0 * PI * 70.0 * t).sin().abs() + 0.1 * rng.normal() } else { 0.0 };
        let glare_amp = if !arc_on {
            0.0
        } else if flash {
            16000.0
        } else {
            400.0 * flicker.max(0.0)
        };
        let glare_r0 = 2.8 / gsd;

        // Bead profile tables along s, every 0.25 px over the frame diagonal.
        let diag = (w as f64).hypot(h as f64);
        let s_lo = -diag;
        let steps = (2.0 * diag / 0.25) as usize + 2;
        let mut tab_c = Vec::with_capacity(steps);
        let mut tab_w = Vec::with_capacity(steps);
        let mut tab_cn = Vec::with_capacity(steps);
        for i in 0..steps {
            let s = s_lo + i as f64 * 0.25;
            let xi = p.travel_speed_mm_s * t + (s - s_pool) * gsd;
            tab_c.push(self.center_mm(xi) / gsd);
            tab_w.push(self.width_at_mm(xi) / gsd);
            // The earlier bead, deposited `step_over` away with the same nominal width.
            tab_cn.push(side_n * (self.center_mm(xi + 11.0) * 0.5 + p.step_over * p.width_mm) / gsd);
        }
        let lookup = |tab: &[f64], s: f64| {
            let f = ((s - s_lo) / 0.25).clamp(0.0, (steps - 2) as f64);
            let i = f as usize;
            let a = f - i as f64;
            tab[i] * (1.0 - a) + tab[i + 1] * a
        };

        // Fumes: three drifting Gaussian blobs, separable so each costs two table reads.
        let fume_r = 8.0 / gsd;
        let mut fume_rows: Vec<(f64, Vec<f64>, Vec<f64>)> = Vec::new();
        if noise {
            for k in 0..3u64 {
                let mut r = Rng::new(hash2(p.seed ^ 0xF00, k));
                let (u0, v0) = (r.uniform() * w as f64, r.uniform() * h as f64);
                let (vu, vv) = ((r.uniform() - 0.5) * 0.3 * w as f64, (r.uniform() - 0.5) * 0.3 * h as f64);
                let (mu, mv) = (u0 + vu * t, v0 + vv * t);
                let strength = 0.12 + 0.1 * r.uniform();
                let gx = (0..w).map(|x| (-((x as f64 - mu).powi(2)) / (2.0 * fume_r * fume_r)).exp()).collect();
                let gy = (0..h).map(|y| (-((y as f64 - mv).powi(2)) / (2.0 * fume_r * fume_r)).exp()).collect();
                fume_rows.push((strength, gx, gy));
            }
        }

        let sigma_e = self.edge_blur_px;
        // Φ(dist / σ) for a bead point `dist` px inside the edge.
        let edge = |dist: f64| blurred_step(dist / sigma_e);

        let substrate = 35.0;
        // A cooled bead still reflects arc light (visible camera); in the infrared its
        // emission, ∝ T⁴, has fallen almost to the substrate's.
        let cool_glow = match p.camera {
            SynthCamera::Xiris => 25.0,
            SynthCamera::Nit => 8.0,
        };
        let neighbour_glow = p.neighbour_glow.unwrap_or(cool_glow);
        let step_px = p.step_over * p.width_mm / gsd;
        let half_nominal = 0.5 * p.width_mm / gsd;
        // Older beads of the layer beside the earlier one (cooler with age), and the earlier
        // layer underneath: crests staggered half a step, valleys where they meet.
        let older: Vec<f64> = (2..=place).map(|k| side_n * k as f64 * step_px).collect();
        let under: Vec<f64> = if layer >= 1 {
            (0..p.beads.max(1)).map(|i| side_n * (place as f64 - i as f64 - 0.5) * step_px).collect()
        } else {
            Vec::new()
        };
        let mut out = vec![0f64; w * h];
        for y in 0..h {
            for x in 0..w {
                let (rx, ry) = (x as f64 - self.c0.x, y as f64 - self.c0.y);
                let s = rx * d.0 + ry * d.1;
                let q = rx * n.0 + ry * n.1;
                let mut v = lit * (substrate + 4.0 * ((x as f64 * 0.05).sin() * (y as f64 * 0.031).cos()));
                // Earlier bead: cool and barely above the substrate in a single-bead recording;
                // warm in a layer (W2). It hides what lies beside it.
                let e_n = match neighbour {
                    Some(_) => edge(half_nominal - (q - lookup(&tab_cn, s)).abs()),
                    None => 0.0,
                };
                // The earlier layer: bead crests (a dome each), the highest one shows.
                let mut crest = 0.0f64;
                for &qi in &under {
                    let r = (q - qi) / half_nominal;
                    crest = crest.max(edge(half_nominal - (q - qi).abs()) * (1.0 - 0.6 * (r * r).min(1.0)));
                }
                v += lit * cool_glow * crest * (1.0 - e_n);
                // Older beads of the layer, cool.
                for &qo in &older {
                    let e = edge(half_nominal - (q - qo).abs()) * (1.0 - e_n);
                    v = v * (1.0 - e) + (lit * (substrate + cool_glow)) * e;
                }
                v += lit * neighbour_glow * e_n;
                if s < s_pool {
                    let back = s_pool - s;
                    let c = lookup(&tab_c, s);
                    let half = 0.5 * lookup(&tab_w, s);
                    let e = edge(half - (q - c).abs());
                    if e > 0.0 {
                        let glow = 190.0 * afterglow * (-back / cooling).exp();
                        let r = (q - c) / half;
                        let dome = 1.0 - 0.1 * (r * r).min(1.0);
                        let bead = lit * substrate + glow * dome;
                        v = v * (1.0 - e) + bead * e;
                    }
                }
                if noise {
                    let (gx, gy) = (x as f64 - pool.0, y as f64 - pool.1);
                    v += glare_amp / (1.0 + (gx * gx + gy * gy) / (glare_r0 * glare_r0));
                    let mut fume = 1.0;
                    for (strength, fx, fy) in &fume_rows {
                        fume -= strength * fx[x] * fy[y];
                    }
                    v *= fume * light;
                }
                out[y * w + x] = v;
            }
        }

        if noise && arc_on {
            // Spatter: short bright streaks flying out of the pool.
            let count = (rng.uniform() * 7.0) as usize;
            for _ in 0..count {
                let (cx, cy) = (rng.uniform() * w as f64, rng.uniform() * h as f64);
                let ang = rng.uniform() * PI;
                let len = (0.2 + 0.6 * rng.uniform()) / gsd;
                let bright = 180.0 + 80.0 * rng.uniform();
                let steps = (len * 2.0).ceil() as usize + 1;
                for k in 0..steps {
                    let f = k as f64 / steps as f64 - 0.5;
                    let (px, py) = (cx + f * len * ang.cos(), cy + f * len * ang.sin());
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
        if noise {
            // Sensor noise: read noise plus shot noise.
            for v in out.iter_mut() {
                *v += (1.5 + 0.12 * v.max(0.0).sqrt() * 2.0) * rng.normal();
            }
        }

        match p.camera {
            SynthCamera::Xiris => {
                let data = out.iter().map(|&v| v.round().clamp(0.0, 255.0) as u8).collect();
                DynamicImage::ImageLuma8(GrayImage::from_raw(w as u32, h as u32, data).unwrap_or_default())
            }
            SynthCamera::Nit => {
                let data: Vec<u16> =
                    out.iter().map(|&v| (800.0 + 60.0 * v).round().clamp(0.0, 16383.0) as u16).collect();
                DynamicImage::ImageLuma16(
                    ImageBuffer::<Luma<u16>, Vec<u16>>::from_raw(w as u32, h as u32, data).unwrap_or_default(),
                )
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
             [measure]\nc0_px = [{:?}, {:?}]\ntravel_direction_deg = {:?}\npolarity = \"bright\"\n",
            match p.camera {
                SynthCamera::Xiris => "Xiris XVC-1000 (1280×1024, 8-bit)",
                SynthCamera::Nit => "NIT Tachyon 16k (128×128, 14-bit)",
            },
            self.camera.focal_length_mm,
            self.camera.pixel_size_um,
            self.camera.distance_mm,
            self.c0.x,
            self.c0.y,
            p.travel_direction_deg,
        );
        if p.camera == SynthCamera::Nit {
            s.push_str("\n[gray]\nsaturation_level = 16383   # 14-bit counts\n");
        }
        s
    }
}

/// What [`write_recording`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthOutput {
    /// The frames folder (with `timestamps.csv`).
    pub frames_dir: PathBuf,
    /// The config that fits the frames.
    pub config_path: PathBuf,
    /// The ground truth.
    pub truth_path: PathBuf,
    /// The truth rows.
    pub truth: Vec<TruthRow>,
}

/// Renders a recording into `out_dir`: `frames/frame_NNNNNN.png`, `frames/timestamps.csv`,
/// `config.toml` and `truth.csv`. Frames render in parallel.
///
/// # Errors
/// [`SinkError`] if a file cannot be written.
pub fn write_recording(scene: &SynthScene, out_dir: &Path) -> Result<SynthOutput, SinkError> {
    use rayon::prelude::*;
    let frames_dir = out_dir.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|source| SinkError::Io { path: frames_dir.clone(), source })?;
    (0..scene.params.total_frames()).into_par_iter().try_for_each(|i| {
        let path = frames_dir.join(scene.file_name(i));
        scene.render(i).save(&path).map_err(|source| SinkError::Image { path, source })
    })?;
    let truth: Vec<TruthRow> = (0..scene.params.total_frames()).map(|i| scene.truth(i)).collect();
    #[derive(Serialize)]
    struct Stamp<'a> {
        file: &'a str,
        time_s: f64,
    }
    let stamps: Vec<Stamp> = truth.iter().map(|t| Stamp { file: &t.file, time_s: t.time_s }).collect();
    crate::io::sink::csv::write_all(&frames_dir.join(crate::io::source::TIMESTAMPS_FILE), &stamps)?;
    let truth_path = out_dir.join("truth.csv");
    crate::io::sink::csv::write_all(&truth_path, &truth)?;
    let config_path = out_dir.join("config.toml");
    std::fs::write(&config_path, scene.config_toml())
        .map_err(|source| SinkError::Io { path: config_path.clone(), source })?;
    Ok(SynthOutput { frames_dir, config_path, truth_path, truth })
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
    fn rendering_is_deterministic() {
        let mut p = SynthParams::new(SynthCamera::Nit);
        p.frames = 3;
        let scene = SynthScene::new(p);
        assert_eq!(scene.render(1), scene.render(1));
        assert_ne!(scene.render(1), scene.render(2));
    }
}
