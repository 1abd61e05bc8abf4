//! Robot kinematics (sections 4.1 and 5.1.2, eq. 5.4 to 5.6): the arm as a serial chain of
//! fixed transforms and revolute joints, from the base (mounting) frame to the ROS-Industrial
//! `tool0` frame (z out of the flange), in millimetres and radians.
//!
//! Three routes build a chain, all to the same [`SerialChain`]:
//! - [`presets`]: the arms of the dissertation's cells (`kr90_r2700`, `kr90_r2900`, `hp20d`),
//!   standard DH tables (`docs/robots.md`);
//! - [`dh`]: any standard DH table, e.g. from the config (calibrated tables included);
//! - [`urdf`]: the serial chain between two links of a URDF file.
//!
//! [`SerialChain::pose`] is the forward kinematics `T_06(q)`, [`SerialChain::jacobian`] the
//! geometric Jacobian in the base frame (rows `[v; ω]`, metres and radians) and
//! [`SerialChain::manipulability`] Yoshikawa's `w = sqrt(det(J·Jᵀ))` in the same units.
//! [`ik`] solves the inverse numerically (for the synthetic generator).

pub mod dh;
pub mod ik;
pub mod presets;
pub mod urdf;

use nalgebra::{Isometry3, Matrix6xX, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::kinematics::RobotError;

/// One element of a chain, applied in order from the base.
#[derive(Clone, Debug, PartialEq)]
pub enum ChainElement {
    /// A constant transform, mm.
    Fixed(Isometry3<f64>),
    /// A rotation by the joint angle `sign·q + offset` about a unit axis of the current frame.
    Revolute {
        /// Joint name (URDF joint name, or `a1`… for DH tables).
        name: String,
        /// Rotation axis in the current frame.
        axis: Unit<Vector3<f64>>,
    },
}

/// A serial arm from its base frame to `tool0`.
#[derive(Clone, Debug, PartialEq)]
pub struct SerialChain {
    /// Model name, e.g. `kr90_r2700` or the URDF robot's name.
    pub name: String,
    elements: Vec<ChainElement>,
}

/// A rotation from roll, pitch, yaw in degrees: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`, i.e. roll
/// about x first, then pitch about the fixed y, then yaw about the fixed z (URDF's `rpy`).
pub fn rotation_from_rpy_deg(rpy_deg: [f64; 3]) -> UnitQuaternion<f64> {
    let [r, p, y] = rpy_deg.map(f64::to_radians);
    UnitQuaternion::from_euler_angles(r, p, y)
}

/// A rigid transform given as a translation in mm and roll-pitch-yaw in degrees
/// ([`rotation_from_rpy_deg`]): a config table such as `[hand_eye]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransformParams {
    /// Translation, mm, in the parent frame.
    pub translation_mm: [f64; 3],
    /// Roll, pitch, yaw, degrees: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
    pub rpy_deg: [f64; 3],
}

impl TransformParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let values: Vec<f64> = self.translation_mm.iter().chain(&self.rpy_deg).copied().collect();
        check::finite("translation_mm", &values, format!("{:?} {:?}", self.translation_mm, self.rpy_deg))?;
        Ok(())
    }
}

impl TransformParams {
    /// The transform as an isometry, mm.
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.translation_mm;
        Isometry3::from_parts(Translation3::new(x, y, z), rotation_from_rpy_deg(self.rpy_deg))
    }
}

impl SerialChain {
    /// A chain of `elements`; consecutive fixed transforms are merged.
    pub fn new(name: impl Into<String>, elements: Vec<ChainElement>) -> Self {
        let mut merged: Vec<ChainElement> = Vec::with_capacity(elements.len());
        for e in elements {
            match (merged.last_mut(), e) {
                (Some(ChainElement::Fixed(prev)), ChainElement::Fixed(next)) => *prev *= next,
                (_, e) => merged.push(e),
            }
        }
        SerialChain { name: name.into(), elements: merged }
    }

    /// Number of revolute joints.
    pub fn dof(&self) -> usize {
        self.elements.iter().filter(|e| matches!(e, ChainElement::Revolute { .. })).count()
    }

