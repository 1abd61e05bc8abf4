//! The two-camera simulation of a deposition with an independent wire feeder (sections
//! 5.1.4 and 6.4, Figures 5.9, 5.12, 6.12), as the dissertation ran it in Matlab.
//!
//! The KR90 R2700 carries the torch orthogonal to the substrate along a straight or a circular
//! path (the torch's x axis along the path) at `travel_speed_mm_s`. A wire feeder in front of
//! the torch feeds the wire at `feeder_angle_deg` to the substrate, with `stick_out_mm` of
//! free wire; a low-quality wire deflects by the angle `θ_wd` about the axis perpendicular to
//! the wire in the vertical travel plane, so its tip swings across the path by
//! `stick_out·sin θ_wd`. `θ_wd` is driven by a random angular velocity (`θ̇ = ω_wire`, a new
//! value every `wire_change_s`, at most `wire_rate_max_deg_s`) and held within
//! `±wire_limit_deg`. The droplet falls under gravity: the real bead placement is the tip's
//! vertical projection on the substrate.
//!
//! - Camera 1 (top view, Table 5.1: 32 mm, 6.8 µm, 1280×1024, centre [640, 512]) on the flange
//!   sees the bead where it forms: the real placement and two bead points `±bead_half_mm`
//!   along its direction are projected through its pose (FK) and intrinsics, get zero-mean
//!   Gaussian noise of `camera1_noise_px2` variance in u and v, and are back-projected to the
//!   substrate: the measured x, y and θ.
//! - Camera 2 (side view along the deflection axis, same intrinsics) sees the wire's last
//!   `visible_wire_mm`: its two ends get `camera2_noise_px2` of noise; the image angle is the
//!   measured deflection; with the nozzle from FK it gives the predicted wire tip, the goal of
//!   the pure pursuit.
//! - Predicted: the unicycle driven by pure pursuit of that goal alone. Estimated: the EKF,
//!   whose prediction is the same pursuit from its own state, updated with camera 1.
//!
//! The planned paths are [`PathShape`]s: 100 mm along base +x from (1450, −20) mm, or half a
//! circle of radius 50 mm around (1500, 0) mm from its lowest point, counter-clockwise.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::Serialize;

use super::ekf::{Ekf, EkfParams, Measurement};
use super::pure_pursuit::{PurePursuit, PursuitParams};
use super::unicycle::Integrator;
use super::SimulationError;
use crate::base::grid::PointPx;
use crate::base::rng::{hash2, Rng};
use crate::kinematics::path::PathShape;
use crate::kinematics::robot::ik::{facing_down, follow, IkParams, SEED_FLANGE_DOWN_DEG};
use crate::kinematics::robot::presets::preset;
use crate::kinematics::robot::SerialChain;
use crate::vision::camera::{CameraParams, PinholeCamera};

/// The arm of the dissertation's simulation.
const ROBOT: &str = "kr90_r2700";
/// Substrate height in the base frame, mm.
const SUBSTRATE_Z_MM: f64 = 500.0;
/// Torch length from the flange to the TCP, mm.
const TORCH_LENGTH_MM: f64 = 400.0;
/// Camera 1 behind the torch along the travel, mm.
const CAMERA1_BACK_MM: f64 = 15.0;
/// Both cameras' lens (Table 5.1), mm.
const FOCAL_LENGTH_MM: f64 = 32.0;
/// Both cameras' pixel pitch (Table 5.1), µm.
const PIXEL_SIZE_UM: f64 = 6.8;
/// Both cameras' frame size (Table 5.1), px.
const FRAME_SIZE: (u32, u32) = (1280, 1024);
/// Both cameras' principal point (Table 5.1), px.
const PRINCIPAL_POINT_PX: [f64; 2] = [640.0, 512.0];
/// Iterations of the inverse kinematics along the path.
const IK_ITERATIONS: usize = 500;
/// Salt of the simulation's random numbers.
const SALT: u64 = 0x5151;
/// The straight path: start (base x y, mm) and length, mm.
const LINE_START_MM: [f64; 2] = [1450.0, -20.0];
/// See [`LINE_START_MM`].
const LINE_LENGTH_MM: f64 = 100.0;
/// The half circle: centre (base x y, mm), radius (mm), polar angle of its start (degrees).
const CIRCLE_CENTRE_MM: [f64; 2] = [1500.0, 0.0];
/// See [`CIRCLE_CENTRE_MM`].
const CIRCLE_RADIUS_MM: f64 = 50.0;
/// See [`CIRCLE_CENTRE_MM`].
const CIRCLE_START_DEG: f64 = -90.0;

