//! Step 2 of Figure 5.2: the region of interest.
//!
//! Everything after this stage works in ROI pixels `(x, y) = (u − roi.x, v − roi.y)`.
//! The gray stage converts only the ROI, so cropping costs nothing.

use serde::{Deserialize, Serialize};

use crate::base::grid::PointPx;
use crate::vision::SetupError;

/// The `[roi]` table: a rectangle in frame pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoiParams {
    /// Left column, px.
    pub x: u32,
    /// Top row, px.
    pub y: u32,
    /// Width, px (at least 8).
    pub width: u32,
    /// Height, px (at least 8).
    pub height: u32,
}

impl Default for RoiParams {
    /// The default config's ROI: 480×360 px below the centre of a 1280×1024 Xiris frame.
    fn default() -> Self {
        RoiParams { x: 400, y: 380, width: 480, height: 360 }
    }
}

/// A ROI checked against a frame size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RoiRect {
    /// Left column in the frame, px.
    pub x: u32,
    /// Top row in the frame, px.
    pub y: u32,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl RoiRect {
    /// Frame pixel → ROI pixel.
    pub fn to_roi(&self, p_frame: PointPx) -> PointPx {
        PointPx::new(p_frame.x - self.x as f64, p_frame.y - self.y as f64)
    }

    /// ROI pixel → frame pixel.
    pub fn to_frame(&self, p_roi: PointPx) -> PointPx {
        PointPx::new(p_roi.x + self.x as f64, p_roi.y + self.y as f64)
    }

    /// Whether the ROI pixel `p` lies within the ROI's pixel centres.
    pub fn contains_roi_point(&self, p: PointPx) -> bool {
        p.x >= 0.0 && p.y >= 0.0 && p.x <= (self.width - 1) as f64 && p.y <= (self.height - 1) as f64
    }
}

/// Checks the ROI against a `frame_width × frame_height` frame.
///
/// # Errors
/// [`SetupError::RoiOutsideFrame`] if the rectangle is smaller than 8×8 or leaves the frame.
pub fn resolve_roi(params: &RoiParams, frame_width: u32, frame_height: u32) -> Result<RoiRect, SetupError> {
    let right = params.x as u64 + params.width as u64;
    let bottom = params.y as u64 + params.height as u64;
    if params.width < 8 || params.height < 8 || right > frame_width as u64 || bottom > frame_height as u64 {
        return Err(SetupError::RoiOutsideFrame { roi: *params, frame_width, frame_height });
    }
    Ok(RoiRect { x: params.x, y: params.y, width: params.width, height: params.height })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roi_must_fit_in_frame() {
        let p = RoiParams { x: 400, y: 380, width: 480, height: 360 };
        let r = resolve_roi(&p, 1280, 1024).unwrap();
        assert_eq!(r.to_frame(r.to_roi(PointPx::new(640.0, 563.2))), PointPx::new(640.0, 563.2));
        assert!(resolve_roi(&p, 640, 480).is_err());
        assert!(resolve_roi(&RoiParams { width: 4, ..p }, 1280, 1024).is_err());
    }
}
