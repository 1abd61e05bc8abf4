//! The arms of the dissertation's cells, as standard DH tables (`docs/robots.md`): the KUKA KR 90
//! R2700 pro (simulation), the KR 90 R2900 extra HA (second and third experiments) and the
//! Yaskawa Motoman HP20D (first experiment), base frame to `tool0`.

use serde::{Deserialize, Serialize};

use super::dh::{chain_from_table, DhRow};
use super::SerialChain;
use crate::kinematics::RobotError;

/// An arm of the dissertation's cells, named in configs and on the command line by its
/// [`RobotPreset::name`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "&'static str")]
pub enum RobotPreset {
    /// `kr90_r2700`: the KUKA KR 90 R2700 pro (the simulation).
    Kr90R2700,
    /// `kr90_r2900`: the KUKA KR 90 R2900 extra HA (second and third experiments).
    Kr90R2900,
    /// `hp20d`: the Yaskawa Motoman HP20D (first experiment).
    Hp20d,
}

impl RobotPreset {
    /// Every preset.
    pub const ALL: [RobotPreset; 3] = [RobotPreset::Kr90R2700, RobotPreset::Kr90R2900, RobotPreset::Hp20d];

    /// The name configs and `--robot` use, e.g. `kr90_r2700`; also the chain's model name.
    pub fn name(self) -> &'static str {
        match self {
            RobotPreset::Kr90R2700 => "kr90_r2700",
            RobotPreset::Kr90R2900 => "kr90_r2900",
            RobotPreset::Hp20d => "hp20d",
        }
    }

    /// The DH table, mm and degrees.
    pub fn dh_table(self) -> Vec<DhRow> {
        match self {
            RobotPreset::Kr90R2700 => kuka_kr90(1.150, 1.200),
            RobotPreset::Kr90R2900 => kuka_kr90(1.350, 1.200),
            RobotPreset::Hp20d => yaskawa_hp20d(),
        }
    }

    /// The chain, base frame to `tool0`.
    pub fn chain(self) -> SerialChain {
        chain_from_table(self.name(), &self.dh_table())
    }
}

impl std::fmt::Display for RobotPreset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for RobotPreset {
    type Err = RobotError;

    /// The preset of that name.
    fn from_str(name: &str) -> Result<RobotPreset, RobotError> {
        RobotPreset::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| RobotError::UnknownPreset { name: name.to_string() })
    }
}

impl TryFrom<String> for RobotPreset {
    type Error = RobotError;

    fn try_from(name: String) -> Result<RobotPreset, RobotError> {
        name.parse()
    }
}

impl From<RobotPreset> for &'static str {
    fn from(p: RobotPreset) -> &'static str {
        p.name()
    }
}

fn row(a_m: f64, alpha_deg: f64, d_m: f64, theta_offset_deg: f64, theta_sign: f64) -> DhRow {
    DhRow { a_mm: a_m * 1e3, alpha_deg, d_mm: d_m * 1e3, theta_offset_deg, theta_sign }
}

/// KUKA KR 90: `θ = (−A1, A2, A3 − 90°, A4, A5, A6 + 180°)`, upper arm `l2`, forearm `l4`, m.
fn kuka_kr90(l2: f64, l4: f64) -> Vec<DhRow> {
    vec![
        row(0.350, -90.0, 0.675, 0.0, -1.0),
        row(l2, 0.0, 0.0, 0.0, 1.0),
        row(-0.041, 90.0, 0.0, -90.0, 1.0),
        row(0.0, -90.0, -l4, 0.0, 1.0),
        row(0.0, 90.0, 0.0, 0.0, 1.0),
        row(0.0, 180.0, -0.215, 180.0, 1.0),
    ]
}

/// Yaskawa HP20D from `base_link`: `θ = (S, L − 90°, U, R, B − 90°, T)`.
fn yaskawa_hp20d() -> Vec<DhRow> {
    vec![
        row(0.150, -90.0, 0.505, 0.0, 1.0),
        row(0.760, 180.0, 0.0, -90.0, 1.0),
        row(0.140, -90.0, 0.0, 0.0, 1.0),
        row(0.0, 90.0, -0.795, 0.0, 1.0),
        row(0.0, -90.0, 0.0, -90.0, 1.0),
        row(0.0, 180.0, -0.105, 0.0, 1.0),
    ]
}