/// The planned path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trajectory {
    /// 100 mm straight along base +x.
    Linear,
    /// A half circle of radius 50 mm, counter-clockwise.
    Circular,
}

impl Trajectory {
    /// The planned TCP path.
    pub fn path(self) -> PathShape {
        match self {
            Trajectory::Linear => PathShape::Line { start_mm: LINE_START_MM, heading_deg: 0.0 },
            Trajectory::Circular => PathShape::Circle {
                centre_mm: CIRCLE_CENTRE_MM,
                radius_mm: CIRCLE_RADIUS_MM,
                start_angle_deg: CIRCLE_START_DEG,
            },
        }
    }

    /// The path's length, mm.
    pub fn length_mm(self) -> f64 {
        match self {
            Trajectory::Linear => LINE_LENGTH_MM,
            Trajectory::Circular => std::f64::consts::PI * CIRCLE_RADIUS_MM,
        }
    }
}

/// Simulation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SimulationParams {
    /// Path.
    pub trajectory: Trajectory,
    /// Unicycle discretisation of the EKF and the prediction.
    pub integrator: Integrator,
    /// Seed of every random draw.
    pub seed: u64,
    /// TCP speed, mm/s (1.66 to 16).
    pub travel_speed_mm_s: f64,
    /// Time step (the cameras' frame interval), s.
    pub dt_s: f64,
    /// Wire to substrate angle, degrees.
    pub feeder_angle_deg: f64,
    /// Free wire from the nozzle to the tip, mm.
    pub stick_out_mm: f64,
    /// Largest deflection, degrees.
    pub wire_limit_deg: f64,
    /// Largest deflection rate, degrees/s.
    pub wire_rate_max_deg_s: f64,
    /// Interval between new deflection rates, s.
    pub wire_change_s: f64,
    /// Camera 1 noise variance in u and v, px².
    pub camera1_noise_px2: f64,
    /// Camera 2 noise variance in u and v, px².
    pub camera2_noise_px2: f64,
    /// Camera 1 above the substrate, mm.
    pub camera1_height_mm: f64,
    /// Camera 2 from the wire, mm.
    pub camera2_distance_mm: f64,
    /// Wire length camera 2 sees, from the tip, mm.
    pub visible_wire_mm: f64,
    /// Half the bead length camera 1 takes its direction from, mm.
    pub bead_half_mm: f64,
    /// Filter covariances.
    pub ekf: EkfParams,
    /// Pure pursuit gains.
    pub pursuit: PursuitParams,
    /// A manipulability below this is reported as near a singularity (m, rad).
    pub singularity_threshold: f64,
}

impl SimulationParams {
    /// The dissertation's setup for `trajectory` (Table 6.5: 11 mm/s), one frame at 55 fps a step.
    pub fn new(trajectory: Trajectory, integrator: Integrator, seed: u64) -> Self {
        SimulationParams {
            trajectory,
            integrator,
            seed,
            travel_speed_mm_s: 11.0,
            dt_s: 1.0 / 55.0,
            feeder_angle_deg: 70.0,
            stick_out_mm: 50.0,
            wire_limit_deg: 15.0,
            wire_rate_max_deg_s: 4.0,
            wire_change_s: 0.5,
            camera1_noise_px2: 5.0,
            camera2_noise_px2: 0.4,
            camera1_height_mm: 285.0,
            camera2_distance_mm: 300.0,
            visible_wire_mm: 10.0,
            bead_half_mm: 2.0,
            ekf: EkfParams { integrator, ..EkfParams::default() },
            pursuit: PursuitParams::default(),
            singularity_threshold: 0.05,
        }
    }
}

