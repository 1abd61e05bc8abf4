//! beadscope: bead width, centerline and placement from passive-vision recordings of wire
//! arc additive manufacturing.
//!
//! The library is the product; the `beadscope` binary is a thin shell over it.
//! - [`pipeline`]: the vision pipeline of Figure 5.2, one stage per module;
//! - [`camera`]: the pinhole model (section 4.2.1);
//! - [`filter`]: the measurement filter (section 5.1.3);
//! - [`source`]: where frames come from (a folder today);
//! - [`sink`]: where rows go (CSV files written atomically, overlays);
//! - [`measure`]: a whole recording, frames in parallel, filter in order;
//! - [`joints`]: joint logs (plain and `rostopic echo -p`) synchronised with the frames;
//! - [`robot`]: forward kinematics (presets, DH tables, URDF), Jacobian, manipulability, IK;
//! - [`placement`]: camera pose, centerline points in the robot's frame, path deviation;
//! - [`estimation`]: the unicycle EKF, pure pursuit and the two-camera simulation;
//! - [`bead_geometry`]: the bead cross-section and overlapping models of chapter 3;
//! - [`synth`]: synthetic recordings with ground truth, also whole robot depositions.
#![deny(missing_docs)]

pub mod bead_geometry;
pub mod camera;
pub mod compare;
pub mod config;
pub mod error;
pub mod estimation;
pub mod evaluate;
pub mod filter;
pub mod geometry;
pub mod grid;
pub mod joints;
pub mod layer;
pub mod measure;
pub mod pipeline;
pub mod placement;
pub mod report;
pub mod robot;
pub mod sink;
pub mod source;
pub mod synth;
pub mod table;
