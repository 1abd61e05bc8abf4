//! Errors of the estimation layer's simulation.

use crate::kinematics::RobotError;

/// A simulation that cannot run to the end of its path.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    /// The arm model cannot be built or evaluated, or cannot follow the path.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// Camera 1 does not see the bead (a point projects behind it or off the substrate).
    #[error("step {step} (t = {t_s} s): camera 1 does not see the bead")]
    Camera1Blind {
        /// 0-based step.
        step: usize,
        /// Its time, s.
        t_s: f64,
    },
    /// Camera 2 does not see the wire's visible end.
    #[error("step {step} (t = {t_s} s): camera 2 does not see the wire")]
    Camera2Blind {
        /// 0-based step.
        step: usize,
        /// Its time, s.
        t_s: f64,
    },
}
