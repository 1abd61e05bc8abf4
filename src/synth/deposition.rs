//! A synthetic deposition with the robot: an arm (a preset) carries the torch orthogonal to
//! the substrate along a straight or circular path, a camera rides on the flange behind the
//! torch, and the joint log and the frames are rendered together, so that the whole
//! placement path (joints → FK → camera pose → back-projection) can be checked against truth.
//!
//! Geometry, base frame, mm: the substrate is the plane `z = substrate_z_mm`; the TCP moves
//! along the path at `travel_speed_mm_s` with tool0's z axis pointing down and its x axis at
//! the path heading plus `yaw_offset_deg` (a torch not aligned with travel makes the bead
//! run at an angle across the image). The camera sits `camera_back_mm` behind the torch on
//! tool0's −x, looking down from `camera_height_mm` above the substrate, image +v along
//! tool0 +x. The joints come from numeric inverse kinematics every `1/log_rate_hz` s.
//!
//! The bead: deposited along the path up to the TCP, its centerline `c(ξ)` off the path by
//! a known wander (left positive), its width `width_mm`; each frame is ray-cast pixel by pixel
//! onto the substrate and shaded by [`super::shading`], the model the image-space generator
//! ([`super::SynthScene`]) uses too. The planned path is a [`PathShape`] of the kinematics
//! layer, which the two-camera simulation plans with as well.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use image::{DynamicImage, GrayImage};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::shading::{self, BeadShading};
use super::writer::{self, RecordingFiles, SynthRecording};
use super::SynthError;
use crate::base::grid::PointPx;
use crate::base::rng::{hash2, Rng};
use crate::io::SinkError;
use crate::kinematics::path::{PathCoords, PathShape};
use crate::kinematics::robot::ik::{facing_down, follow, solve, IkParams, SEED_FLANGE_DOWN_DEG};
use crate::kinematics::robot::presets::preset;
use crate::kinematics::robot::SerialChain;
use crate::vision::camera::{CameraParams, PinholeCamera};

/// Frame size of the flange camera (the Xiris XVC-1000), px.
const FRAME_SIZE: (u32, u32) = (1280, 1024);
/// ROI size around C0, px.
const ROI_SIZE: (u32, u32) = (480, 360);
/// The optics' blur of an edge, σ, px.
const EDGE_BLUR_PX: f64 = 0.7;
/// The joint log starts this long before the first frame and ends this long after the last, s.
const LOG_LEAD_S: f64 = 0.2;
/// Iterations of the inverse kinematics along the path.
const IK_ITERATIONS: usize = 500;
/// The ROI must see bead on both sides of the measuring line: a frame is measurable once the
/// bead reaches this far behind C0, mm.
const MIN_BEAD_BEHIND_C0_MM: f64 = 8.0;
/// Salt of the sensor noise's per-frame seed.
const SALT_NOISE: u64 = 0xDE90;
/// Salt of the camera shake's random stream.
const SALT_SHAKE: u64 = 0x5AC3;
/// Spacing of the planned path's points in `path.csv`, mm (at most).
const PATH_CSV_STEP_MM: f64 = 0.5;

/// What to render.
#[derive(Clone, Debug, PartialEq)]
pub struct DepositionParams {
    /// Arm preset.
    pub robot: String,
    /// Planned TCP path.
    pub path: PathShape,
    /// Path length deposited, mm.
    pub length_mm: f64,
    /// TCP speed, mm/s.
    pub travel_speed_mm_s: f64,
    /// Frame rate, frames/s.
    pub fps: f64,
    /// Joint log rate, Hz (KUKA RSI: 250).
    pub log_rate_hz: f64,
    /// Substrate height in the base frame, mm.
    pub substrate_z_mm: f64,
    /// Torch length from the flange to the TCP, mm.
    pub torch_length_mm: f64,
    /// Camera behind the torch along tool0 −x, mm.
    pub camera_back_mm: f64,
    /// Camera lens above the substrate, mm.
    pub camera_height_mm: f64,
    /// Camera tilted about its x axis (image rows), degrees; 0 looks straight down. A tilted
    /// camera is placed so that its optical axis still meets the substrate `camera_back_mm`
    /// behind the torch, and the config gets the substrate plane.
    pub camera_tilt_deg: f64,
    /// Tool0 x against the path heading, degrees.
    pub yaw_offset_deg: f64,
    /// Bead width, mm.
    pub width_mm: f64,
    /// Centerline wander off the path, amplitude mm.
    pub wander_mm: f64,
    /// Wander wavelength, mm.
    pub wander_period_mm: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Sensor noise and glare on.
    pub noise: bool,
    /// Beads of a layer (parallel passes of a straight path), each `length_mm` long.
    pub passes: usize,
    /// Each pass lies this far to the left of the one before (negative: to the right), mm.
    pub step_over_mm: f64,
    /// Arc off between passes, s: the TCP goes back to the next pass's start in a straight line.
    pub gap_s: f64,
    /// The camera's mount shaking, px: each frame is rendered from a camera moved in the
    /// substrate plane by a random offset of this standard deviation along each axis (in px
    /// at the image centre), which the joint log does not see, so the placed centre scatters
    /// around the truth by as much (a variance of 5 px² is the dissertation's camera 1). 0:
    /// still.
    pub camera_shake_px: f64,
    /// Defects planted along every pass (a narrow stretch, a bulge, a wandering stretch of
    /// centerline, a stretch under fumes): what `measure`'s `[spec]` must find.
    pub defects: Vec<PlantedDefect>,
}

