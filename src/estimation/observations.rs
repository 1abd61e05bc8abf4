//! The `beadscope ekf` contract: `OBS.csv` in, `EST.csv` out.
//!
//! `OBS.csv`: `t_s,v_mm_s,omega_rad_s,z_x_mm,z_y_mm,z_theta_rad`; an empty z cell means no
//! measurement of that component. Row 0 initialises `x = z₀`, `P = Ŵ` (all three z needed);
//! each later row k predicts from row k−1 over `dt = t_k − t_{k−1}` with row k's `v, ω`, then
//! updates with row k's z. `EST.csv`: `t_s,x_mm,y_mm,theta_rad,p_xx,p_yy,p_tt`.

use std::path::Path;

use nalgebra::{Vector2, Vector3};
use serde::Serialize;

use super::ekf::{Ekf, EkfParams, Measurement};
use super::EstimationError;

/// One `OBS.csv` row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Time, s.
    pub t_s: f64,
    /// Speed input, mm/s.
    pub v_mm_s: f64,
    /// Turn rate input, rad/s.
    pub omega_rad_s: f64,
    /// What was measured.
    pub z: Measurement,
}

/// One `EST.csv` row.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// Time, s.
    pub t_s: f64,
    /// x, mm.
    pub x_mm: f64,
    /// y, mm.
    pub y_mm: f64,
    /// θ, rad in (−π, π].
    pub theta_rad: f64,
    /// `P[0][0]`, mm².
    pub p_xx: f64,
    /// `P[1][1]`, mm².
    pub p_yy: f64,
    /// `P[2][2]`, rad².
    pub p_tt: f64,
}

/// The columns of `OBS.csv`.
pub const OBS_COLUMNS: [&str; 6] = ["t_s", "v_mm_s", "omega_rad_s", "z_x_mm", "z_y_mm", "z_theta_rad"];

/// Reads `OBS.csv`.
///
/// # Errors
/// [`EstimationError`] naming the file, and the row (1-based, the header not counted) and
/// column: missing columns, a cell that is not a number (NaN included), an empty time or
/// input, a time that does not increase, a first row without all three measurements.
pub fn read_observations(path: &Path) -> Result<Vec<Observation>, EstimationError> {
    observations_of(crate::base::table::Table::open(path, "observations")?, path)
}

/// [`read_observations`] from any reader; `path` only names the source in errors.
///
/// # Errors
/// As [`read_observations`].
pub fn read_observations_from(
    reader: impl std::io::Read + 'static,
    path: &Path,
) -> Result<Vec<Observation>, EstimationError> {
    observations_of(crate::base::table::Table::from_reader(reader, path)?, path)
}

/// The observations of an open `OBS.csv` table.
fn observations_of(mut table: crate::base::table::Table, path: &Path) -> Result<Vec<Observation>, EstimationError> {
    let missing: Vec<&'static str> = OBS_COLUMNS.iter().copied().filter(|c| table.column(c).is_none()).collect();
    if !missing.is_empty() {
        return Err(EstimationError::ObservationColumns { path: path.to_path_buf(), missing });
    }
    let cols: Vec<usize> = OBS_COLUMNS.iter().map(|c| table.column(c).unwrap_or(0)).collect();
    let mut out: Vec<Observation> = Vec::new();
    table.for_each_row(|row| -> Result<(), EstimationError> {
        let cell = |i: usize| row.number(cols[i], OBS_COLUMNS[i]);
        let required = |i: usize| row.required(cols[i], OBS_COLUMNS[i]);
        let t = required(0)?;
        let first = row.row == 1;
        let (v, w) =
            if first { (cell(1)?.unwrap_or(0.0), cell(2)?.unwrap_or(0.0)) } else { (required(1)?, required(2)?) };
        let z = Measurement { x_mm: cell(3)?, y_mm: cell(4)?, theta_rad: cell(5)?, xy_variance_mm2: None };
        if first && (z.x_mm.is_none() || z.y_mm.is_none() || z.theta_rad.is_none()) {
            return Err(EstimationError::FirstObservationIncomplete { path: path.to_path_buf() });
        }
        if let Some(prev) = out.last() {
            if t <= prev.t_s {
                return Err(EstimationError::ObservationTime {
                    path: path.to_path_buf(),
                    row: row.row,
                    t_s: t,
                    previous_row: row.row - 1,
                    previous_t_s: prev.t_s,
                });
            }
        }
        use crate::base::check::{MAX_ANGLE_DEG, MAX_LENGTH_MM, MAX_SPEED_MM_S, MAX_TIME_S};
        let max_rad = MAX_ANGLE_DEG.to_radians();
        let bounds = [
            (0, Some(t), MAX_TIME_S, "seconds"),
            (1, Some(v), MAX_SPEED_MM_S, "mm/s"),
            (2, Some(w), max_rad, "rad/s"),
            (3, z.x_mm, MAX_LENGTH_MM, "mm"),
            (4, z.y_mm, MAX_LENGTH_MM, "mm"),
            (5, z.theta_rad, max_rad, "rad"),
        ];
        for (i, value, limit, what) in bounds {
            if let Some(value) = value {
                row.bounded(OBS_COLUMNS[i], value, limit, what)?;
            }
        }
        out.push(Observation { t_s: t, v_mm_s: v, omega_rad_s: w, z });
        Ok(())
    })?;
    if out.is_empty() {
        return Err(EstimationError::NoObservations { path: path.to_path_buf() });
    }
    Ok(out)
}

/// Runs the filter over `obs` (as the module docs say).
pub fn filter_observations(obs: &[Observation], params: &EkfParams) -> Vec<Estimate> {
    let mut out = Vec::with_capacity(obs.len());
    let Some(first) = obs.first() else { return out };
    let z0 = Vector3::new(first.z.x_mm.unwrap_or(0.0), first.z.y_mm.unwrap_or(0.0), first.z.theta_rad.unwrap_or(0.0));
    let mut f = Ekf::new(z0, params);
    let emit = |f: &Ekf, t: f64| Estimate {
        t_s: t,
        x_mm: f.x.x,
        y_mm: f.x.y,
        theta_rad: f.x.z,
        p_xx: f.p[(0, 0)],
        p_yy: f.p[(1, 1)],
        p_tt: f.p[(2, 2)],
    };
    out.push(emit(&f, first.t_s));
    for w in obs.windows(2) {
        let (prev, cur) = (&w[0], &w[1]);
        f.predict(&Vector2::new(cur.v_mm_s, cur.omega_rad_s), cur.t_s - prev.t_s);
        f.update(&cur.z);
        out.push(emit(&f, cur.t_s));
    }
    out
}