/// One step: a row of `simulation.csv` (column names are a contract).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimulationRow {
    /// Time, s.
    pub t_s: f64,
    /// Planned TCP path, mm.
    pub planned_x_mm: f64,
    /// See `planned_x_mm`.
    pub planned_y_mm: f64,
    /// Real bead placement (the wire tip's projection), mm.
    pub real_x_mm: f64,
    /// See `real_x_mm`.
    pub real_y_mm: f64,
    /// Pure pursuit of camera 2's wire tip alone, mm.
    pub pred_x_mm: f64,
    /// See `pred_x_mm`.
    pub pred_y_mm: f64,
    /// Camera 1's measured centerline, mm.
    pub meas_x_mm: f64,
    /// See `meas_x_mm`.
    pub meas_y_mm: f64,
    /// EKF estimate, mm.
    pub est_x_mm: f64,
    /// See `est_x_mm`.
    pub est_y_mm: f64,
    /// Real wire deflection, degrees.
    pub wire_angle_real_deg: f64,
    /// Camera 2's measured deflection, degrees.
    pub wire_angle_meas_deg: f64,
    /// The deflection that puts the tip over the estimated placement, degrees.
    pub wire_angle_est_deg: f64,
    /// Manipulability of the arm (m, rad).
    pub manipulability: f64,
}

/// Error statistics against the real placement, mm and mm².
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ErrorStats {
    /// Of the pure pursuit prediction.
    pub predicted: f64,
    /// Of camera 1's measurement.
    pub measured: f64,
    /// Of the EKF estimate.
    pub estimated: f64,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimulationSummary {
    /// Root mean square of the placement error (distance in the substrate plane), mm.
    pub rmse_mm: ErrorStats,
    /// Variance of the placement error, `var(e_x) + var(e_y)`, mm².
    pub variance_mm2: ErrorStats,
    /// Smallest manipulability along the path.
    pub manipulability_min: f64,
    /// Whether it fell below the threshold.
    pub near_singularity: bool,
    /// Steps simulated.
    pub steps: usize,
}

/// The arm at one step.
struct StepFrame {
    /// Flange pose, base frame.
    flange: Isometry3<f64>,
    /// The travel frame's rotation (x forward along the tool, z up).
    rot: UnitQuaternion<f64>,
    /// The TCP, base frame, mm.
    tcp: Point3<f64>,
}

/// Camera 1's measurement of the bead: the centerline point and its direction.
struct BeadMeasurement {
    /// Centerline point on the substrate, base mm.
    point: Point3<f64>,
    /// Bead direction, rad.
    theta_rad: f64,
}

/// The pure pursuit's goal: where the tip will land, and how far it leads the tip now, mm.
#[derive(Clone, Copy)]
struct Goal {
    /// Goal point, base x y, mm.
    point: Vector2<f64>,
    /// Distance from the tip (as camera 2 sees it now) to the goal, mm.
    behind_mm: f64,
}

/// The wire's deflection `θ_wd`, driven by a random rate held for `wire_change_s`.
struct WireDeflection {
    /// Deflection, rad.
    theta_rad: f64,
    /// Its rate, rad/s.
    omega_rad_s: f64,
    /// Largest deflection, rad.
    limit_rad: f64,
    /// Steps between new rates.
    change_every: usize,
}

impl WireDeflection {
    fn new(p: &SimulationParams) -> Self {
        WireDeflection {
            theta_rad: 0.0,
            omega_rad_s: 0.0,
            limit_rad: p.wire_limit_deg.to_radians(),
            change_every: (p.wire_change_s / p.dt_s).round().max(1.0) as usize,
        }
    }

    /// To step `k`: a new random rate now and then (one draw from `rng`), the deflection
    /// moved by it and reflected at the limits.
    fn advance(&mut self, k: usize, p: &SimulationParams, rng: &mut Rng) {
        if k.is_multiple_of(self.change_every) {
            self.omega_rad_s = (rng.uniform() * 2.0 - 1.0) * p.wire_rate_max_deg_s.to_radians();
        }
        if k > 0 {
            self.theta_rad += self.omega_rad_s * p.dt_s;
            if self.theta_rad.abs() > self.limit_rad {
                self.theta_rad = self.theta_rad.signum() * (2.0 * self.limit_rad - self.theta_rad.abs());
                self.omega_rad_s = -self.omega_rad_s;
            }
        }
    }
}

/// The fixed set-up: the arm along the path, the cameras, the wire's geometry.
struct Rig<'a> {
    p: &'a SimulationParams,
    chain: SerialChain,
    /// tool0 → TCP.
    tcp: Isometry3<f64>,
    /// Both cameras' intrinsics.
    camera: PinholeCamera,
    /// tool0 → camera 1.
    cam1: Isometry3<f64>,
    /// The wire from the nozzle to the undeflected tip, unit, travel frame (x forward, y left,
    /// z up): backwards and down.
    d0: Vector3<f64>,
    /// The deflection axis, ⊥ `d0` in the x–z plane; camera 2 looks along −a.
    a: Vector3<f64>,
    /// The last step.
    steps: usize,
    /// Step times, s.
    times: Vec<f64>,
    /// Joints at each step, rad.
    joints: Vec<Vec<f64>>,
    /// Camera noise, standard deviation in u and v, px.
    sigma1: f64,
    /// See `sigma1`.
    sigma2: f64,
    /// The pursuit's lookahead in steps.
    ahead: usize,
}