/// What a planted defect changes along its stretch of the bead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlantedKind {
    /// The bead narrower by the amount, mm.
    Narrow,
    /// The bead wider by the amount, mm.
    Wide,
    /// The centerline moved to the left by the amount (negative: right), mm.
    Wander,
    /// A dense fume cloud over the measuring line while it passes the stretch (the amount is
    /// not used): those frames are not measurable.
    Fumes,
}

/// A defect planted on the stretch `from_mm..to_mm` of path arc length ξ (from the pass's
/// start), sharp at both ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantedDefect {
    /// What it changes.
    pub kind: PlantedKind,
    /// Where it starts along the pass, mm.
    pub from_mm: f64,
    /// Where it ends, mm.
    pub to_mm: f64,
    /// By how much, mm.
    pub amount_mm: f64,
}

impl PlantedDefect {
    fn covers(&self, kind: PlantedKind, xi: f64) -> bool {
        self.kind == kind && xi >= self.from_mm && xi <= self.to_mm
    }

    /// The share (0 to 1) of the amount at arc length `xi`: it rises over [`PLANTED_RAMP_MM`]
    /// (a smooth step, at most half the stretch) after `from_mm` and falls as long before
    /// `to_mm`, as a bead's width or placement changes along it.
    fn share(&self, kind: PlantedKind, xi: f64) -> f64 {
        if !self.covers(kind, xi) {
            return 0.0;
        }
        let ramp = PLANTED_RAMP_MM.min(0.5 * (self.to_mm - self.from_mm));
        let x = ((xi - self.from_mm).min(self.to_mm - xi) / ramp).clamp(0.0, 1.0);
        x * x * (3.0 - 2.0 * x)
    }
}

/// How long a planted width or wander defect takes to reach its amount, mm.
pub const PLANTED_RAMP_MM: f64 = 2.0;

/// [`PlantedKind::Fumes`]: the cloud's radius around C0's substrate point, mm, and its opacity.
const FUMES_RADIUS_MM: f64 = 12.0;
/// See [`FUMES_RADIUS_MM`].
const FUMES_OPACITY: f64 = 0.97;

impl DepositionParams {
    /// The bead's width at arc length `xi` of a pass, mm (the planted narrow and wide
    /// stretches included).
    pub fn width_at_mm(&self, xi: f64) -> f64 {
        self.defects.iter().fold(self.width_mm, |w, d| {
            w + d.amount_mm * (d.share(PlantedKind::Wide, xi) - d.share(PlantedKind::Narrow, xi))
        })
    }

    /// Whether the planted fumes hide arc length `xi` of a pass.
    pub fn fumes_at(&self, xi: f64) -> bool {
        self.defects.iter().any(|d| d.covers(PlantedKind::Fumes, xi))
    }

    /// A straight 80 mm bead at 10 mm/s on the KR90 R2700, torch turned 20° off the path.
    pub fn line() -> Self {
        DepositionParams {
            robot: "kr90_r2700".into(),
            path: PathShape::Line { start_mm: [1450.0, -40.0], heading_deg: 30.0 },
            length_mm: 80.0,
            travel_speed_mm_s: 10.0,
            fps: 12.0,
            log_rate_hz: 250.0,
            substrate_z_mm: 500.0,
            torch_length_mm: 400.0,
            camera_back_mm: 20.0,
            camera_height_mm: 285.0,
            camera_tilt_deg: 0.0,
            yaw_offset_deg: 20.0,
            width_mm: 6.5,
            wander_mm: 0.5,
            wander_period_mm: 50.0,
            seed: 1,
            noise: true,
            passes: 1,
            step_over_mm: 0.0,
            gap_s: 0.0,
            camera_shake_px: 0.0,
            defects: Vec::new(),
        }
    }

    /// A layer of `passes` straight beads at the flat model's step-over (0.667 w), each to
    /// the left of the one before, 1 s of arc-off return between them.
    pub fn layer(passes: usize) -> Self {
        let line = DepositionParams::line();
        DepositionParams {
            passes,
            step_over_mm: crate::layer::bead_geometry::FLAT_STEP_OVER * line.width_mm,
            gap_s: 1.0,
            length_mm: 50.0,
            ..line
        }
    }

