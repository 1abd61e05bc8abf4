//! Numeric inverse kinematics: damped least squares (Levenberg–Marquardt) on the pose error,
//! `Δq = Jᵀ(J·Jᵀ + λ²I)⁻¹·e` with `e = [Δp (m); Δφ (rad)]`, from a seed (the previous solution
//! along a path). Used by the synthetic generator to drive an arm along a path.

use nalgebra::{Isometry3, Matrix6, Vector6};

use super::SerialChain;
use crate::kinematics::RobotError;

/// Settings of [`solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkParams {
    /// Position tolerance, mm.
    pub position_tolerance_mm: f64,
    /// Orientation tolerance, rad.
    pub angle_tolerance_rad: f64,
    /// Damping `λ`.
    pub damping: f64,
    /// Iterations before giving up.
    pub max_iterations: usize,
}

impl Default for IkParams {
    fn default() -> Self {
        IkParams { position_tolerance_mm: 1e-6, angle_tolerance_rad: 1e-9, damping: 1e-3, max_iterations: 200 }
    }
}

/// Joint angles (rad) that put `tool0` at `target`, starting from `seed_rad`, or `None` when
/// the iteration does not converge (target out of reach, or the seed too far away).
///
/// # Errors
/// As [`SerialChain::pose`], for a seed of the wrong length.
pub fn solve(
    chain: &SerialChain,
    target: &Isometry3<f64>,
    seed_rad: &[f64],
    params: &IkParams,
) -> Result<Option<Vec<f64>>, RobotError> {
    let mut q = seed_rad.to_vec();
    for _ in 0..params.max_iterations {
        let t = chain.pose(&q)?;
        let dp = target.translation.vector - t.translation.vector;
        let dphi = (target.rotation * t.rotation.inverse()).scaled_axis();
        if dp.norm() < params.position_tolerance_mm && dphi.norm() < params.angle_tolerance_rad {
            return Ok(Some(q));
        }
        let e = Vector6::new(dp.x * 1e-3, dp.y * 1e-3, dp.z * 1e-3, dphi.x, dphi.y, dphi.z);
        let j = chain.jacobian(&q)?;
        let a: Matrix6<f64> = &j * j.transpose() + Matrix6::identity() * params.damping * params.damping;
        let Some(y) = a.lu().solve(&e) else { return Ok(None) };
        let mut dq = j.transpose() * y;
        // Long steps far from the solution overshoot: at most 0.2 rad per joint and step.
        let largest = dq.amax();
        if largest > 0.2 {
            dq *= 0.2 / largest;
        }
        for (qi, d) in q.iter_mut().zip(dq.iter()) {
            *qi += d;
        }
    }
    Ok(None)
}

/// The flange poses along a path solved in turn, each from the last solution (the first from
/// `seed_rad`).
///
/// # Errors
/// [`RobotError::Unreachable`] naming the first target the arm does not reach, or the
/// model's own error if a pose cannot be evaluated.
pub fn follow(
    chain: &SerialChain,
    targets: impl IntoIterator<Item = Isometry3<f64>>,
    seed_rad: &[f64],
    params: &IkParams,
) -> Result<Vec<Vec<f64>>, RobotError> {
    let mut q = seed_rad.to_vec();
    let mut out = Vec::new();
    for (k, target) in targets.into_iter().enumerate() {
        q = solve(chain, &target, &q, params)?.ok_or_else(|| {
            let p = target.translation.vector;
            RobotError::Unreachable { model: chain.name.clone(), target: k, point_mm: [p.x, p.y, p.z] }
        })?;
        out.push(q.clone());
    }
    Ok(out)
}

/// The tool pose at `point_mm` with its z axis pointing down (−z of the base) and its x axis
/// at `yaw_rad` in the base x–y plane: a torch orthogonal to a horizontal substrate.
pub fn facing_down(point_mm: nalgebra::Point3<f64>, yaw_rad: f64) -> Isometry3<f64> {
    use nalgebra::{Rotation3, Translation3, UnitQuaternion, Vector3};
    let (s, c) = yaw_rad.sin_cos();
    let rot = Rotation3::from_basis_unchecked(&[
        Vector3::new(c, s, 0.0),
        Vector3::new(s, -c, 0.0),
        Vector3::new(0.0, 0.0, -1.0),
    ]);
    Isometry3::from_parts(Translation3::from(point_mm.coords), UnitQuaternion::from_rotation_matrix(&rot))
}

/// A seed with the flange pointing down in front of a KUKA KR90 or a similar arm.
pub const SEED_FLANGE_DOWN_DEG: [f64; 6] = [0.0, -80.0, 100.0, 0.0, 70.0, 0.0];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::robot::presets::RobotPreset;

    #[test]
    fn recovers_poses_of_known_joints() {
        for name in RobotPreset::ALL {
            let chain = name.chain();
            let q_true: Vec<f64> =
                [12.0, -75.0, 95.0, 15.0, 60.0, -20.0].iter().map(|d: &f64| d.to_radians()).collect();
            let target = chain.pose(&q_true).unwrap();
            let seed: Vec<f64> = q_true.iter().map(|q| q + 0.1).collect();
            let q = solve(&chain, &target, &seed, &IkParams::default()).unwrap().expect("converges");
            let t = chain.pose(&q).unwrap();
            assert!((t.translation.vector - target.translation.vector).norm() < 1e-5, "{name}");
            assert!(t.rotation.angle_to(&target.rotation) < 1e-8, "{name}");
        }
    }

    #[test]
    fn an_unreachable_target_gives_none() {
        let chain = RobotPreset::Hp20d.chain();
        let target = Isometry3::translation(10_000.0, 0.0, 0.0);
        let params = IkParams { max_iterations: 50, ..IkParams::default() };
        assert_eq!(solve(&chain, &target, &[0.0; 6], &params).unwrap(), None);
        // Along a path, the first pose out of reach is named.
        let reachable = chain.pose(&[0.0; 6]).unwrap();
        let e = follow(&chain, [reachable, target], &[0.0; 6], &params).unwrap_err();
        assert!(matches!(&e, RobotError::Unreachable { target: 1, model, .. } if model == "hp20d"), "{e}");
        assert!(e.to_string().starts_with("hp20d cannot reach target 1 of the path at"), "{e}");
    }
}