impl<'a> Rig<'a> {
    /// Sets up the arm, the cameras and the wire, and solves the joints along the path.
    fn new(p: &'a SimulationParams) -> Result<Self, SimulationError> {
        let chain = preset(ROBOT)?;
        let tcp = Isometry3::translation(0.0, 0.0, TORCH_LENGTH_MM);
        let intrinsics = CameraParams {
            focal_length_mm: FOCAL_LENGTH_MM,
            pixel_size_um: PIXEL_SIZE_UM,
            distance_mm: p.camera1_height_mm,
            principal_point_px: Some(PRINCIPAL_POINT_PX),
        };
        let camera = PinholeCamera::new(&intrinsics, FRAME_SIZE.0, FRAME_SIZE.1);
        // Camera 1: behind the torch, looking down, image +v along travel.
        let cam1 = Isometry3::from_parts(
            Translation3::new(-CAMERA1_BACK_MM, 0.0, TORCH_LENGTH_MM - p.camera1_height_mm),
            UnitQuaternion::from_euler_angles(0.0, 0.0, -std::f64::consts::FRAC_PI_2),
        );
        // The wire in the torch's travel frame: from the nozzle to the tip `d0`, deflecting
        // about `a`; the tip swings along y.
        let (fs, fc) = p.feeder_angle_deg.to_radians().sin_cos();
        let d0 = Vector3::new(-fc, 0.0, -fs);
        let a = Vector3::new(fs, 0.0, -fc);

        let steps = (p.trajectory.length_mm() / p.travel_speed_mm_s / p.dt_s).floor() as usize;
        let times: Vec<f64> = (0..=steps).map(|k| k as f64 * p.dt_s).collect();
        let path = p.trajectory.path();
        let targets = times.iter().map(|&t| {
            let xi = p.travel_speed_mm_s * t;
            let [x, y] = path.point(xi);
            facing_down(Point3::new(x, y, SUBSTRATE_Z_MM), path.heading_rad(xi)) * tcp.inverse()
        });
        let seed: Vec<f64> = SEED_FLANGE_DOWN_DEG.iter().map(|d| d.to_radians()).collect();
        let joints =
            follow(&chain, targets, &seed, &IkParams { max_iterations: IK_ITERATIONS, ..IkParams::default() })?;
        Ok(Rig {
            p,
            chain,
            tcp,
            camera,
            cam1,
            d0,
            a,
            steps,
            times,
            joints,
            sigma1: p.camera1_noise_px2.max(0.0).sqrt(),
            sigma2: p.camera2_noise_px2.max(0.0).sqrt(),
            ahead: (p.pursuit.lookahead_mm / p.travel_speed_mm_s / p.dt_s).round() as usize,
        })
    }