    /// Time of one pass, s.
    pub fn pass_s(&self) -> f64 {
        self.length_mm / self.travel_speed_mm_s
    }

    /// The planned path of pass `k` (0-based): the path moved `k × step_over_mm` to its left.
    pub fn pass_path(&self, k: usize) -> PathShape {
        self.path.parallel(k as f64 * self.step_over_mm)
    }

    /// Where time `t` falls: `(pass, t − pass start)`; `in_pass` false in the gap after it.
    pub fn phase(&self, t: f64) -> (usize, f64, bool) {
        let period = self.pass_s() + self.gap_s;
        let k = if t <= 0.0 { 0 } else { ((t / period).floor() as usize).min(self.passes.max(1) - 1) };
        let local = t - k as f64 * period;
        (k, local, local <= self.pass_s() || k + 1 == self.passes.max(1))
    }

    /// The TCP on the substrate at `t`, base x y mm, and the tool's heading, rad: along pass
    /// `k` at the travel speed, then straight back to the next pass's start with the torch
    /// keeping its orientation.
    pub fn tcp_at(&self, t: f64) -> ([f64; 2], f64) {
        let (k, local, in_pass) = self.phase(t);
        let path = self.pass_path(k);
        if in_pass {
            let xi = self.travel_speed_mm_s * local;
            return (path.point(xi), path.heading_rad(xi) + self.yaw_offset_deg.to_radians());
        }
        let (a, b) = (path.point(self.length_mm), self.pass_path(k + 1).point(0.0));
        let f = ((local - self.pass_s()) / self.gap_s.max(1e-9)).clamp(0.0, 1.0);
        let yaw = path.heading_rad(self.length_mm) + self.yaw_offset_deg.to_radians();
        ([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])], yaw)
    }

    /// A 105 mm arc of radius 60 mm at 10 mm/s, the torch turning with the path.
    pub fn circle() -> Self {
        DepositionParams {
            path: PathShape::Circle { centre_mm: [1500.0, 0.0], radius_mm: 60.0, start_angle_deg: -90.0 },
            length_mm: 105.0,
            yaw_offset_deg: 0.0,
            ..DepositionParams::line()
        }
    }
}

/// One row of the deposition's `truth.csv`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DepositionTruth {
    /// 0-based frame index.
    pub frame: usize,
    /// Capture time, s.
    pub time_s: f64,
    /// TCP, base frame, mm.
    pub tcp_x_mm: f64,
    /// See `tcp_x_mm`.
    pub tcp_y_mm: f64,
    /// See `tcp_x_mm`.
    pub tcp_z_mm: f64,
    /// Commanded travel speed, mm/s.
    pub travel_speed_mm_s: f64,
    /// 1 when the bead under C0 is deposited (the frame can be measured).
    pub measurable: u8,
    /// The true centerline point nearest C0's substrate point, base frame, mm.
    pub center_x_mm: f64,
    /// See `center_x_mm`.
    pub center_y_mm: f64,
    /// Left normal of the centerline there (unit, x y).
    pub normal_x: f64,
    /// See `normal_x`.
    pub normal_y: f64,
    /// Centerline off the planned path there, mm, left positive.
    pub deviation_mm: f64,
    /// Bead width, mm.
    pub width_mm: f64,
    /// Image direction of the bead at C0, degrees.
    pub travel_direction_deg: f64,
    /// Bead (pass) number, 1-based; 0 with the arc off between passes.
    pub bead: usize,
}

/// The laid-out scene: camera, mounting, joints along the path.
#[derive(Clone, Debug)]
pub struct DepositionScene {
    /// Settings.
    pub params: DepositionParams,
    chain: SerialChain,
    /// Camera intrinsics (Xiris XVC-1000 with a 35 mm lens).
    pub camera_params: CameraParams,
    camera: PinholeCamera,
    shading: BeadShading,
    /// Frame size, px.
    pub frame_size: (u32, u32),
    /// tool0 → camera.
    pub hand_eye: Isometry3<f64>,
    /// tool0 → TCP.
    pub tcp: Isometry3<f64>,
    /// Joint log: times (s, frame clock) and joints (rad).
    pub log: Vec<(f64, Vec<f64>)>,
    /// C0, frame px.
    pub c0: PointPx,
    /// ROI `[x, y, w, h]`.
    pub roi: [u32; 4],
    /// The log starts this long before the first frame, s.
    pub lead_s: f64,
}

