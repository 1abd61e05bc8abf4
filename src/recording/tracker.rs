//! The placement EKF over a recording's placed centerline (`measure --ekf`).

use crate::estimation::ekf::{Ekf, EkfParams, Measurement};
use crate::estimation::wire::WireAngles;
use crate::estimation::wrap_pi;
use crate::kinematics::placement::PlacementRow;

/// The weight of each new innovation in the running estimate of the excess placement noise
/// (about the last ten placed frames).
const EXCESS_GAIN: f64 = 0.1;

/// The smallest variance a frame's own centre uncertainty gives a measurement, mm²: (1 µm)².
const MIN_VARIANCE_MM2: f64 = 1e-6;

/// The placement EKF over a recording (`measure --ekf`): the TCP's speed and turn rate are the
/// input `u = [v, ω]`, the placed centerline point the measurement (x and y; `H` is 2×3), and
/// with a wire-angle series also the bead heading it implies ([`crate::estimation::wire`]). It
/// starts at the first placed frame, heading along the TCP; frames without a placement only
/// predict; frames without joints are skipped. Unless the config pins `Ŵ`, each placed frame's
/// x–y covariance is its centre's own uncertainty (`center_u_mm`, isotropic).
pub(crate) struct PlacementTracker<'a> {
    params: EkfParams,
    wire: Option<&'a WireAngles>,
    state: TrackerState,
}

/// What the tracker carries from frame to frame (serialisable: a resumed run carries it on).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct TrackerState {
    ekf: Option<Ekf>,
    last: Option<(f64, f64)>,
    /// Running estimate of the placement noise the frames' own uncertainty does not hold, mm².
    excess_mm2: f64,
}

impl<'a> PlacementTracker<'a> {
    pub(crate) fn new(params: &EkfParams, wire: Option<&'a WireAngles>) -> Self {
        PlacementTracker::resumed(params, wire, TrackerState::default())
    }

    /// The tracker of an interrupted run, from its saved state.
    pub(crate) fn resumed(params: &EkfParams, wire: Option<&'a WireAngles>, state: TrackerState) -> Self {
        PlacementTracker { params: params.clone(), wire, state }
    }

    /// Its state, to be saved.
    pub(crate) fn state(&self) -> &TrackerState {
        &self.state
    }

    /// Filters one frame (`speed_heading`: TCP speed in the substrate plane and heading) and
    /// writes the estimate into its row.
    pub(crate) fn push(&mut self, row: &mut PlacementRow, speed_heading: Option<(f64, f64)>) {
        let Some((v, heading)) = speed_heading else { return };
        let t = row.time_s;
        let z = match (row.valid, row.x_mm, row.y_mm) {
            (1, Some(x), Some(y)) => Some((x, y)),
            _ => None,
        };
        // Unless the config pins Ŵ, the frame's own uncertainty of its centre.
        let own_variance = match self.params.measurement_covariance {
            Some(_) => None,
            None => row.center_u_mm.filter(|u| u.is_finite()).map(|u| (u * u).max(MIN_VARIANCE_MM2)),
        };
        match (self.state.ekf.as_mut(), self.state.last) {
            (None, _) => {
                if let Some((x, y)) = z {
                    let x0 = nalgebra::Vector3::new(x, y, heading);
                    self.state.ekf = Some(match own_variance {
                        Some(v) => {
                            let theta = self.params.w_hat()[2][2];
                            let p0 = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(v, v, theta));
                            Ekf::with_covariance(x0, p0, &self.params)
                        }
                        None => Ekf::new(x0, &self.params),
                    });
                }
            }
            (Some(f), Some((t0, h0))) if t > t0 => {
                let dt = t - t0;
                let omega = wrap_pi(heading - h0) / dt;
                f.predict(&nalgebra::Vector2::new(v, omega), dt);
                // The wire's heading, over the frame interval around this frame.
                let theta =
                    self.wire.and_then(|w| w.bead_heading(t, dt.max(1e-3), v, heading, self.params.stick_out_mm));
                match z {
                    Some((x, y)) => {
                        // What the innovations show beyond the prediction's own spread: noise
                        // of the placement that no image shows (a shaking mount, joint-log
                        // timing), learnt over the last frames and added to the frame's own.
                        let spread = 0.5 * ((x - f.x.x).powi(2) + (y - f.x.y).powi(2) - f.p[(0, 0)] - f.p[(1, 1)]);
                        if spread.is_finite() {
                            self.state.excess_mm2 += EXCESS_GAIN * (spread - self.state.excess_mm2);
                        }
                        f.update(&Measurement {
                            x_mm: Some(x),
                            y_mm: Some(y),
                            theta_rad: theta,
                            xy_variance_mm2: own_variance.map(|v| v.max(self.state.excess_mm2)),
                        })
                    }
                    None => f.update(&Measurement { theta_rad: theta, ..Measurement::default() }),
                };
            }
            _ => {}
        }
        self.state.last = Some((t, heading));
        if let Some(f) = &self.state.ekf {
            row.est_x_mm = Some(f.x.x);
            row.est_y_mm = Some(f.x.y);
        }
    }
}