    /// The wire's direction from the nozzle at deflection `theta`, travel frame.
    fn wire_dir(&self, theta: f64) -> Vector3<f64> {
        self.d0 * theta.cos() + Vector3::y() * theta.sin()
    }

    /// The arm's geometry at step `k`, from its pose.
    fn frame_at(&self, k: usize) -> Result<StepFrame, SimulationError> {
        let flange = self.chain.pose(&self.joints[k])?;
        let tool = flange * self.tcp;
        // Travel frame: tool x forward, base z up.
        let fwd = tool.rotation * Vector3::x();
        let yaw = fwd.y.atan2(fwd.x);
        Ok(StepFrame {
            flange,
            rot: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            tcp: Point3::from(tool.translation.vector),
        })
    }

    /// The wire tip at deflection `theta` with the torch at `tcp` turned by `rot`, base mm.
    fn wire_tip(&self, rot: &UnitQuaternion<f64>, tcp: &Point3<f64>, theta: f64) -> Point3<f64> {
        let nozzle = tcp - rot * (self.d0 * self.p.stick_out_mm);
        nozzle + rot * (self.wire_dir(theta) * self.p.stick_out_mm)
    }

    /// The tip's vertical projection on the substrate: where the droplet lands.
    fn tip_projection(&self, rot: &UnitQuaternion<f64>, tcp: &Point3<f64>, theta: f64) -> Point3<f64> {
        let tip = self.wire_tip(rot, tcp, theta);
        Point3::new(tip.x, tip.y, SUBSTRATE_Z_MM)
    }

    /// A substrate point as camera 1 at `pose` sees it: projected, noisy (two draws from
    /// `rng`), back-projected onto the substrate.
    fn camera1_sees(&self, pose: &Isometry3<f64>, pt: &Point3<f64>, rng: &mut Rng) -> Option<Point3<f64>> {
        let px = self.camera.project(&pose.inverse_transform_point(pt))?;
        let noisy = PointPx::new(px.x + self.sigma1 * rng.gaussian(), px.y + self.sigma1 * rng.gaussian());
        self.camera.onto_plane(pose, noisy, &Point3::new(0.0, 0.0, SUBSTRATE_Z_MM), &Vector3::z())
    }

    /// Camera 1 at step `k`: the bead's centre at `real` and its direction from two points
    /// `±bead_half_mm` along `dir`.
    fn measure_bead(
        &self,
        k: usize,
        frame: &StepFrame,
        real: &Point3<f64>,
        dir: &Vector3<f64>,
        rng: &mut Rng,
    ) -> Result<BeadMeasurement, SimulationError> {
        let blind = || SimulationError::Camera1Blind { step: k, t_s: self.times[k] };
        let pose1 = frame.flange * self.cam1;
        let point = self.camera1_sees(&pose1, real, rng).ok_or_else(blind)?;
        let (ma, mb) = (
            self.camera1_sees(&pose1, &(real - dir * self.p.bead_half_mm), rng).ok_or_else(blind)?,
            self.camera1_sees(&pose1, &(real + dir * self.p.bead_half_mm), rng).ok_or_else(blind)?,
        );
        Ok(BeadMeasurement { point, theta_rad: (mb.y - ma.y).atan2(mb.x - ma.x) })
    }

    /// Camera 2 at step `k`: the deflection it measures from the wire's visible end at the
    /// real deflection `theta_wd`, rad.
    fn measure_wire(&self, k: usize, frame: &StepFrame, theta_wd: f64, rng: &mut Rng) -> Result<f64, SimulationError> {
        let rot = frame.rot;
        let tip = self.wire_tip(&rot, &frame.tcp, theta_wd);
        let upper = tip - rot * (self.wire_dir(theta_wd) * self.p.visible_wire_mm);
        let mid = Point3::from((tip.coords + upper.coords) / 2.0);
        // Camera 2 axes in the travel frame: x = y_travel, y = d0, z = −a (x × y = z).
        let cam2_rot = rot * UnitQuaternion::from_basis_unchecked(&[Vector3::y(), self.d0, -self.a]);
        let pose2 = Isometry3::from_parts(
            Translation3::from(mid.coords + rot * (self.a * self.p.camera2_distance_mm)),
            cam2_rot,
        );
        let see2 = |pt: &Point3<f64>, rng: &mut Rng| {
            self.camera
                .project(&pose2.inverse_transform_point(pt))
                .map(|q| (q.x + self.sigma2 * rng.gaussian(), q.y + self.sigma2 * rng.gaussian()))
        };
        let (Some(t2), Some(u2)) = (see2(&tip, rng), see2(&upper, rng)) else {
            return Err(SimulationError::Camera2Blind { step: k, t_s: self.times[k] });
        };
        // Image x is across the travel plane, image y along d0: the angle from y is θ_wd.
        Ok((t2.0 - u2.0).atan2(t2.1 - u2.1))
    }

