//! The input/output layer: where frames come from ([`source`]) and where rows and overlays go
//! ([`sink`]). It imports [`crate::base`], [`crate::vision`] and [`crate::kinematics`].

mod error;
pub mod sink;
pub mod source;

pub use error::{BagError, FrameError, SetError, SinkError, SourceError, VideoError, WatchError};