/// The chain of the preset named `name`, for names held as text.
///
/// # Errors
/// [`RobotError::UnknownPreset`] for an unknown name.
pub fn preset(name: &str) -> Result<SerialChain, RobotError> {
    Ok(name.parse::<RobotPreset>()?.chain())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn pose_deg(name: &str, q_deg: [f64; 6]) -> nalgebra::Isometry3<f64> {
        preset(name).unwrap().pose(&q_deg.map(f64::to_radians)).unwrap()
    }

    #[test]
    fn names_round_trip() {
        for p in RobotPreset::ALL {
            assert_eq!(p.name().parse::<RobotPreset>().unwrap(), p);
            assert_eq!(p.chain().name, p.name());
        }
    }

    /// The check poses of `docs/robots.md`, to 0.01 mm.
    #[test]
    fn check_poses() {
        let t = pose_deg("kr90_r2700", [0.0, -90.0, 90.0, 0.0, 0.0, 0.0]);
        assert!((t.translation.vector - Vector3::new(1765.0, 0.0, 1784.0)).norm() < 0.01, "{}", t.translation);
        assert!((t.rotation * Vector3::z() - Vector3::x()).norm() < 1e-9, "tool0 z along base +x");

        let t = pose_deg("hp20d", [0.0; 6]);
        assert!((t.translation.vector - Vector3::new(945.0, 0.0, 1300.0)).norm() < 0.01, "{}", t.translation);
        assert!((t.rotation * Vector3::z() + Vector3::z()).norm() < 1e-9, "flange facing down");

        // No published check pose for the R2900 (docs/robots.md derives this one): its upper arm is 0.200 m longer and
        // vertical in this pose, so tool0 rises by 200 mm and nothing else changes.
        let t = pose_deg("kr90_r2900", [0.0, -90.0, 90.0, 0.0, 0.0, 0.0]);
        assert!((t.translation.vector - Vector3::new(1765.0, 0.0, 1984.0)).norm() < 0.01, "{}", t.translation);
        // With the upper arm horizontal (A2 = 0) the extra length moves tool0 along x.
        let a = pose_deg("kr90_r2700", [0.0, 0.0, 90.0, 0.0, 0.0, 0.0]);
        let b = pose_deg("kr90_r2900", [0.0, 0.0, 90.0, 0.0, 0.0, 0.0]);
        assert!((b.translation.vector - a.translation.vector - Vector3::new(200.0, 0.0, 0.0)).norm() < 0.01);
    }

    #[test]
    fn kuka_a1_positive_turns_clockwise_seen_from_above() {
        // KUKA A1 is positive clockwise seen from above (θ1 = −A1).
        let t = pose_deg("kr90_r2700", [30.0, -90.0, 90.0, 0.0, 0.0, 0.0]);
        assert!(t.translation.y < -800.0, "{}", t.translation);
    }

    #[test]
    fn unknown_preset_is_named() {
        let e = preset("kr16").unwrap_err();
        assert!(matches!(&e, RobotError::UnknownPreset { name } if name == "kr16"), "{e}");
        let e = e.to_string();
        assert!(e.contains("kr16") && e.contains("kr90_r2700"), "{e}");
        // In a config, the same message, with the line.
        let e = toml::from_str::<super::super::RobotParams>("preset = \"kr16\"").unwrap_err().to_string();
        assert!(e.contains("unknown robot `kr16`") && e.contains("line 1"), "{e}");
    }
}

#[cfg(test)]
mod urdf_route {
    use super::preset;
    use crate::kinematics::robot::urdf::chain_from_file;

    /// The DH preset and the committed URDF of the same arm agree over the joint ranges.
    #[test]
    fn dh_and_urdf_give_the_same_pose() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/robots/kr90_r2700.urdf");
        let urdf = chain_from_file(&path, "base_link", "tool0").unwrap();
        let dh = preset("kr90_r2700").unwrap();
        assert_eq!(urdf.dof(), 6);
        let mut worst: f64 = 0.0;
        for k in 0..50u32 {
            // A deterministic spread over the limits.
            let f = |i: u32, lo: f64, hi: f64| lo + (hi - lo) * (((k * 7 + i * 13) % 50) as f64 / 49.0);
            let q_deg = [
                f(0, -185.0, 185.0),
                f(1, -140.0, -5.0),
                f(2, -120.0, 155.0),
                f(3, -350.0, 350.0),
                f(4, -125.0, 125.0),
                f(5, -350.0, 350.0),
            ];
            let q: Vec<f64> = q_deg.iter().map(|d| d.to_radians()).collect();
            let (a, b) = (dh.pose(&q).unwrap(), urdf.pose(&q).unwrap());
            worst = worst.max((a.translation.vector - b.translation.vector).norm());
            assert!(a.rotation.angle_to(&b.rotation) < 1e-9, "{q_deg:?}");
        }
        assert!(worst < 1e-6, "largest position difference {worst} mm");
    }
}

#[cfg(test)]
mod config_route {
    use super::*;
    use crate::kinematics::robot::RobotParams;

    /// A `[[robot.dh]]` table in a config, the KR90 R2700's, gives the preset's pose.
    #[test]
    fn a_dh_table_from_the_config_equals_the_preset() {
        let mut toml_text = String::new();
        for r in RobotPreset::Kr90R2700.dh_table() {
            toml_text.push_str(&format!(
                "[[dh]]\na_mm = {:?}\nalpha_deg = {:?}\nd_mm = {:?}\ntheta_offset_deg = {:?}\ntheta_sign = {:?}\n",
                r.a_mm, r.alpha_deg, r.d_mm, r.theta_offset_deg, r.theta_sign
            ));
        }
        let params: RobotParams = toml::from_str(&toml_text).unwrap();
        let chain = params.chain(std::path::Path::new(".")).unwrap();
        let q: Vec<f64> = [20.0, -60.0, 70.0, 30.0, -40.0, 90.0].iter().map(|d: &f64| d.to_radians()).collect();
        let (a, b) = (chain.pose(&q).unwrap(), preset("kr90_r2700").unwrap().pose(&q).unwrap());
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
        // Neither or both of preset and dh is an error.
        let both = RobotParams { preset: Some(RobotPreset::Hp20d), ..params };
        assert!(both.chain(std::path::Path::new(".")).is_err());
        assert!(RobotParams::default().chain(std::path::Path::new(".")).is_err());
    }
}
