//! Errors of setting the pipeline up: a config that does not fit the frames.

use crate::vision::roi::RoiParams;

/// A config that does not fit the frames.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetupError {
    /// The ROI leaves the frame or is too small.
    #[error("[roi] x = {}, y = {}, width = {}, height = {} does not fit in the {frame_width}×{frame_height} frame (at least 8×8 inside it)", roi.x, roi.y, roi.width, roi.height)]
    RoiOutsideFrame {
        /// The configured ROI.
        roi: RoiParams,
        /// Frame width, px.
        frame_width: u32,
        /// Frame height, px.
        frame_height: u32,
    },
    /// C0 is not inside the ROI.
    #[error("[measure] c0_px = [{}, {}] lies outside the ROI (u {}..{}, v {}..{})", c0[0], c0[1], roi.x, roi.x + roi.width - 1, roi.y, roi.y + roi.height - 1)]
    C0OutsideRoi {
        /// The configured C0, frame px.
        c0: [f64; 2],
        /// The configured ROI.
        roi: RoiParams,
    },
}