/// What one frame sees of the deposition.
struct DepositionFrame {
    /// Whether the arc burns (a pass is being deposited).
    in_pass: bool,
    /// The current (or, between passes, the last) pass's path.
    path: PathShape,
    /// How far along it the bead reaches, mm.
    xi_tcp: f64,
    /// The light level ([`shading::light_level`]).
    lit: f64,
    /// The earlier passes and their glow over the substrate, working units.
    earlier: Vec<(PathShape, f64)>,
    /// The TCP on the substrate, base x y mm (the glare's centre).
    tcp: [f64; 2],
}

impl DepositionScene {
    /// Lays out the scene: mounts the camera, solves the joints along the path, puts C0 and
    /// the ROI on the bead.
    ///
    /// # Errors
    /// [`SynthError::Robot`] if the preset is unknown or the arm cannot reach the path,
    /// [`SynthError::LayerNeedsLine`] for several passes of a circle,
    /// [`SynthError::C0BehindCamera`] if the camera does not look at the bead.
    pub fn new(params: DepositionParams) -> Result<DepositionScene, SynthError> {
        let chain = preset(&params.robot)?;
        if params.passes > 1 && !matches!(params.path, PathShape::Line { .. }) {
            return Err(SynthError::LayerNeedsLine { passes: params.passes });
        }
        // 1. The camera and its mounting on the flange.
        let tilt = params.camera_tilt_deg.to_radians();
        // Along the optical axis to the substrate.
        let distance_mm = params.camera_height_mm / tilt.cos();
        let camera_params = CameraParams { distance_mm, ..CameraParams::XIRIS };
        let camera = PinholeCamera::new(&camera_params, FRAME_SIZE.0, FRAME_SIZE.1);
        let shading = BeadShading::on_substrate(camera.mm_per_px(), EDGE_BLUR_PX);
        let tcp = Isometry3::translation(0.0, 0.0, params.torch_length_mm);
        let hand_eye = Self::hand_eye(&params, tilt);
        // 2. The joints along the whole deposition.
        let log = Self::joint_log(&params, &chain, &tcp)?;
        let mut scene = DepositionScene {
            params,
            chain,
            camera_params,
            camera,
            shading,
            frame_size: FRAME_SIZE,
            hand_eye,
            tcp,
            log,
            c0: PointPx::new(0.0, 0.0),
            roi: [0, 0, 0, 0],
            lead_s: LOG_LEAD_S,
        };
        // 3. C0 and the ROI around it.
        scene.c0 = scene.c0_on_bead()?;
        scene.roi = scene.roi_around_c0();
        Ok(scene)
    }

    /// tool0 → camera: `camera_back_mm` behind the torch, `camera_height_mm` above the
    /// substrate, tilted by `tilt` rad about its own x axis.
    fn hand_eye(params: &DepositionParams, tilt: f64) -> Isometry3<f64> {
        // Camera axes in tool0: x = −y₀, y = x₀, z = z₀ (image +v along tool0 +x), then tilted
        // about the camera's own x axis.
        let rot =
            UnitQuaternion::from_euler_angles(0.0, 0.0, -PI / 2.0) * UnitQuaternion::from_euler_angles(tilt, 0.0, 0.0);
        let axis = rot * Vector3::z();
        // The optical axis meets the substrate (tool0 z = torch length) `camera_back_mm` behind the TCP.
        let reach = params.camera_height_mm / axis.z;
        Isometry3::from_parts(
            Translation3::new(
                -params.camera_back_mm - reach * axis.x,
                -reach * axis.y,
                params.torch_length_mm - params.camera_height_mm,
            ),
            rot,
        )
    }

    /// The joint log at `log_rate_hz`, from [`LOG_LEAD_S`] before the first frame to as long
    /// after the last: times (s, frame clock) and joints (rad).
    fn joint_log(
        params: &DepositionParams,
        chain: &SerialChain,
        tcp: &Isometry3<f64>,
    ) -> Result<Vec<(f64, Vec<f64>)>, SynthError> {
        let lead_s = LOG_LEAD_S;
        let passes = params.passes.max(1) as f64;
        let duration = passes * params.pass_s() + (passes - 1.0) * params.gap_s;
        let n = ((duration + 2.0 * lead_s) * params.log_rate_hz).ceil() as usize + 1;
        let seed: Vec<f64> = SEED_FLANGE_DOWN_DEG.iter().map(|d| d.to_radians()).collect();
        let ik = IkParams { max_iterations: IK_ITERATIONS, ..IkParams::default() };
        let times: Vec<f64> = (0..n).map(|k| -lead_s + k as f64 / params.log_rate_hz).collect();
        let joints = follow(chain, times.iter().map(|&t| Self::flange_target(params, tcp, t)), &seed, &ik)?;
        Ok(times.into_iter().zip(joints).collect())
    }

