//! The kinematics layer (sections 4.1 and 5.1.2): robot models, planned TCP paths, joint logs
//! synchronised with the frames, and the placement of image points in the robot's base frame.
//! It imports [`crate::base`] and the camera model of [`crate::vision`].

mod error;
pub mod joints;
pub mod path;
pub mod placement;
pub mod robot;

pub use error::{JointLogError, PlannedPathError, RobotError, UrdfError};
