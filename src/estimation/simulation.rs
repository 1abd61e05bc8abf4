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

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::Serialize;

use super::ekf::{Ekf, EkfParams, Measurement};
use super::pure_pursuit::{PurePursuit, PursuitParams};
use super::unicycle::Integrator;
use super::EstimationError;
use crate::base::grid::PointPx;
use crate::base::rng::{hash2, Rng};
use crate::kinematics::robot::ik::{facing_down, follow, IkParams, SEED_FLANGE_DOWN_DEG};
use crate::kinematics::robot::presets::RobotPreset;
use crate::vision::camera::{CameraParams, PinholeCamera};

/// The planned path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trajectory {
    /// 100 mm straight along base +x.
    Linear,
    /// A half circle of radius 50 mm, counter-clockwise.
    Circular,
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

/// The arm at one step: flange pose, the travel frame's rotation (x forward, z up), the TCP.
type StepFrame = (Isometry3<f64>, UnitQuaternion<f64>, Point3<f64>);

/// A travel-aligned frame at a path point: heading `ψ`.
fn path_point(trajectory: Trajectory, xi: f64) -> (Vector2<f64>, f64) {
    match trajectory {
        Trajectory::Linear => (Vector2::new(1450.0 + xi, -20.0), 0.0),
        Trajectory::Circular => {
            let r = 50.0;
            let a = -std::f64::consts::FRAC_PI_2 + xi / r;
            (Vector2::new(1500.0 + r * a.cos(), r * a.sin()), a + std::f64::consts::FRAC_PI_2)
        }
    }
}

fn path_length(trajectory: Trajectory) -> f64 {
    match trajectory {
        Trajectory::Linear => 100.0,
        Trajectory::Circular => std::f64::consts::PI * 50.0,
    }
}