    /// Joint names in chain order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.elements
            .iter()
            .filter_map(|e| match e {
                ChainElement::Revolute { name, .. } => Some(name.as_str()),
                ChainElement::Fixed(_) => None,
            })
            .collect()
    }

    fn check_len(&self, q_rad: &[f64]) -> Result<(), RobotError> {
        if q_rad.len() != self.dof() {
            return Err(RobotError::JointCount { model: self.name.clone(), expected: self.dof(), got: q_rad.len() });
        }
        if let Some(i) = q_rad.iter().position(|q| !q.is_finite()) {
            return Err(RobotError::NonFiniteJoint { index: i + 1, value: q_rad[i] });
        }
        Ok(())
    }

    /// Forward kinematics: `tool0` in the base frame for joint angles `q_rad` (controller
    /// values, radians), translation in mm.
    ///
    /// # Errors
    /// [`RobotError::JointCount`] if `q_rad` does not hold one angle per joint,
    /// [`RobotError::NonFiniteJoint`] for a NaN or infinite angle.
    pub fn pose(&self, q_rad: &[f64]) -> Result<Isometry3<f64>, RobotError> {
        self.check_len(q_rad)?;
        Ok(self.walk(q_rad, |_, _| {}))
    }

    /// The product of the chain, calling `at_joint(k, frame)` with the frame just before
    /// joint `k`'s rotation.
    fn walk(&self, q_rad: &[f64], mut at_joint: impl FnMut(usize, &Isometry3<f64>)) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        let mut k = 0;
        for e in &self.elements {
            match e {
                ChainElement::Fixed(f) => t *= f,
                ChainElement::Revolute { axis, .. } => {
                    at_joint(k, &t);
                    t *= UnitQuaternion::from_axis_angle(axis, q_rad[k]);
                    k += 1;
                }
            }
        }
        t
    }

    /// The geometric Jacobian of `tool0` in the base frame: column `k` is
    /// `[z_k × (p − o_k); z_k]` with `z_k` joint k's axis and `o_k` a point on it, both in the
    /// base frame; the linear rows in **metres** per radian, the angular rows in rad/rad.
    ///
    /// # Errors
    /// As [`SerialChain::pose`].
    pub fn jacobian(&self, q_rad: &[f64]) -> Result<Matrix6xX<f64>, RobotError> {
        self.check_len(q_rad)?;
        let mut axes = Vec::with_capacity(self.dof());
        let end = self.walk(q_rad, |_, frame| axes.push(*frame));
        let p = end.translation.vector;
        let mut j = Matrix6xX::zeros(self.dof());
        let mut k = 0;
        for e in &self.elements {
            if let ChainElement::Revolute { axis, .. } = e {
                let frame = axes[k];
                let z = frame.rotation * axis.into_inner();
                let o = frame.translation.vector;
                let v = z.cross(&(p - o)) * 1e-3;
                j.fixed_view_mut::<3, 1>(0, k).copy_from(&v);
                j.fixed_view_mut::<3, 1>(3, k).copy_from(&z);
                k += 1;
            }
        }
        Ok(j)
    }

    /// Yoshikawa's manipulability `w = sqrt(det(J·Jᵀ))`, J from [`SerialChain::jacobian`]
    /// (metres and radians). 0 at a singularity.
    ///
    /// # Errors
    /// As [`SerialChain::pose`].
    pub fn manipulability(&self, q_rad: &[f64]) -> Result<f64, RobotError> {
        let j = self.jacobian(q_rad)?;
        let jjt = &j * j.transpose();
        Ok(jjt.determinant().max(0.0).sqrt())
    }
}

/// Which arm: a preset, a URDF file, or a DH table (the `[robot]` table).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// A preset, written `kr90_r2700`, `kr90_r2900` or `hp20d`.
    pub preset: Option<presets::RobotPreset>,
    /// A URDF file (relative paths from the config file's folder).
    pub urdf: Option<std::path::PathBuf>,
    /// URDF chain start.
    pub base_link: Option<String>,
    /// URDF chain end.
    pub tip_link: Option<String>,
    /// A standard DH table, base to flange (`[[robot.dh]]` rows).
    pub dh: Vec<dh::DhRow>,
}

impl RobotParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        for (i, r) in self.dh.iter().enumerate() {
            let values = [r.a_mm, r.alpha_deg, r.d_mm, r.theta_offset_deg, r.theta_sign];
            check::finite(&format!("dh[{i}]"), &values, format!("{r:?}"))?;
        }
        Ok(())
    }
}

impl RobotParams {
    /// The chain these parameters describe. `base_dir` resolves a relative URDF path.
    ///
    /// # Errors
    /// [`RobotError`] if none or more than one of `preset`, `urdf`, `dh` is given, the preset
    /// is unknown, or the URDF cannot be used.
    pub fn chain(&self, base_dir: &std::path::Path) -> Result<SerialChain, RobotError> {
        let given =
            usize::from(self.preset.is_some()) + usize::from(self.urdf.is_some()) + usize::from(!self.dh.is_empty());
        if given != 1 {
            return Err(RobotError::Ambiguous { given });
        }
        if let Some(preset) = self.preset {
            return Ok(preset.chain());
        }
        if let Some(path) = &self.urdf {
            let path = if path.is_relative() { base_dir.join(path) } else { path.clone() };
            let base = self.base_link.as_deref().unwrap_or(urdf::DEFAULT_BASE_LINK);
            let tip = self.tip_link.as_deref().unwrap_or(urdf::DEFAULT_TIP_LINK);
            return urdf::chain_from_file(&path, base, tip);
        }
        Ok(dh::chain_from_table("dh", &self.dh))
    }
}