    /// C0: the image of the bead centre `camera_back_mm` of path behind the TCP, at a frame
    /// in the middle of the first pass (the geometry repeats along a line or a circle),
    /// rounded to 0.1 px.
    fn c0_on_bead(&self) -> Result<PointPx, SynthError> {
        let t_mid = self.params.pass_s() / 2.0;
        let pose = self.camera_pose(t_mid);
        let xi = self.params.travel_speed_mm_s * t_mid - self.params.camera_back_mm;
        let [x, y] = self.params.path.point(xi);
        let p = Point3::new(x, y, self.params.substrate_z_mm);
        let c0 = self
            .camera
            .project(&pose.inverse_transform_point(&p))
            .ok_or(SynthError::C0BehindCamera { back_mm: self.params.camera_back_mm, t_s: t_mid })?;
        Ok(PointPx::new((c0.x * 10.0).round() / 10.0, (c0.y * 10.0).round() / 10.0))
    }

    /// The ROI of [`ROI_SIZE`] centred on C0, kept inside the frame.
    fn roi_around_c0(&self) -> [u32; 4] {
        let (rw, rh) = ROI_SIZE;
        let rx = (self.c0.x - rw as f64 / 2.0).clamp(0.0, (self.frame_size.0 - rw) as f64) as u32;
        let ry = (self.c0.y - rh as f64 / 2.0).clamp(0.0, (self.frame_size.1 - rh) as f64) as u32;
        [rx, ry, rw, rh]
    }

    fn flange_target(params: &DepositionParams, tcp: &Isometry3<f64>, t: f64) -> Isometry3<f64> {
        let ([x, y], yaw) = params.tcp_at(t);
        facing_down(Point3::new(x, y, params.substrate_z_mm), yaw) * tcp.inverse()
    }

    /// Joints at time `t` (exact inverse kinematics of the nearest log sample's neighbourhood:
    /// solved from it).
    fn joints_at(&self, t: f64) -> Vec<f64> {
        let k = (((t + self.lead_s) * self.params.log_rate_hz).round().max(0.0) as usize).min(self.log.len() - 1);
        let target = Self::flange_target(&self.params, &self.tcp, t);
        solve(&self.chain, &target, &self.log[k].1, &IkParams::default())
            .ok()
            .flatten()
            .unwrap_or_else(|| self.log[k].1.clone())
    }

    /// The camera pose at time `t`, base frame.
    pub fn camera_pose(&self, t: f64) -> Isometry3<f64> {
        let q = self.joints_at(t);
        self.chain.pose(&q).unwrap_or_else(|_| Isometry3::identity()) * self.hand_eye
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        let p = &self.params;
        let passes = p.passes.max(1) as f64;
        ((passes * p.pass_s() + (passes - 1.0) * p.gap_s) * p.fps).floor() as usize
    }

    /// Time of frame `index`, s.
    pub fn time_s(&self, index: usize) -> f64 {
        index as f64 / self.params.fps
    }

    /// Centerline offset from the path at arc length `xi`, mm.
    pub fn wander_mm(&self, xi: f64) -> f64 {
        let p = &self.params;
        let planted: f64 = p.defects.iter().map(|d| d.amount_mm * d.share(PlantedKind::Wander, xi)).sum();
        p.wander_mm * (2.0 * PI * xi / p.wander_period_mm.max(1.0)).sin() + planted
    }

    /// C0's substrate point at time `t` and its arc length along the pass's path, mm.
    fn c0_on_substrate(&self, pose: &Isometry3<f64>, path: &PathShape) -> (Point3<f64>, f64) {
        let substrate = Point3::new(0.0, 0.0, self.params.substrate_z_mm);
        let at_c0 = self.camera.onto_plane(pose, self.c0, &substrate, &Vector3::z()).unwrap_or(substrate);
        (at_c0, path.coords(at_c0.x, at_c0.y).along_mm)
    }

