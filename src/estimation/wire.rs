//! A wire-angle series recorded beside the frames (camera 2 of Figure 5.9): `time_s,
//! wire_angle_deg`, the deflection `θ_wd` of the wire in its feeding plane.
//!
//! It measures the bead's heading. The tip sits `q = L·sin θ_wd` across the path (`L` the
//! stick-out, `[ekf] stick_out_mm`), so while the torch moves at `v` along heading `ψ`, the
//! bead runs at `θ = ψ + atan2(L·cos θ_wd·θ̇_wd, v)`: with the angle's rate from the series
//! (central difference over ±`half_window_s`) this is the θ measurement `measure --ekf`
//! adds to camera 1's x and y.

use std::path::Path;

use super::EstimationError;

/// The series, strictly increasing in time; angles in radians.
#[derive(Clone, Debug, PartialEq)]
pub struct WireAngles {
    times_s: Vec<f64>,
    angles_rad: Vec<f64>,
}

impl WireAngles {
    /// Reads `time_s,wire_angle_deg`.
    ///
    /// # Errors
    /// [`EstimationError`] naming the file, and the row and column where there is one.
    pub fn read(path: &Path) -> Result<WireAngles, EstimationError> {
        Self::from_table(crate::base::table::Table::open(path, "wire angles")?, path)
    }

    /// [`WireAngles::read`] from any reader; `path` only names the source in errors.
    ///
    /// # Errors
    /// As [`WireAngles::read`].
    pub fn from_reader(reader: impl std::io::Read + 'static, path: &Path) -> Result<WireAngles, EstimationError> {
        Self::from_table(crate::base::table::Table::from_reader(reader, path)?, path)
    }

    /// The series of an open table.
    fn from_table(mut table: crate::base::table::Table, path: &Path) -> Result<WireAngles, EstimationError> {
        let (Some(ct), Some(ca)) = (table.column("time_s"), table.column("wire_angle_deg")) else {
            return Err(EstimationError::WireAngleColumns { path: path.to_path_buf(), has: table.header() });
        };
        let mut out = WireAngles { times_s: Vec::new(), angles_rad: Vec::new() };
        table.for_each_row(|row| -> Result<(), EstimationError> {
            let (t, a) = (row.required(ct, "time_s")?, row.required(ca, "wire_angle_deg")?);
            use crate::base::check::{MAX_ANGLE_DEG, MAX_TIME_S};
            for (column, value, limit, what) in
                [("time_s", t, MAX_TIME_S, "seconds"), ("wire_angle_deg", a, MAX_ANGLE_DEG, "degrees")]
            {
                row.bounded(column, value, limit, what)?;
            }
            if out.times_s.last().is_some_and(|&last| t <= last) {
                return Err(EstimationError::WireAngleTime { path: path.to_path_buf(), row: row.row, time_s: t });
            }
            out.times_s.push(t);
            out.angles_rad.push(a.to_radians());
            Ok(())
        })?;
        if out.times_s.len() < 2 {
            return Err(EstimationError::TooFewWireAngles { path: path.to_path_buf() });
        }
        Ok(out)
    }

    /// A series from samples (times increasing).
    pub fn from_samples(times_s: Vec<f64>, angles_rad: Vec<f64>) -> WireAngles {
        WireAngles { times_s, angles_rad }
    }

    /// The angle at `t`, linearly interpolated; `None` outside the series.
    pub fn angle_at(&self, t: f64) -> Option<f64> {
        let (first, last) = (*self.times_s.first()?, *self.times_s.last()?);
        if !(first..=last).contains(&t) {
            return None;
        }
        let i = self.times_s.partition_point(|&s| s <= t).clamp(1, self.times_s.len() - 1);
        let (t0, t1) = (self.times_s[i - 1], self.times_s[i]);
        let a = (t - t0) / (t1 - t0);
        Some(self.angles_rad[i - 1] + (self.angles_rad[i] - self.angles_rad[i - 1]) * a)
    }

    /// The bead heading the series implies at `t` for a torch at `speed_mm_s` along
    /// `heading_rad`, with stick-out `stick_out_mm` (module docs).
    pub fn bead_heading(
        &self,
        t: f64,
        half_window_s: f64,
        speed_mm_s: f64,
        heading_rad: f64,
        stick_out_mm: f64,
    ) -> Option<f64> {
        let theta = self.angle_at(t)?;
        let (a, b) = (self.angle_at(t - half_window_s)?, self.angle_at(t + half_window_s)?);
        let rate = (b - a) / (2.0 * half_window_s);
        Some(super::wrap_pi(heading_rad + (stick_out_mm * theta.cos() * rate).atan2(speed_mm_s)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_from_a_steadily_turning_wire() {
        // θ_wd = 0.1 rad/s · t: the tip moves across at L·cos θ·0.1 mm/s.
        let times: Vec<f64> = (0..=100).map(|k| k as f64 * 0.01).collect();
        let angles: Vec<f64> = times.iter().map(|t| 0.1 * t).collect();
        let w = WireAngles::from_samples(times, angles);
        let h = w.bead_heading(0.5, 0.02, 10.0, 0.3, 50.0).unwrap();
        let expected = 0.3 + (50.0 * 0.05f64.cos() * 0.1).atan2(10.0);
        assert!((h - expected).abs() < 1e-9, "{h} vs {expected}");
        assert_eq!(w.bead_heading(0.995, 0.02, 10.0, 0.3, 50.0), None, "window leaves the series");
    }
}
