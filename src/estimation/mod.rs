//! Bead placement estimation (sections 4.3, 5.1.4, 6.4, 7.4): the unicycle model of the bead
//! placement, an extended Kalman filter over it, pure pursuit of the wire tip, and the
//! two-camera simulation of a deposition with an independent wire feeder.
//!
//! - [`unicycle`]: eq. 5.8, its Euler (5.9) and RK2 (5.10) discretisations and their
//!   Jacobians (5.11, 5.12);
//! - [`ekf`]: prediction and update (eq. 4.35 to 4.48), asynchronous, partial measurements;
//! - [`pure_pursuit`]: the unicycle following a moving goal (Figure 5.11);
//! - [`simulation`]: the KR90 R2700 depositing along a line or a circle, camera 1 seeing the
//!   bead, camera 2 the wire (Figures 5.9, 6.12).
//!
//! Units: mm, rad, s throughout; the covariances `V̂` (per step) and `Ŵ` in mm² and rad².

pub mod ekf;
mod error;
pub mod observations;
pub mod pure_pursuit;
pub mod simulation;
pub mod unicycle;
pub mod wire;

pub use error::{CovarianceError, EstimationError, SimulationError};

/// Wraps an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r - two_pi
    } else {
        r
    }
}