    /// The truth of frame `index`.
    pub fn truth(&self, index: usize) -> DepositionTruth {
        let p = &self.params;
        let t = self.time_s(index);
        let pose = self.camera_pose(t);
        let (pass, local, in_pass) = p.phase(t);
        let path = p.pass_path(pass);
        let xi_tcp = p.travel_speed_mm_s * local;
        let ([tx, ty], _) = p.tcp_at(t);
        // C0's substrate point, then the nearest centerline point (ξ fixed by C0, q by the wander).
        let (_, xi) = self.c0_on_substrate(&pose, &path);
        let c = self.wander_mm(xi);
        let [px, py] = path.point(xi);
        let h = path.heading_rad(xi);
        let left = (-h.sin(), h.cos());
        // The bead's direction in the image at C0 (the wander's slope included).
        let slope = self.params.wander_mm * 2.0 * PI / p.wander_period_mm.max(1.0)
            * (2.0 * PI * xi / p.wander_period_mm.max(1.0)).cos();
        let dir = Vector3::new(h.cos() + slope * left.0, h.sin() + slope * left.1, 0.0).normalize();
        let a = Point3::new(px + c * left.0, py + c * left.1, p.substrate_z_mm);
        let (ia, ib) = (
            self.camera.project(&pose.inverse_transform_point(&a)),
            self.camera.project(&pose.inverse_transform_point(&(a + dir))),
        );
        let travel_direction_deg = match (ia, ib) {
            (Some(a), Some(b)) => (b.y - a.y).atan2(b.x - a.x).to_degrees(),
            _ => f64::NAN,
        };
        let measurable = u8::from(in_pass && xi > MIN_BEAD_BEHIND_C0_MM && xi < xi_tcp && !p.fumes_at(xi));
        DepositionTruth {
            frame: index,
            time_s: t,
            tcp_x_mm: tx,
            tcp_y_mm: ty,
            tcp_z_mm: p.substrate_z_mm,
            travel_speed_mm_s: p.travel_speed_mm_s,
            measurable,
            center_x_mm: a.x,
            center_y_mm: a.y,
            normal_x: left.0,
            normal_y: left.1,
            deviation_mm: c,
            width_mm: p.width_at_mm(xi),
            travel_direction_deg,
            bead: if in_pass { pass + 1 } else { 0 },
        }
    }

    /// Renders frame `index` by casting every pixel's ray onto the substrate. Earlier passes of
    /// a layer lie beside the current one: the last one warm (the W2 contrast), older ones
    /// cool; between passes the arc is off and the scene dark.
    pub fn render(&self, index: usize) -> DynamicImage {
        let p = &self.params;
        let t = self.time_s(index);
        // The pose stays apart from the frame's bead state: handed to the ray cast, it would
        // keep the optimiser from holding the path in registers.
        let pose = self.shaken(self.camera_pose(t), index);
        let frame = self.frame_at(t);
        // Planted fumes: a dense cloud around C0's substrate point while it passes them.
        let (c0_point, c0_xi) = self.c0_on_substrate(&pose, &frame.path);
        let fumes = (frame.in_pass && p.fumes_at(c0_xi)).then_some(c0_point);
        let (w, h) = (self.frame_size.0 as usize, self.frame_size.1 as usize);
        let mut rng = Rng::new(hash2(p.seed ^ SALT_NOISE, index as u64));
        let o = pose.translation.vector;
        let (substrate, up) = (Point3::new(0.0, 0.0, p.substrate_z_mm), Vector3::z());
        let mut out = vec![0u8; w * h];
        for (y, row) in out.chunks_mut(w).enumerate() {
            for (x, px) in row.iter_mut().enumerate() {
                let hit = self.camera.onto_plane(&pose, PointPx::new(x as f64, y as f64), &substrate, &up);
                let (sx, sy) = hit.map_or((o.x, o.y), |h| (h.x, h.y));
                let mut v = self.shade(sx, sy, &frame);
                if let Some(c) = fumes {
                    let r = ((sx - c.x).powi(2) + (sy - c.y).powi(2)).sqrt() / FUMES_RADIUS_MM;
                    let a = FUMES_OPACITY / (1.0 + ((r - 1.0) / 0.1).exp());
                    v = v * (1.0 - a) + a * super::PLUME_LEVEL * frame.lit;
                }
                if p.noise {
                    if frame.in_pass {
                        v += self.shading.glare(shading::STEADY_GLARE, sx - frame.tcp[0], sy - frame.tcp[1]);
                    }
                    v = shading::sensor_noise(v, &mut rng);
                }
                *px = shading::gray8(v);
            }
        }
        DynamicImage::ImageLuma8(GrayImage::from_raw(w as u32, h as u32, out).unwrap_or_default())
    }

    /// `pose` moved by frame `index`'s shake (`camera_shake_px`), in the substrate plane.
    fn shaken(&self, pose: Isometry3<f64>, index: usize) -> Isometry3<f64> {
        let shake = self.params.camera_shake_px;
        if shake <= 0.0 || !shake.is_finite() {
            return pose;
        }
        let mut rng = Rng::new(hash2(self.params.seed ^ SALT_SHAKE, index as u64));
        let sigma_mm = shake * self.camera.mm_per_px();
        let offset = Vector3::new(sigma_mm * rng.gaussian(), sigma_mm * rng.gaussian(), 0.0);
        Isometry3::from_parts((pose.translation.vector + offset).into(), pose.rotation)
    }

