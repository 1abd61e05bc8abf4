//! Layer recordings: the beads of a layer (split by the arc and the motion, the
//! earlier bead's side decided per bead), the step-over between adjacent beads, and the bead
//! cross-section and overlapping models of chapter 3. It imports [`crate::base`],
//! [`crate::vision`] and [`crate::kinematics`].

pub mod bead_geometry;
pub mod beads;
mod error;

pub use error::{LayerError, ProfileError};
