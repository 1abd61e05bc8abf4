//! The quality layer: a measured recording judged against references: the macrograph
//! comparison and the width calibration fitted to the cuts; it imports everything below
//! [`crate::report`].

pub mod calibration;
mod error;
pub mod macrograph;

pub use error::QualityError;
