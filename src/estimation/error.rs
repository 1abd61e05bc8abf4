//! Errors of the estimation layer: an observation or wire-angle table that cannot be used, a
//! covariance that is not one, a simulation the arm or the cameras cannot follow.

use std::path::PathBuf;

use crate::base::table::TableError;
use crate::kinematics::RobotError;

/// Why the estimation layer cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum EstimationError {
    /// The file, a row or a cell of an input table.
    #[error(transparent)]
    Table(#[from] TableError),
    /// `OBS.csv` without some of its columns.
    #[error("{path}: missing column(s) {} (needs {})", .missing.join(", "), super::observations::OBS_COLUMNS.join(","))]
    ObservationColumns {
        /// The file.
        path: PathBuf,
        /// The columns not found.
        missing: Vec<&'static str>,
    },
    /// The first observation, which initialises the filter, lacks a measurement component.
    #[error("{path}, row 1: the first row initialises the filter and needs z_x_mm, z_y_mm and z_theta_rad")]
    FirstObservationIncomplete {
        /// The file.
        path: PathBuf,
    },
    /// An observation time not after the one before.
    #[error("{path}, row {row}: t_s = {t_s} does not increase (row {previous_row} has {previous_t_s})")]
    ObservationTime {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Its time, s.
        t_s: f64,
        /// The row before.
        previous_row: usize,
        /// Its time, s.
        previous_t_s: f64,
    },
    /// `OBS.csv` with a header only.
    #[error("{path}: no rows")]
    NoObservations {
        /// The file.
        path: PathBuf,
    },
    /// A wire-angle series without its columns.
    #[error("{path}: needs columns time_s,wire_angle_deg, has {has:?}")]
    WireAngleColumns {
        /// The file.
        path: PathBuf,
        /// The header as written.
        has: Vec<String>,
    },
    /// A wire-angle time not after the one before.
    #[error("{path}, row {row}: time_s = {time_s} does not increase")]
    WireAngleTime {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// Its time, s.
        time_s: f64,
    },
    /// A wire-angle series of fewer than two samples.
    #[error("{path}: needs at least two rows")]
    TooFewWireAngles {
        /// The file.
        path: PathBuf,
    },
}

/// Why a 3×3 matrix cannot be a covariance (`[ekf]` `V̂` or `Ŵ`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CovarianceError {
    /// A NaN or infinite entry.
    #[error("has a non-finite entry")]
    NonFinite,
    /// `M ≠ Mᵀ` beyond rounding.
    #[error("is not symmetric")]
    NotSymmetric,
    /// No Cholesky factor: some direction has zero or negative variance.
    #[error("is not positive definite")]
    NotPositiveDefinite,
}

/// A simulation that cannot run to the end of its path.
#[derive(Debug, thiserror::Error)]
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
