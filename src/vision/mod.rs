//! The vision layer: the pipeline of Figure 5.2, one stage per module, with the camera model
//! and the measurement filter. It imports only [`crate::base`]. Edge lines and
//! their angles are in [`lines`].
//!
//! | step | module | entry point |
//! |---|---|---|
//! | 1 gray conversion | [`gray`] | [`gray::to_gray`] |
//! | 2 region of interest | [`roi`] | [`roi::resolve_roi`] |
//! | 3 Gaussian smoothing | [`gaussian`] | [`gaussian::gaussian_blur`] |
//! | 4 adaptive threshold (eq. 5.1) | [`threshold`] | [`threshold::adaptive_threshold`] |
//! | 5 Canny edges | [`canny`] | [`canny::canny`] |
//! | 6 Hough lines (eq. 5.3) | [`hough`] | [`hough::hough_lines`] |
//! | 7 line filtering (Figure 5.3) | [`line_filter`] | [`line_filter::filter_lines`] |
//! | 8 width and centerline (Figure 5.4) | [`width`] | [`width::measure_width`] |
//! | 8b earlier bead beside (W2, Figure 5.5) | [`previous_bead`] | [`previous_bead::cross_profile`] |
//! | 9 sub-pixel edges | [`subpixel`], [`edge_model`] | [`subpixel::refine_edge`] |
//! | 9d the edges' bend (shared, or each its own where they bend apart) | [`curvature`] | [`curvature::bend_shift`] |
//! | 10 pixel to millimetre (section 4.2.1) | [`camera`] | [`camera::PinholeCamera`] |
//! | 11 measurement filter (Figure 5.7) | [`filter`] | [`filter::MeasurementFilter`] |
//! | 11 a lossy codec's term | [`codec`] | [`codec::CodecNoise`] |
//! | 11 the readings' scatter on a lossy source | [`scatter`] | [`scatter::ReadingScatter`] |
//!
//! [`pipeline::Pipeline::measure`] runs steps 1 to 10 on one frame; frames are independent until
//! step 11, which runs in frame order. It runs steps 3 and 4 fused row by row
//! ([`threshold::smooth_and_threshold`], identical to the two entry points in turn) and keeps
//! its working images in per-thread buffers from frame to frame.

pub mod camera;
pub mod canny;
pub mod codec;
pub mod contrast;
pub mod curvature;
pub mod edge_model;
mod error;
pub mod filter;
pub mod gaussian;
pub mod gray;
pub mod hough;
pub mod line_filter;
pub mod lines;
pub mod pipeline;
pub mod previous_bead;
pub mod roi;
pub mod scatter;
pub mod subpixel;
pub mod threshold;
pub mod width;

pub use error::SetupError;
pub use pipeline::{FrameAnalysis, Measurement, Pipeline, Reason};
