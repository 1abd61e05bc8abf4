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
//! onto the substrate, with the same edge blur, glow and sensor noise as the image-space
//! generator ([`super::SynthScene`]).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use image::{DynamicImage, GrayImage};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::base::grid::PointPx;
use crate::base::rng::{hash2, Rng};
use crate::base::special::blurred_step;
use crate::io::SinkError;
use crate::kinematics::robot::ik::{facing_down, follow, solve, IkParams, SEED_FLANGE_DOWN_DEG};
use crate::kinematics::robot::presets::preset;
use crate::kinematics::robot::SerialChain;
use crate::vision::camera::{CameraParams, PinholeCamera};

/// The planned path of the TCP on the substrate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PathShape {
    /// From `start` along `heading_deg` (from base +x towards +y).
    Line {
        /// Start, base x y, mm.
        start_mm: [f64; 2],
        /// Heading, degrees.
        heading_deg: f64,
    },
    /// Around `centre`, counter-clockwise seen from above, from `start_angle_deg`.
    Circle {
        /// Centre, base x y, mm.
        centre_mm: [f64; 2],
        /// Radius, mm.
        radius_mm: f64,
        /// Polar angle of the start point, degrees.
        start_angle_deg: f64,
    },
}

impl PathShape {
    /// The point at arc length `xi` mm from the start.
    pub fn point(&self, xi: f64) -> [f64; 2] {
        match *self {
            PathShape::Line { start_mm, heading_deg } => {
                let (s, c) = heading_deg.to_radians().sin_cos();
                [start_mm[0] + xi * c, start_mm[1] + xi * s]
            }
            PathShape::Circle { centre_mm, radius_mm, start_angle_deg } => {
                let a = start_angle_deg.to_radians() + xi / radius_mm;
                [centre_mm[0] + radius_mm * a.cos(), centre_mm[1] + radius_mm * a.sin()]
            }
        }
    }

    /// The heading at arc length `xi`, rad.
    pub fn heading_rad(&self, xi: f64) -> f64 {
        match *self {
            PathShape::Line { heading_deg, .. } => heading_deg.to_radians(),
            PathShape::Circle { radius_mm, start_angle_deg, .. } => {
                start_angle_deg.to_radians() + xi / radius_mm + PI / 2.0
            }
        }
    }

    /// Path coordinates of a substrate point: arc length `ξ` of its foot on the path and the
    /// signed distance `q` from the path, left positive.
    pub fn coords(&self, x: f64, y: f64) -> (f64, f64) {
        match *self {
            PathShape::Line { start_mm, heading_deg } => {
                let (s, c) = heading_deg.to_radians().sin_cos();
                let (dx, dy) = (x - start_mm[0], y - start_mm[1]);
                (dx * c + dy * s, -dx * s + dy * c)
            }
            PathShape::Circle { centre_mm, radius_mm, start_angle_deg } => {
                let (dx, dy) = (x - centre_mm[0], y - centre_mm[1]);
                // Angles from a quarter turn before the start, so points just behind it stay near 0.
                let a = (dy.atan2(dx) - start_angle_deg.to_radians() + PI / 2.0).rem_euclid(2.0 * PI) - PI / 2.0;
                (a * radius_mm, radius_mm - dx.hypot(dy))
            }
        }
    }
}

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
}

