//! The quality layer: a measured recording judged against references: the macrograph
//! comparison, the width calibration fitted to the cuts, and the next pass of a layer planned
//! from the measured bead; it imports everything below [`crate::report`].

pub mod calibration;
mod error;
pub mod macrograph;
pub mod plan;

pub use error::{PlanError, QualityError};