/// Runs the simulation.
///
/// # Errors
/// [`EstimationError::Robot`] if the arm cannot follow the path, [`EstimationError::BeadOutOfView`]
/// or [`EstimationError::WireOutOfView`] if a camera loses sight of what it measures.
pub fn simulate(p: &SimulationParams) -> Result<(Vec<SimulationRow>, SimulationSummary), EstimationError> {
    let chain = RobotPreset::Kr90R2700.chain();
    let substrate_z = 500.0;
    let torch = 400.0;
    let tcp = Isometry3::translation(0.0, 0.0, torch);
    let intrinsics = CameraParams {
        focal_length_mm: 32.0,
        pixel_size_um: 6.8,
        distance_mm: p.camera1_height_mm,
        principal_point_px: Some([640.0, 512.0]),
    };
    let camera = PinholeCamera::new(&intrinsics, 1280, 1024);
    // Camera 1: 15 mm behind the torch, looking down, image +v along travel.
    let cam1 = Isometry3::from_parts(
        Translation3::new(-15.0, 0.0, torch - p.camera1_height_mm),
        UnitQuaternion::from_euler_angles(0.0, 0.0, -std::f64::consts::FRAC_PI_2),
    );
    // The wire in the torch's travel frame (x forward, y left, z up): from the nozzle to the
    // tip `d0` (backwards and down), deflecting about `a` ⊥ d0 in the x–z plane; the tip swings
    // along y. Camera 2 looks along −a at the wire's visible end.
    let (fs, fc) = p.feeder_angle_deg.to_radians().sin_cos();
    let d0 = Vector3::new(-fc, 0.0, -fs);
    let a = Vector3::new(fs, 0.0, -fc);
    let wire_dir = |theta: f64| d0 * theta.cos() + Vector3::y() * theta.sin();

    let steps = (path_length(p.trajectory) / p.travel_speed_mm_s / p.dt_s).floor() as usize;
    let times: Vec<f64> = (0..=steps).map(|k| k as f64 * p.dt_s).collect();
    let targets = times.iter().map(|&t| {
        let (pt, psi) = path_point(p.trajectory, p.travel_speed_mm_s * t);
        facing_down(Point3::new(pt.x, pt.y, substrate_z), psi) * tcp.inverse()
    });
    let seed: Vec<f64> = SEED_FLANGE_DOWN_DEG.iter().map(|d| d.to_radians()).collect();
    let joints = follow(&chain, targets, &seed, &IkParams { max_iterations: 500, ..IkParams::default() })?;

    let mut rng = Rng::new(hash2(p.seed, 0x5151));
    let sigma1 = p.camera1_noise_px2.max(0.0).sqrt();
    let sigma2 = p.camera2_noise_px2.max(0.0).sqrt();
    let mut theta_wd = 0.0f64;
    let mut omega_wire = 0.0f64;
    let limit = p.wire_limit_deg.to_radians();
    let change_every = (p.wire_change_s / p.dt_s).round().max(1.0) as usize;

    // Geometry of one step, from the arm's pose: (flange, travel frame rotation, TCP).
    let frame_at = |k: usize| -> Result<StepFrame, EstimationError> {
        let flange = chain.pose(&joints[k])?;
        let tool = flange * tcp;
        // Travel frame: tool x forward, base z up.
        let fwd = tool.rotation * Vector3::x();
        let yaw = fwd.y.atan2(fwd.x);
        Ok((flange, UnitQuaternion::from_euler_angles(0.0, 0.0, yaw), Point3::from(tool.translation.vector)))
    };
    let tip_projection = |rot: &UnitQuaternion<f64>, tcp_pt: &Point3<f64>, theta: f64| -> Point3<f64> {
        let nozzle = tcp_pt - rot * (d0 * p.stick_out_mm);
        let tip = nozzle + rot * (wire_dir(theta) * p.stick_out_mm);
        Point3::new(tip.x, tip.y, substrate_z)
    };
    let camera1_sees = |pose: &Isometry3<f64>, pt: &Point3<f64>, rng: &mut Rng| -> Option<Point3<f64>> {
        let px = camera.project(&pose.inverse_transform_point(pt))?;
        let noisy = PointPx::new(px.x + sigma1 * rng.gaussian(), px.y + sigma1 * rng.gaussian());
        camera.onto_plane(pose, noisy, &Point3::new(0.0, 0.0, substrate_z), &Vector3::z())
    };

    let mut rows = Vec::with_capacity(steps + 1);
    let mut ekf: Option<Ekf> = None;
    let mut pred = Vector3::zeros();
    // Both pursuits start at the TCP's speed (the robot's motion is known).
    let mut pp_pred = PurePursuit::moving_at(&p.pursuit, p.travel_speed_mm_s);
    let mut pp_est = PurePursuit::moving_at(&p.pursuit, p.travel_speed_mm_s);
    let mut real_prev: Option<Point3<f64>> = None;
    let mut last_goal: Option<(Vector2<f64>, f64)> = None;
    let mut w_min = f64::INFINITY;
    for (k, &t) in times.iter().enumerate() {
        // The wire: a new random rate now and then, reflected at the limits.
        if k % change_every == 0 {
            omega_wire = (rng.uniform() * 2.0 - 1.0) * p.wire_rate_max_deg_s.to_radians();
        }
        if k > 0 {
            theta_wd += omega_wire * p.dt_s;
            if theta_wd.abs() > limit {
                theta_wd = theta_wd.signum() * (2.0 * limit - theta_wd.abs());
                omega_wire = -omega_wire;
            }
        }
        let (flange, rot, tcp_pt) = frame_at(k)?;
        let manip = chain.manipulability(&joints[k])?;
        w_min = w_min.min(manip);
        let real = tip_projection(&rot, &tcp_pt, theta_wd);
        // The bead's direction at the real placement: its motion since the last step.
        let dir = match real_prev {
            Some(prev) if (real - prev).norm() > 1e-9 => (real - prev).normalize(),
            _ => rot * Vector3::x(),
        };
        real_prev = Some(real);

        // Camera 1: centre and direction of the bead.
        let pose1 = flange * cam1;
        let meas = camera1_sees(&pose1, &real, &mut rng).ok_or(EstimationError::BeadOutOfView)?;
        let (ma, mb) = (
            camera1_sees(&pose1, &(real - dir * p.bead_half_mm), &mut rng).ok_or(EstimationError::BeadOutOfView)?,
            camera1_sees(&pose1, &(real + dir * p.bead_half_mm), &mut rng).ok_or(EstimationError::BeadOutOfView)?,
        );
        let meas_theta = (mb.y - ma.y).atan2(mb.x - ma.x);

        // Camera 2: the wire's visible end, seen along the deflection axis.
        let tip = tcp_pt - rot * (d0 * p.stick_out_mm) + rot * (wire_dir(theta_wd) * p.stick_out_mm);
        let upper = tip - rot * (wire_dir(theta_wd) * p.visible_wire_mm);
        let mid = Point3::from((tip.coords + upper.coords) / 2.0);
        // Camera 2 axes in the travel frame: x = y_travel, y = d0, z = −a (x × y = z).
        let cam2_rot = rot * UnitQuaternion::from_basis_unchecked(&[Vector3::y(), d0, -a]);
        let pose2 = Isometry3::from_parts(Translation3::from(mid.coords + rot * (a * p.camera2_distance_mm)), cam2_rot);
        let see2 = |pt: &Point3<f64>, rng: &mut Rng| {
            camera
                .project(&pose2.inverse_transform_point(pt))
                .map(|q| (q.x + sigma2 * rng.gaussian(), q.y + sigma2 * rng.gaussian()))
        };
        let (Some(t2), Some(u2)) = (see2(&tip, &mut rng), see2(&upper, &mut rng)) else {
            return Err(EstimationError::WireOutOfView);
        };
        // Image x is across the travel plane, image y along d0: the angle from y is θ_wd.
        let wire_meas = (t2.0 - u2.0).atan2(t2.1 - u2.1);
        // The goal: where the tip will land `lookahead_mm` further along the robot's path with
        // the deflection camera 2 sees now (the robot's program is known ahead).
        let ahead = (p.pursuit.lookahead_mm / p.travel_speed_mm_s / p.dt_s).round() as usize;
        let goal3 = if k + ahead <= steps {
            let (_, rot_a, tcp_a) = frame_at(k + ahead)?;
            tip_projection(&rot_a, &tcp_a, wire_meas)
        } else {
            let (_, rot_e, tcp_e) = frame_at(steps)?;
            let beyond = p.travel_speed_mm_s * p.dt_s * (k + ahead - steps) as f64;
            tip_projection(&rot_e, &tcp_e, wire_meas) + rot_e * (Vector3::x() * beyond)
        };
        let goal = Vector2::new(goal3.x, goal3.y);
        // How far the goal leads the tip as camera 2 sees it now: the distance to keep.
        let behind = (goal3 - tip_projection(&rot, &tcp_pt, wire_meas)).norm();
        // The input of step k drives the state at t_{k−1} after the goal of t_{k−1}.
        let (goal_prev, behind_prev) = last_goal.replace((goal, behind)).unwrap_or((goal, behind));
        let z = Vector3::new(meas.x, meas.y, meas_theta);
        let est = match ekf.as_mut() {
            None => {
                pred = z;
                ekf.insert(Ekf::new(z, &p.ekf)).x
            }
            Some(f) => {
                let u_pred = pp_pred.control_behind(&pred, &goal_prev, behind_prev, p.dt_s);
                pred = super::unicycle::step(&pred, &u_pred, p.dt_s, p.integrator);
                let u = pp_est.control_behind(&f.x, &goal_prev, behind_prev, p.dt_s);
                f.predict(&u, p.dt_s);
                f.update(&Measurement { x_mm: Some(meas.x), y_mm: Some(meas.y), theta_rad: Some(meas_theta) });
                f.x
            }
        };
        // The deflection that would put the tip over the estimate: its offset across the
        // travel frame, over the stick-out.
        let (planned, _) = path_point(p.trajectory, p.travel_speed_mm_s * t);
        let nominal = tip_projection(&rot, &tcp_pt, 0.0);
        let lateral = (rot.inverse() * (Vector3::new(est.x, est.y, substrate_z) - nominal.coords)).y;
        rows.push(SimulationRow {
            t_s: t,
            planned_x_mm: planned.x,
            planned_y_mm: planned.y,
            real_x_mm: real.x,
            real_y_mm: real.y,
            pred_x_mm: pred.x,
            pred_y_mm: pred.y,
            meas_x_mm: meas.x,
            meas_y_mm: meas.y,
            est_x_mm: est.x,
            est_y_mm: est.y,
            wire_angle_real_deg: theta_wd.to_degrees(),
            wire_angle_meas_deg: wire_meas.to_degrees(),
            wire_angle_est_deg: (lateral / p.stick_out_mm).clamp(-1.0, 1.0).asin().to_degrees(),
            manipulability: manip,
        });
    }
    let stats = |f: &dyn Fn(&SimulationRow) -> (f64, f64)| -> (f64, f64) {
        let errs: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| {
                let (x, y) = f(r);
                (x - r.real_x_mm, y - r.real_y_mm)
            })
            .collect();
        let n = errs.len() as f64;
        let rmse = (errs.iter().map(|(a, b)| a * a + b * b).sum::<f64>() / n).sqrt();
        let (mx, my) = (errs.iter().map(|e| e.0).sum::<f64>() / n, errs.iter().map(|e| e.1).sum::<f64>() / n);
        let var = errs.iter().map(|(a, b)| (a - mx).powi(2) + (b - my).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        (rmse, var)
    };
    let (pr, pv) = stats(&|r| (r.pred_x_mm, r.pred_y_mm));
    let (mr, mv) = stats(&|r| (r.meas_x_mm, r.meas_y_mm));
    let (er, ev) = stats(&|r| (r.est_x_mm, r.est_y_mm));
    let summary = SimulationSummary {
        rmse_mm: ErrorStats { predicted: pr, measured: mr, estimated: er },
        variance_mm2: ErrorStats { predicted: pv, measured: mv, estimated: ev },
        manipulability_min: w_min,
        near_singularity: w_min < p.singularity_threshold,
        steps: rows.len(),
    };
    Ok((rows, summary))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 4's acceptance: for seeds 1 to 20, both paths and both integrators, the estimate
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