impl DepositionParams {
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
        match self.path {
            PathShape::Line { start_mm, heading_deg } => {
                let (s, c) = heading_deg.to_radians().sin_cos();
                let off = k as f64 * self.step_over_mm;
                PathShape::Line { start_mm: [start_mm[0] - off * s, start_mm[1] + off * c], heading_deg }
            }
            circle => circle,
        }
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

impl DepositionScene {
    /// Lays out the scene: solves the joints along the path.
    ///
    /// # Errors
    /// A message if the preset is unknown or the arm cannot reach the path.
    pub fn new(params: DepositionParams) -> Result<DepositionScene, String> {
        let chain = preset(&params.robot).map_err(|e| e.to_string())?;
        let tilt = params.camera_tilt_deg.to_radians();
        // Along the optical axis to the substrate.
        let distance_mm = params.camera_height_mm / tilt.cos();
        let camera_params = CameraParams { distance_mm, ..CameraParams::XIRIS };
        let frame_size = (1280, 1024);
        let camera = PinholeCamera::new(&camera_params, frame_size.0, frame_size.1);
        let tcp = Isometry3::translation(0.0, 0.0, params.torch_length_mm);
        // Camera axes in tool0: x = −y₀, y = x₀, z = z₀ (image +v along tool0 +x), then tilted
        // about the camera's own x axis.
        let rot =
            UnitQuaternion::from_euler_angles(0.0, 0.0, -PI / 2.0) * UnitQuaternion::from_euler_angles(tilt, 0.0, 0.0);
        let axis = rot * Vector3::z();
        // The optical axis meets the substrate (tool0 z = torch length) `camera_back_mm` behind the TCP.
        let reach = params.camera_height_mm / axis.z;
        let hand_eye = Isometry3::from_parts(
            Translation3::new(
                -params.camera_back_mm - reach * axis.x,
                -reach * axis.y,
                params.torch_length_mm - params.camera_height_mm,
            ),
            rot,
        );
        let lead_s = 0.2;
        if params.passes > 1 && !matches!(params.path, PathShape::Line { .. }) {
            return Err("a layer of several passes needs a straight path".into());
        }
        let passes = params.passes.max(1) as f64;
        let duration = passes * params.pass_s() + (passes - 1.0) * params.gap_s;
        let n = ((duration + 2.0 * lead_s) * params.log_rate_hz).ceil() as usize + 1;
        let seed: Vec<f64> = SEED_FLANGE_DOWN_DEG.iter().map(|d| d.to_radians()).collect();
        let ik = IkParams { max_iterations: 500, ..IkParams::default() };
        let times: Vec<f64> = (0..n).map(|k| -lead_s + k as f64 / params.log_rate_hz).collect();
        let joints = follow(&chain, times.iter().map(|&t| Self::flange_target(&params, &tcp, t)), &seed, &ik)?;
        let log: Vec<(f64, Vec<f64>)> = times.into_iter().zip(joints).collect();
        let mut scene = DepositionScene {
            params,
            chain,
            camera_params,
            camera,
            frame_size,
            hand_eye,
            tcp,
            log,
            c0: PointPx::new(0.0, 0.0),
            roi: [0, 0, 0, 0],
            lead_s,
        };
        // C0: the image of the bead centre `camera_back_mm` of path behind the TCP, at a frame
        // in the middle of the first pass (the geometry repeats along a line or a circle).
        let t_mid = scene.params.pass_s() / 2.0;
        let pose = scene.camera_pose(t_mid);
        let xi = scene.params.travel_speed_mm_s * t_mid - scene.params.camera_back_mm;
        let [x, y] = scene.params.path.point(xi);
        let p = Point3::new(x, y, scene.params.substrate_z_mm);
        let c0 = scene.camera.project(&pose.inverse_transform_point(&p)).ok_or("C0 behind the camera")?;
        scene.c0 = PointPx::new((c0.x * 10.0).round() / 10.0, (c0.y * 10.0).round() / 10.0);
        let (rw, rh) = (480u32, 360u32);
        let rx = (scene.c0.x - rw as f64 / 2.0).clamp(0.0, (frame_size.0 - rw) as f64) as u32;
        let ry = (scene.c0.y - rh as f64 / 2.0).clamp(0.0, (frame_size.1 - rh) as f64) as u32;
        scene.roi = [rx, ry, rw, rh];
        Ok(scene)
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
        p.wander_mm * (2.0 * PI * xi / p.wander_period_mm.max(1.0)).sin()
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
        let substrate = Point3::new(0.0, 0.0, p.substrate_z_mm);
        let at_c0 = self.camera.onto_plane(&pose, self.c0, &substrate, &Vector3::z()).unwrap_or(substrate);
        let (x0, y0) = (at_c0.x, at_c0.y);
        let (xi, _) = path.coords(x0, y0);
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
        // The ROI must see bead on both sides of the measuring line: 8 mm behind C0 at least.
        let measurable = u8::from(in_pass && xi > 8.0 && xi < xi_tcp);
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
            width_mm: p.width_mm,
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
        let pose = self.camera_pose(t);
        let (w, h) = (self.frame_size.0 as usize, self.frame_size.1 as usize);
        let mut rng = Rng::new(hash2(p.seed ^ 0xDE90, index as u64));
        let (pass, local, in_pass) = p.phase(t);
        let path = p.pass_path(pass);
        // Between passes every bead so far is laid; the arc light is gone.
        let (xi_tcp, lit) = if in_pass { (p.travel_speed_mm_s * local, 1.0) } else { (p.length_mm, 0.12) };
        let earlier: Vec<(PathShape, f64)> = (0..pass)
            .map(|j| (p.pass_path(j), if j + 1 == pass { 55.0 } else { 25.0 }))
            .chain((!in_pass).then_some((path, 25.0)))
            .collect();
        let gsd = self.camera.mm_per_px();
        let sigma_mm = 0.7 * gsd;
        let o = pose.translation.vector;
        let (substrate, up) = (Point3::new(0.0, 0.0, p.substrate_z_mm), Vector3::z());
        let ([tx, ty], _) = p.tcp_at(t);
        let cooling_mm = 27.7;
        let half = p.width_mm / 2.0;
        let edge = |off: f64| blurred_step((half - off.abs()) / sigma_mm);
        let mut out = vec![0u8; w * h];
        for (y, row) in out.chunks_mut(w).enumerate() {
            for (x, px) in row.iter_mut().enumerate() {
                let hit = self.camera.onto_plane(&pose, PointPx::new(x as f64, y as f64), &substrate, &up);
                let (sx, sy) = hit.map_or((o.x, o.y), |h| (h.x, h.y));
                let mut v = 35.0 + 4.0 * ((sx * 0.9).sin() * (sy * 0.55).cos());
                for (earlier_path, glow) in &earlier {
                    let (xi, q) = earlier_path.coords(sx, sy);
                    if (0.0..=p.length_mm).contains(&xi) {
                        v += glow * edge(q - self.wander_mm(xi));
                    }
                }
                let (xi, q) = path.coords(sx, sy);
                if in_pass && xi >= 0.0 && xi <= xi_tcp {
                    let off = q - self.wander_mm(xi);
                    let e = edge(off);
                    if e > 0.0 {
                        let glow = 190.0 * (-(xi_tcp - xi) / cooling_mm).exp();
                        let rr = off / half;
                        let bead = 35.0 + glow * (1.0 - 0.1 * (rr * rr).min(1.0));
                        v = v * (1.0 - e) + bead * e;
                    }
                }
                v *= lit;
                if p.noise {
                    if in_pass {
                        let d2 = ((sx - tx).powi(2) + (sy - ty).powi(2)) / (2.8 * 2.8);
                        v += 300.0 / (1.0 + d2);
                    }
                    v += (1.5 + 0.24 * v.max(0.0).sqrt()) * rng.normal();
                }
                *px = v.round().clamp(0.0, 255.0) as u8;
            }
        }
        DynamicImage::ImageLuma8(GrayImage::from_raw(w as u32, h as u32, out).unwrap_or_default())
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
    use rayon::prelude::*;
    let frames_dir = out_dir.join("frames");
    std::fs::create_dir_all(&frames_dir).map_err(|source| SinkError::Io { path: frames_dir.clone(), source })?;
    let n = scene.frames();
    let name = |i: usize| format!("frame_{i:06}.png");
    (0..n).into_par_iter().try_for_each(|i| {
        let path = frames_dir.join(name(i));
        scene.render(i).save(&path).map_err(|source| SinkError::Image { path, source })
    })?;
    #[derive(Serialize)]
    struct Stamp {
        file: String,
        time_s: f64,
    }
    let stamps: Vec<Stamp> = (0..n).map(|i| Stamp { file: name(i), time_s: scene.time_s(i) }).collect();
    crate::io::sink::csv::write_all(&frames_dir.join(crate::io::source::TIMESTAMPS_FILE), &stamps)?;
    // Joint log: the plain layout, degrees, time from the log's first sample.
    let joints_path = out_dir.join("joints.csv");
    let mut text = String::from("time_s,j1,j2,j3,j4,j5,j6\n");
    for (t, q) in &scene.log {
        text.push_str(&format!("{:.4}", t + scene.lead_s));
        for v in q {
            text.push_str(&format!(",{:.6}", v.to_degrees()));
        }
        text.push('\n');
    }
    std::fs::write(&joints_path, text).map_err(|source| SinkError::Io { path: joints_path.clone(), source })?;
    let path_path = out_dir.join("path.csv");
    let mut text = String::from("x_mm,y_mm,z_mm\n");
    let steps = (scene.params.length_mm / 0.5).ceil() as usize;
    // Every pass in turn (a layer's return moves join them).
    for pass in 0..scene.params.passes.max(1) {
        let path = scene.params.pass_path(pass);
        for k in 0..=steps {
            let [x, y] = path.point(k as f64 * scene.params.length_mm / steps as f64);
            text.push_str(&format!("{x:.4},{y:.4},{:.4}\n", scene.params.substrate_z_mm));
        }
    }
    std::fs::write(&path_path, text).map_err(|source| SinkError::Io { path: path_path.clone(), source })?;
    let truth: Vec<DepositionTruth> = (0..n).map(|i| scene.truth(i)).collect();
    let truth_path = out_dir.join("truth.csv");
    crate::io::sink::csv::write_all(&truth_path, &truth)?;
    let config_path = out_dir.join("config.toml");
    std::fs::write(&config_path, scene.config_toml())
        .map_err(|source| SinkError::Io { path: config_path.clone(), source })?;
    Ok(DepositionOutput { frames_dir, config_path, joints_path, path_path, truth_path, truth })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_coordinates_invert_points() {
        for shape in [DepositionParams::line().path, DepositionParams::circle().path] {
            for xi in [0.0, 13.0, 77.0] {
                let [x, y] = shape.point(xi);
                let h = shape.heading_rad(xi);
                let (a, q) = shape.coords(x - 0.3 * h.sin(), y + 0.3 * h.cos());
                assert!((a - xi).abs() < 1e-6 && (q - 0.3).abs() < 1e-6, "{shape:?} {xi}: {a} {q}");
            }
        }
    }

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
}