    /// The pursuit's goal at step `k`: where the tip will land `lookahead_mm` further along the
    /// robot's path with the deflection `wire_meas` camera 2 sees now (the robot's program is
    /// known ahead), straight on past the path's end.
    fn pursuit_goal(&self, k: usize, frame: &StepFrame, wire_meas: f64) -> Result<Goal, SimulationError> {
        let p = self.p;
        let (steps, ahead) = (self.steps, self.ahead);
        let goal3 = if k + ahead <= steps {
            let at = self.frame_at(k + ahead)?;
            self.tip_projection(&at.rot, &at.tcp, wire_meas)
        } else {
            let end = self.frame_at(steps)?;
            let beyond = p.travel_speed_mm_s * p.dt_s * (k + ahead - steps) as f64;
            self.tip_projection(&end.rot, &end.tcp, wire_meas) + end.rot * (Vector3::x() * beyond)
        };
        // How far the goal leads the tip as camera 2 sees it now: the distance to keep.
        let behind_mm = (goal3 - self.tip_projection(&frame.rot, &frame.tcp, wire_meas)).norm();
        Ok(Goal { point: Vector2::new(goal3.x, goal3.y), behind_mm })
    }

    /// The deflection that would put the tip over `est`: its offset across the travel frame,
    /// over the stick-out, degrees.
    fn wire_angle_towards_deg(&self, frame: &StepFrame, est: &Vector3<f64>) -> f64 {
        let nominal = self.tip_projection(&frame.rot, &frame.tcp, 0.0);
        let lateral = (frame.rot.inverse() * (Vector3::new(est.x, est.y, SUBSTRATE_Z_MM) - nominal.coords)).y;
        (lateral / self.p.stick_out_mm).clamp(-1.0, 1.0).asin().to_degrees()
    }
}

/// The prediction (pure pursuit alone) and the EKF, both pursuing the goal.
struct Trackers {
    ekf: Option<Ekf>,
    pred: Vector3<f64>,
    pp_pred: PurePursuit,
    pp_est: PurePursuit,
    last_goal: Option<Goal>,
}

impl Trackers {
    fn new(p: &SimulationParams) -> Self {
        Trackers {
            ekf: None,
            pred: Vector3::zeros(),
            // Both pursuits start at the TCP's speed (the robot's motion is known).
            pp_pred: PurePursuit::moving_at(&p.pursuit, p.travel_speed_mm_s),
            pp_est: PurePursuit::moving_at(&p.pursuit, p.travel_speed_mm_s),
            last_goal: None,
        }
    }

    /// One step with camera 1's measurement `z = (x, y, θ)` and this step's goal: both start at
    /// the first measurement, then move towards the previous step's goal; the EKF is updated
    /// with `z`. Returns the estimate.
    fn step(&mut self, z: Vector3<f64>, goal: Goal, p: &SimulationParams) -> Vector3<f64> {
        // The input of step k drives the state at t_{k−1} after the goal of t_{k−1}.
        let prev = self.last_goal.replace(goal).unwrap_or(goal);
        match self.ekf.as_mut() {
            None => {
                self.pred = z;
                self.ekf.insert(Ekf::new(z, &p.ekf)).x
            }
            Some(f) => {
                let u_pred = self.pp_pred.control_behind(&self.pred, &prev.point, prev.behind_mm, p.dt_s);
                self.pred = super::unicycle::step(&self.pred, &u_pred, p.dt_s, p.integrator);
                let u = self.pp_est.control_behind(&f.x, &prev.point, prev.behind_mm, p.dt_s);
                f.predict(&u, p.dt_s);
                f.update(&Measurement {
                    x_mm: Some(z.x),
                    y_mm: Some(z.y),
                    theta_rad: Some(z.z),
                    xy_variance_mm2: None,
                });
                f.x
            }
        }
    }
}

