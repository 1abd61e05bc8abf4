//! Errors of the synthetic recordings.

use crate::kinematics::RobotError;

/// A robot deposition that cannot be laid out.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The arm preset is unknown, or the arm cannot follow the path.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// Several passes asked of a circular path: a layer's passes are parallel straight lines.
    #[error("a layer of {passes} passes needs a straight path, not a circle")]
    LayerNeedsLine {
        /// The passes asked for.
        passes: usize,
    },
    /// The bead centre that defines C0 lies behind the camera: a camera mounting that does
    /// not look at the bead.
    #[error("C0 (the bead centre {back_mm} mm behind the torch at t = {t_s} s) lies behind the camera")]
    C0BehindCamera {
        /// The camera's distance behind the torch along the path, mm.
        back_mm: f64,
        /// The time of the frame C0 is taken from, s.
        t_s: f64,
    },
}