/// An arm named on the command line (`--robot NAME|FILE.urdf`): a preset or a URDF file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RobotChoice {
    /// One of the presets.
    Preset(presets::RobotPreset),
    /// A URDF file, its chain between the default links unless the caller sets others.
    Urdf(std::path::PathBuf),
}

impl std::str::FromStr for RobotChoice {
    type Err = RobotError;

    /// A URDF when `arg` ends in `.urdf` or names an existing file, else a preset's name.
    fn from_str(arg: &str) -> Result<RobotChoice, RobotError> {
        let path = std::path::Path::new(arg);
        if arg.ends_with(".urdf") || path.is_file() {
            Ok(RobotChoice::Urdf(path.to_path_buf()))
        } else {
            arg.parse().map(RobotChoice::Preset)
        }
    }
}

impl From<RobotChoice> for RobotParams {
    fn from(choice: RobotChoice) -> RobotParams {
        match choice {
            RobotChoice::Preset(p) => RobotParams { preset: Some(p), ..Default::default() },
            RobotChoice::Urdf(path) => RobotParams { urdf: Some(path), ..Default::default() },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of the pose: the linear part in metres, the angular part from the
    /// rotation's increment.
    fn numeric_jacobian(chain: &SerialChain, q: &[f64]) -> Matrix6xX<f64> {
        let h = 1e-6;
        let mut j = Matrix6xX::zeros(q.len());
        for k in 0..q.len() {
            let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
            qp[k] += h;
            qm[k] -= h;
            let (tp, tm) = (chain.pose(&qp).unwrap(), chain.pose(&qm).unwrap());
            let v = (tp.translation.vector - tm.translation.vector) * (1e-3 / (2.0 * h));
            let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
            j.fixed_view_mut::<3, 1>(0, k).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, k).copy_from(&w);
        }
        j
    }

    #[test]
    fn jacobian_matches_finite_differences_and_manipulability_its_determinant() {
        for name in presets::RobotPreset::ALL {
            let chain = name.chain();
            for q_deg in [[10.0, -70.0, 80.0, 20.0, 45.0, -30.0], [-35.0, -100.0, 110.0, -60.0, -20.0, 170.0]] {
                let q: Vec<f64> = q_deg.iter().map(|d: &f64| d.to_radians()).collect();
                let j = chain.jacobian(&q).unwrap();
                let jn = numeric_jacobian(&chain, &q);
                let err = (&j - &jn).abs().max();
                assert!(err < 1e-6, "{name} {q_deg:?}: |J − J_fd|max = {err:e}");
                let w = chain.manipulability(&q).unwrap();
                let wn = (&jn * jn.transpose()).determinant().sqrt();
                assert!((w - wn).abs() < 1e-6, "{name}: w {w} vs finite-difference {wn}");
                assert!(w > 0.0);
            }
        }
    }

    #[test]
    fn manipulability_vanishes_at_the_wrist_singularity() {
        // A5 = 0 aligns A4 and A6.
        let chain = presets::RobotPreset::Kr90R2700.chain();
        let deg = |q: [f64; 6]| q.map(f64::to_radians);
        let singular = chain.manipulability(&deg([0.0, -90.0, 90.0, 0.0, 0.0, 0.0])).unwrap();
        let regular = chain.manipulability(&deg([0.0, -90.0, 90.0, 0.0, 45.0, 0.0])).unwrap();
        // det(J·Jᵀ) is zero to rounding (~1e-17), so w is ~1e-8 where this regular pose has about 1.5 (m³).
        assert!(regular > 0.01 && singular < 1e-6 * regular, "singular {singular}, regular {regular}");
    }

    #[test]
    fn wrong_joint_counts_and_nan_are_errors() {
        let chain = presets::RobotPreset::Hp20d.chain();
        assert!(matches!(chain.pose(&[0.0; 5]), Err(RobotError::JointCount { expected: 6, got: 5, .. })));
        assert!(matches!(
            chain.pose(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]),
            Err(RobotError::NonFiniteJoint { index: 2, .. })
        ));
    }

    #[test]
    fn a_robot_argument_is_a_urdf_or_a_preset() {
        let choice: RobotChoice = "hp20d".parse().unwrap();
        assert_eq!(choice, RobotChoice::Preset(presets::RobotPreset::Hp20d));
        assert_eq!(RobotParams::from(choice).preset, Some(presets::RobotPreset::Hp20d));
        let choice: RobotChoice = "arm.urdf".parse().unwrap();
        assert_eq!(choice, RobotChoice::Urdf("arm.urdf".into()));
        assert!(matches!("kr16".parse::<RobotChoice>(), Err(RobotError::UnknownPreset { .. })));
    }

    #[test]
    fn rpy_is_yaw_pitch_roll_about_fixed_axes() {
        let r = rotation_from_rpy_deg([90.0, 0.0, 90.0]);
        // Rz(90)·Rx(90) maps x to y and y to z.
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
        assert!((r * Vector3::y() - Vector3::z()).norm() < 1e-12);
    }
}