/// Runs the simulation.
///
/// # Errors
/// [`SimulationError::Robot`] if the arm cannot follow the path, a camera's blindness at the
/// step it happens.
pub fn simulate(p: &SimulationParams) -> Result<(Vec<SimulationRow>, SimulationSummary), SimulationError> {
    let rig = Rig::new(p)?;
    let path = p.trajectory.path();
    let mut rng = Rng::new(hash2(p.seed, SALT));
    let mut wire = WireDeflection::new(p);
    let mut trackers = Trackers::new(p);
    let mut rows = Vec::with_capacity(rig.steps + 1);
    let mut real_prev: Option<Point3<f64>> = None;
    let mut w_min = f64::INFINITY;
    for (k, &t) in rig.times.iter().enumerate() {
        // 1. The wire and the arm; the real placement.
        wire.advance(k, p, &mut rng);
        let theta_wd = wire.theta_rad;
        let frame = rig.frame_at(k)?;
        let manip = rig.chain.manipulability(&rig.joints[k])?;
        w_min = w_min.min(manip);
        let real = rig.tip_projection(&frame.rot, &frame.tcp, theta_wd);
        // The bead's direction at the real placement: its motion since the last step.
        let dir = match real_prev {
            Some(prev) if (real - prev).norm() > 1e-9 => (real - prev).normalize(),
            _ => frame.rot * Vector3::x(),
        };
        real_prev = Some(real);
        // 2. The cameras.
        let meas = rig.measure_bead(k, &frame, &real, &dir, &mut rng)?;
        let wire_meas = rig.measure_wire(k, &frame, theta_wd, &mut rng)?;
        // 3. Prediction and estimate.
        let goal = rig.pursuit_goal(k, &frame, wire_meas)?;
        let est = trackers.step(Vector3::new(meas.point.x, meas.point.y, meas.theta_rad), goal, p);
        let [planned_x_mm, planned_y_mm] = path.point(p.travel_speed_mm_s * t);
        rows.push(SimulationRow {
            t_s: t,
            planned_x_mm,
            planned_y_mm,
            real_x_mm: real.x,
            real_y_mm: real.y,
            pred_x_mm: trackers.pred.x,
            pred_y_mm: trackers.pred.y,
            meas_x_mm: meas.point.x,
            meas_y_mm: meas.point.y,
            est_x_mm: est.x,
            est_y_mm: est.y,
            wire_angle_real_deg: theta_wd.to_degrees(),
            wire_angle_meas_deg: wire_meas.to_degrees(),
            wire_angle_est_deg: rig.wire_angle_towards_deg(&frame, &est),
            manipulability: manip,
        });
    }
    let summary = summarise(&rows, w_min, p.singularity_threshold);
    Ok((rows, summary))
}

/// The error statistics of each track against the real placement, and the arm's smallest
/// manipulability `w_min` against `singularity_threshold`.
fn summarise(rows: &[SimulationRow], w_min: f64, singularity_threshold: f64) -> SimulationSummary {
    let predicted = error_moments(rows, |r| (r.pred_x_mm, r.pred_y_mm));
    let measured = error_moments(rows, |r| (r.meas_x_mm, r.meas_y_mm));
    let estimated = error_moments(rows, |r| (r.est_x_mm, r.est_y_mm));
    SimulationSummary {
        rmse_mm: ErrorStats { predicted: predicted.rmse_mm, measured: measured.rmse_mm, estimated: estimated.rmse_mm },
        variance_mm2: ErrorStats {
            predicted: predicted.variance_mm2,
            measured: measured.variance_mm2,
            estimated: estimated.variance_mm2,
        },
        manipulability_min: w_min,
        near_singularity: w_min < singularity_threshold,
        steps: rows.len(),
    }
}

