//! The serial chain between two links of a URDF file (ROS-Industrial support packages have
//! one for most industrial arms): each joint's `<origin>` (`xyz` in metres, `rpy` in radians,
//! `R = Rz(y)·Ry(p)·Rx(r)`) then, for a revolute or continuous joint, a rotation about its
//! `<axis>`. Fixed joints are constant transforms; other joint types are refused.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use super::{ChainElement, SerialChain};
use crate::kinematics::{RobotError, UrdfError};

/// Default first link of the chain.
pub const DEFAULT_BASE_LINK: &str = "base_link";
/// Default last link of the chain (ROS-Industrial's flange frame, z out of the flange).
pub const DEFAULT_TIP_LINK: &str = "tool0";

/// The chain from `base_link` to `tip_link` of the URDF file at `path`.
///
/// # Errors
/// [`RobotError::Urdf`] if the file cannot be read or parsed, a link is missing, the joints
/// form a loop, `tip_link` is not below `base_link`, or a joint in between is not fixed,
/// revolute or continuous.
pub fn chain_from_file(path: &Path, base_link: &str, tip_link: &str) -> Result<SerialChain, RobotError> {
    let urdf_error = |source| RobotError::Urdf { path: path.to_path_buf(), source };
    let text = std::fs::read_to_string(path).map_err(|source| urdf_error(UrdfError::Read { source }))?;
    chain_from_str(&text, base_link, tip_link).map_err(urdf_error)
}

/// [`chain_from_file`] on URDF text.
///
/// # Errors
/// [`UrdfError`] as for [`chain_from_file`], without the file.
pub fn chain_from_str(text: &str, base_link: &str, tip_link: &str) -> Result<SerialChain, UrdfError> {
    let robot = urdf_rs::read_from_string(text).map_err(|source| UrdfError::Parse { source })?;
    let links: std::collections::HashSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    for (role, name) in [("base link", base_link), ("tip link", tip_link)] {
        if !links.contains(name) {
            let mut known: Vec<String> = links.iter().map(|l| l.to_string()).collect();
            known.sort_unstable();
            return Err(UrdfError::MissingLink { role, name: name.to_string(), known });
        }
    }
    // The joint above each link; a link with two parents is not a tree.
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(UrdfError::TwoParents { link: j.child.link.clone() });
        }
    }
    // A loop anywhere: walking up from any link must end within as many steps as there are joints.
    for j in &robot.joints {
        let mut link = j.child.link.as_str();
        let mut steps = 0;
        while let Some(up) = parent_joint.get(link) {
            steps += 1;
            if steps > robot.joints.len() {
                return Err(UrdfError::Loop { link: link.to_string() });
            }
            link = up.parent.link.as_str();
        }
    }
    // Walk up from the tip to the base.
    let mut path: Vec<&urdf_rs::Joint> = Vec::new();
    let mut link = tip_link;
    while link != base_link {
        let Some(j) = parent_joint.get(link) else {
            return Err(UrdfError::NotBelow {
                tip: tip_link.to_string(),
                base: base_link.to_string(),
                top: link.to_string(),
            });
        };
        path.push(j);
        link = j.parent.link.as_str();
    }
    path.reverse();
    let mut elements = Vec::with_capacity(2 * path.len());
    for j in path {
        let [x, y, z] = *j.origin.xyz;
        let [r, p, yaw] = *j.origin.rpy;
        elements.push(ChainElement::Fixed(Isometry3::from_parts(
            Translation3::new(x * 1e3, y * 1e3, z * 1e3),
            UnitQuaternion::from_euler_angles(r, p, yaw),
        )));
        match j.joint_type {
            urdf_rs::JointType::Fixed => {}
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                let [ax, ay, az] = *j.axis.xyz;
                let axis = Vector3::new(ax, ay, az);
                if axis.norm().is_nan() || axis.norm() <= 1e-9 {
                    return Err(UrdfError::ZeroAxis { joint: j.name.clone() });
                }
                elements.push(ChainElement::Revolute { name: j.name.clone(), axis: Unit::new_normalize(axis) });
            }
            ref other => {
                return Err(UrdfError::UnsupportedJoint { joint: j.name.clone(), kind: format!("{other:?}") });
            }
        }
    }
    Ok(SerialChain::new(robot.name, elements))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = r#"<robot name="two">
      <link name="base_link"/><link name="l1"/><link name="tool0"/>
      <joint name="j1" type="revolute"><parent link="base_link"/><child link="l1"/>
        <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="0" velocity="0"/></joint>
      <joint name="j2" type="fixed"><parent link="l1"/><child link="tool0"/>
        <origin xyz="1 0 0" rpy="0 0 0"/></joint>
    </robot>"#;

    #[test]
    fn a_two_link_chain() {
        let c = chain_from_str(TWO_LINK, "base_link", "tool0").unwrap();
        assert_eq!(c.dof(), 1);
        assert_eq!(c.joint_names(), vec!["j1"]);
        let t = c.pose(&[std::f64::consts::FRAC_PI_2]).unwrap();
        assert!((t.translation.vector - Vector3::new(0.0, 1000.0, 500.0)).norm() < 1e-9);
    }

    #[test]
    fn missing_links_loops_and_prismatic_joints_are_errors() {
        let e = chain_from_str(TWO_LINK, "base_link", "flange").unwrap_err();
        assert!(matches!(&e, UrdfError::MissingLink { role: "tip link", name, .. } if name == "flange"), "{e}");
        assert_eq!(e.to_string(), "no tip link `flange` (links: base_link, l1, tool0)");
        let e = chain_from_str(TWO_LINK, "tool0", "l1").unwrap_err();
        assert!(matches!(e, UrdfError::NotBelow { .. }), "{e}");
        let looped = TWO_LINK.replace(
            "</robot>",
            r#"<joint name="back" type="fixed"><parent link="tool0"/><child link="base_link"/></joint></robot>"#,
        );
        let e = chain_from_str(&looped, "base_link", "tool0").unwrap_err();
        assert!(matches!(e, UrdfError::TwoParents { .. } | UrdfError::Loop { .. }), "{e}");
        assert!(e.to_string().contains("loop"), "{e}");
        let prismatic = TWO_LINK.replace(r#"type="revolute""#, r#"type="prismatic""#);
        let e = chain_from_str(&prismatic, "base_link", "tool0").unwrap_err();
        assert!(e.to_string().contains("Prismatic"), "{e}");
        assert!(matches!(chain_from_str("<robot", "a", "b"), Err(UrdfError::Parse { .. })));
    }
}