    /// The deposition at `t`: the pass and how far its bead reaches, the earlier passes, the
    /// light.
    fn frame_at(&self, t: f64) -> DepositionFrame {
        let p = &self.params;
        let (pass, local, in_pass) = p.phase(t);
        let path = p.pass_path(pass);
        // Between passes every bead so far is laid; the arc light is gone.
        let xi_tcp = if in_pass { p.travel_speed_mm_s * local } else { p.length_mm };
        let earlier: Vec<(PathShape, f64)> = (0..pass)
            .map(|j| {
                let glow = if j + 1 == pass { shading::WARM_GLOW_VISIBLE } else { shading::COOL_GLOW_VISIBLE };
                (p.pass_path(j), glow)
            })
            .chain((!in_pass).then_some((path, shading::COOL_GLOW_VISIBLE)))
            .collect();
        let (tcp, _) = p.tcp_at(t);
        DepositionFrame { in_pass, path, xi_tcp, lit: shading::light_level(in_pass), earlier, tcp }
    }

    /// The level of the substrate point `(sx, sy)`, base mm, before glare and sensor noise,
    /// working units: the textured substrate, the earlier passes, the current bead.
    #[inline]
    fn shade(&self, sx: f64, sy: f64, frame: &DepositionFrame) -> f64 {
        let p = &self.params;
        let sh = &self.shading;
        let mut v = sh.substrate(sx, sy);
        for (earlier_path, glow) in &frame.earlier {
            let PathCoords { along_mm: xi, left_mm: q } = earlier_path.coords(sx, sy);
            if (0.0..=p.length_mm).contains(&xi) {
                v += glow * sh.coverage(p.width_at_mm(xi) / 2.0, q - self.wander_mm(xi));
            }
        }
        let PathCoords { along_mm: xi, left_mm: q } = frame.path.coords(sx, sy);
        if frame.in_pass && xi >= 0.0 && xi <= frame.xi_tcp {
            let half = p.width_at_mm(xi) / 2.0;
            let off = q - self.wander_mm(xi);
            let e = sh.coverage(half, off);
            if e > 0.0 {
                let glow = sh.hot_glow(frame.xi_tcp - xi, 1.0);
                let bead = shading::bead_level(shading::SUBSTRATE_LEVEL, glow, off / half);
                v = shading::cover(v, bead, e);
            }
        }
        v * frame.lit
    }

    /// The config that fits the recording.
    pub fn config_toml(&self) -> String {
        let [x, y, rw, rh] = self.roi;
        let he = self.hand_eye.translation.vector;
        let rpy = self.hand_eye.rotation.euler_angles();
        format!(
            "# Written by `beadscope synth --path` for a {robot} deposition; keys not given take\n\
             # their defaults (`beadscope config` prints them all).\n\n\
             [camera]\nfocal_length_mm = {f:?}\npixel_size_um = {px:?}\ndistance_mm = {d:?}\n\n\
             [roi]\nx = {x}\ny = {y}\nwidth = {rw}\nheight = {rh}\n\n\
             [measure]\nc0_px = [{u:?}, {v:?}]\n\
             travel_direction_deg = 90.0   # nominal; with --joints each frame's comes from the robot\n\
             polarity = \"bright\"\n\n\
             [robot]\npreset = \"{robot}\"\n\n\
             [joints]\nunit = \"deg\"\nclock_offset_s = {lead:?}   # the log starts {lead} s before the first frame\n\n\
             [hand_eye]                    # tool0 → camera\ntranslation_mm = [{hx:?}, {hy:?}, {hz:?}]\nrpy_deg = [{rr:?}, {rp:?}, {ry:?}]\n\n\
             [tcp]                         # tool0 → torch tip\ntranslation_mm = [0.0, 0.0, {tl:?}]\nrpy_deg = [0.0, 0.0, 0.0]\n",
            robot = self.params.robot,
            f = self.camera_params.focal_length_mm,
            px = self.camera_params.pixel_size_um,
            d = self.camera_params.distance_mm,
            u = self.c0.x,
            v = self.c0.y,
            lead = self.lead_s,
            hx = he.x,
            hy = he.y,
            hz = he.z,
            tl = self.params.torch_length_mm,
            rr = rpy.0.to_degrees(),
            rp = rpy.1.to_degrees(),
            ry = rpy.2.to_degrees(),
        ) + &if self.params.camera_tilt_deg != 0.0 {
            format!(
                "\n[substrate]                   # the camera is tilted: pixels land on this plane\npoint_mm = [0.0, 0.0, {:?}]\nnormal = [0.0, 0.0, 1.0]\n",
                self.params.substrate_z_mm
            )
        } else {
            String::new()
        } + match self.params.path {
            // The bead's edges curve across the ROI (19° over its height on a 60 mm radius), so
            // they are straight within a pixel over a shorter length than the ROI's.
            PathShape::Circle { .. } => "\n[hough]\nvote_fraction = 0.1   # curved bead: shorter straight edges\n",
            PathShape::Line { .. } => "",
        }
    }
}

impl SynthRecording for DepositionScene {
    type Truth = DepositionTruth;