/// RMSE and variance of one track's placement error.
struct ErrorMoments {
    /// Root mean square of the distance, mm.
    rmse_mm: f64,
    /// `var(e_x) + var(e_y)` (sample variance), mm².
    variance_mm2: f64,
}

/// The moments of the error of the track `track` picks from each row against the real
/// placement.
fn error_moments(rows: &[SimulationRow], track: impl Fn(&SimulationRow) -> (f64, f64)) -> ErrorMoments {
    let errs: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| {
            let (x, y) = track(r);
            (x - r.real_x_mm, y - r.real_y_mm)
        })
        .collect();
    let n = errs.len() as f64;
    let rmse_mm = (errs.iter().map(|(a, b)| a * a + b * b).sum::<f64>() / n).sqrt();
    let (mx, my) = (errs.iter().map(|e| e.0).sum::<f64>() / n, errs.iter().map(|e| e.1).sum::<f64>() / n);
    let variance_mm2 = errs.iter().map(|(a, b)| (a - mx).powi(2) + (b - my).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    ErrorMoments { rmse_mm, variance_mm2 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimation's acceptance: for seeds 1 to 20, both paths and both integrators, the estimate
    /// beats the measurement and the prediction, by at least 40 % against the measurement, and
    /// Euler and RK2 agree within 2 %.
    #[test]
    fn the_estimate_beats_measurement_and_prediction_on_twenty_seeds() {
        let mut worst_ratio: f64 = 0.0;
        let mut worst_gap: f64 = 0.0;
        for traj in [Trajectory::Linear, Trajectory::Circular] {
            for seed in 1..=20 {
                let mut rmse = [0.0; 2];
                for (i, integ) in [Integrator::Euler, Integrator::Rk2].into_iter().enumerate() {
                    let (_, s) = simulate(&SimulationParams::new(traj, integ, seed)).unwrap();
                    let r = s.rmse_mm;
                    assert!(
                        r.estimated < r.measured && r.estimated < r.predicted,
                        "{traj:?} {integ:?} seed {seed}: {r:?}"
                    );
                    assert!(r.estimated <= 0.6 * r.measured, "{traj:?} {integ:?} seed {seed}: {r:?}");
                    worst_ratio = worst_ratio.max(r.estimated / r.measured);
                    rmse[i] = r.estimated;
                }
                let gap = (rmse[0] - rmse[1]).abs() / rmse[1];
                assert!(gap <= 0.02, "{traj:?} seed {seed}: Euler {} vs RK2 {}", rmse[0], rmse[1]);
                worst_gap = worst_gap.max(gap);
            }
        }
        eprintln!("worst estimated/measured RMSE {worst_ratio:.3}, worst Euler–RK2 gap {:.2} %", 100.0 * worst_gap);
    }

    #[test]
    fn a_path_under_the_singularity_threshold_is_reported() {
        // The KR90's manipulability on these paths is about 1.5 (m, rad): a threshold above it
        // flags the path, the default (0.05) does not.
        let mut p = SimulationParams::new(Trajectory::Linear, Integrator::Rk2, 1);
        let (rows, s) = simulate(&p).unwrap();
        assert!(!s.near_singularity);
        let w_min = rows.iter().map(|r| r.manipulability).fold(f64::INFINITY, f64::min);
        assert_eq!(s.manipulability_min, w_min);
        p.singularity_threshold = w_min + 0.01;
        assert!(simulate(&p).unwrap().1.near_singularity);
    }

    #[test]
    fn one_run_of_each_path() {
        for traj in [Trajectory::Linear, Trajectory::Circular] {
            let (rows, s) = simulate(&SimulationParams::new(traj, Integrator::Rk2, 1)).unwrap();
            eprintln!("{traj:?}: {s:?}");
            assert!(rows.len() > 400);
            assert!(s.rmse_mm.estimated < s.rmse_mm.measured, "{s:?}");
            assert!(!s.near_singularity);
            let max_dev = rows.iter().map(|r| r.wire_angle_real_deg.abs()).fold(0.0, f64::max);
            assert!(max_dev <= 15.0 + 1e-9);
        }
    }
}
