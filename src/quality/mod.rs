//! The quality layer: a measured recording judged against references. Today the macrograph
//! comparison; it imports everything below [`crate::report`].

mod error;
pub mod macrograph;

pub use error::QualityError;