    fn frame_count(&self) -> usize {
        self.frames()
    }

    fn frame_time_s(&self, index: usize) -> f64 {
        self.time_s(index)
    }

    fn render_frame(&self, index: usize) -> DynamicImage {
        self.render(index)
    }

    fn frame_truth(&self, index: usize) -> DepositionTruth {
        self.truth(index)
    }

    fn config(&self) -> String {
        self.config_toml()
    }
}

/// What [`write_deposition`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct DepositionOutput {
    /// Frames (with `timestamps.csv`).
    pub frames_dir: PathBuf,
    /// Config.
    pub config_path: PathBuf,
    /// Plain joint log, degrees, times from the log's start.
    pub joints_path: PathBuf,
    /// Planned path, `x_mm,y_mm,z_mm`.
    pub path_path: PathBuf,
    /// Truth.
    pub truth_path: PathBuf,
    /// The truth rows.
    pub truth: Vec<DepositionTruth>,
}

/// Renders `scene` into `out_dir`: `frames/`, `joints.csv`, `path.csv`, `config.toml`, `truth.csv`.
///
/// # Errors
/// [`SinkError`] if a file cannot be written.
pub fn write_deposition(scene: &DepositionScene, out_dir: &Path) -> Result<DepositionOutput, SinkError> {
    let RecordingFiles { frames_dir, config_path, truth_path, truth } = writer::write_frames_and_truth(scene, out_dir)?;
    let joints_path = out_dir.join("joints.csv");
    writer::write_text(&joints_path, &joint_log_csv(scene))?;
    let path_path = out_dir.join("path.csv");
    writer::write_text(&path_path, &path_csv(&scene.params))?;
    Ok(DepositionOutput { frames_dir, config_path, joints_path, path_path, truth_path, truth })
}

/// The joint log in the plain layout: degrees, time from the log's first sample.
fn joint_log_csv(scene: &DepositionScene) -> String {
    let mut text = String::from("time_s,j1,j2,j3,j4,j5,j6\n");
    for (t, q) in &scene.log {
        text.push_str(&format!("{:.4}", t + scene.lead_s));
        for v in q {
            text.push_str(&format!(",{:.6}", v.to_degrees()));
        }
        text.push('\n');
    }
    text
}

/// The planned path, every pass in turn (a layer's return moves join them), points at most
/// [`PATH_CSV_STEP_MM`] apart.
fn path_csv(params: &DepositionParams) -> String {
    let mut text = String::from("x_mm,y_mm,z_mm\n");
    let steps = (params.length_mm / PATH_CSV_STEP_MM).ceil() as usize;
    for pass in 0..params.passes.max(1) {
        let path = params.pass_path(pass);
        for k in 0..=steps {
            let [x, y] = path.point(k as f64 * params.length_mm / steps as f64);
            text.push_str(&format!("{x:.4},{y:.4},{:.4}\n", params.substrate_z_mm));
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::RobotError;

    #[test]
    fn the_arm_follows_both_paths() {
        for params in [DepositionParams::line(), DepositionParams::circle()] {
            let scene = DepositionScene::new(params).unwrap();
            let chain = preset(&scene.params.robot).unwrap();
            for (t, q) in scene.log.iter().step_by(200) {
                let tcp = chain.pose(q).unwrap() * scene.tcp;
                let [x, y] = scene.params.path.point(scene.params.travel_speed_mm_s * t);
                let err = (tcp.translation.vector - Vector3::new(x, y, scene.params.substrate_z_mm)).norm();
                assert!(err < 1e-4, "t {t}: {err} mm");
                assert!((tcp.rotation * Vector3::z()).z < -0.999_999, "torch orthogonal");
            }
            let [x, y, w, h] = scene.roi;
            assert!(
                scene.c0.x > x as f64
                    && scene.c0.x < (x + w) as f64
                    && scene.c0.y > y as f64
                    && scene.c0.y < (y + h) as f64
            );
        }
    }

    #[test]
    fn what_cannot_be_laid_out_says_why() {
        let unknown = DepositionParams { robot: "kr5_sixx".into(), ..DepositionParams::line() };
        assert!(matches!(DepositionScene::new(unknown), Err(SynthError::Robot(_))));
        let circle_layer = DepositionParams { passes: 2, ..DepositionParams::circle() };
        assert!(matches!(DepositionScene::new(circle_layer), Err(SynthError::LayerNeedsLine { passes: 2 })));
        let far = DepositionParams {
            path: PathShape::Line { start_mm: [9000.0, 0.0], heading_deg: 0.0 },
            ..DepositionParams::line()
        };
        assert!(matches!(DepositionScene::new(far), Err(SynthError::Robot(RobotError::Unreachable { target: 0, .. }))));
    }
}
