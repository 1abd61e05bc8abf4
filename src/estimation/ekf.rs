//! The extended Kalman filter over the unicycle (eq. 4.35 to 4.48), asynchronous
//! (section 4.3.1): a step without a measurement only predicts; a step with some components
//! updates with the rows of `H = I` it has (e.g. the 2×3 `H` of an x–y measurement).
//!
//! - prediction: `x̂ = f(x, u)`, `P̂ = F·P·Fᵀ + V̂`;
//! - update: `K = P̂Hᵀ(HP̂Hᵀ + Ŵ_H)⁻¹`, `x = x̂ + K(z − Hx̂)`, `P = P̂ − KHP̂`, with θ
//!   innovations wrapped to (−π, π].
//!
//! `V̂` is the covariance added per prediction step; both in mm² and rad².

use nalgebra::{DMatrix, DVector, Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::unicycle::{state_jacobian, step, Integrator};
use super::{wrap_pi, CovarianceError};
use crate::base::check::Invalid;

/// The `[ekf]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EkfParams {
    /// `V̂`, the process covariance added per step (eq. 5.13), rows of a 3×3 matrix in mm², mm·rad, rad².
    pub process_covariance: [[f64; 3]; 3],
    /// `Ŵ`, the measurement covariance (eq. 5.14), same units, when the config pins it. Unset,
    /// `measure --ekf` takes each frame's x–y covariance from its centre's uncertainty
    /// ([`Measurement::xy_variance_mm2`]) and the θ variance of
    /// [`DISSERTATION_MEASUREMENT_COVARIANCE`]; the simulation and `beadscope ekf` use that
    /// matrix whole.
    pub measurement_covariance: Option<[[f64; 3]; 3]>,
    /// Discretisation of the unicycle.
    pub integrator: Integrator,
    /// Wire stick-out, mm: turns a wire-angle series into heading measurements (`measure --ekf --wire-angle`).
    pub stick_out_mm: f64,
}

impl EkfParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let pinned = self.measurement_covariance.iter().map(|m| ("measurement_covariance", m));
        for (key, m) in std::iter::once(("process_covariance", &self.process_covariance)).chain(pinned) {
            check_covariance(m).map_err(|reason| Invalid::new(key, format!("{m:?}"), &reason.to_string()))?;
        }
        Ok(())
    }

    /// `Ŵ`: the pinned matrix, or the dissertation's.
    pub fn w_hat(&self) -> [[f64; 3]; 3] {
        self.measurement_covariance.unwrap_or(DISSERTATION_MEASUREMENT_COVARIANCE)
    }
}

/// The dissertation's `Ŵ = diag(0.21², 0.21², 0.0436²)` (eq. 5.14), mm² and rad².
pub const DISSERTATION_MEASUREMENT_COVARIANCE: [[f64; 3]; 3] =
    [[0.0441, 0.0, 0.0], [0.0, 0.0441, 0.0], [0.0, 0.0, 0.00190096]];

impl Default for EkfParams {
    fn default() -> Self {
        EkfParams {
            // 0.087², 0.087², 0.0436² and 0.21², 0.21², 0.0436², written out as the config does.
            process_covariance: diag(0.007569, 0.007569, 0.00190096),
            measurement_covariance: None,
            integrator: Integrator::Rk2,
            stick_out_mm: 50.0,
        }
    }
}

fn diag(a: f64, b: f64, c: f64) -> [[f64; 3]; 3] {
    [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]]
}

/// Checks that `m` can be a covariance: finite, symmetric (to rounding), positive definite.
///
/// # Errors
/// The first [`CovarianceError`] that applies.
pub fn check_covariance(m: &[[f64; 3]; 3]) -> Result<(), CovarianceError> {
    if !m.iter().flatten().all(|v| v.is_finite()) {
        return Err(CovarianceError::NonFinite);
    }
    let mat = Matrix3::from_fn(|r, c| m[r][c]);
    if (mat - mat.transpose()).abs().max() > 1e-12 * mat.abs().max().max(1.0) {
        return Err(CovarianceError::NotSymmetric);
    }
    if mat.cholesky().is_none() {
        return Err(CovarianceError::NotPositiveDefinite);
    }
    Ok(())
}

/// A measurement: any of x (mm), y (mm), θ (rad).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurement {
    /// x, mm.
    pub x_mm: Option<f64>,
    /// y, mm.
    pub y_mm: Option<f64>,
    /// θ, rad.
    pub theta_rad: Option<f64>,
    /// This measurement's own variance of x and of y (isotropic, uncorrelated with θ), mm²;
    /// `None` takes `Ŵ`'s x–y block.
    pub xy_variance_mm2: Option<f64>,
}

impl Measurement {
    fn components(&self) -> Vec<(usize, f64)> {
        [self.x_mm, self.y_mm, self.theta_rad].iter().enumerate().filter_map(|(i, v)| v.map(|v| (i, v))).collect()
    }
}

/// The filter's state (serialisable: a resumed run carries it on).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ekf {
    /// State `[x, y, θ]`, mm, mm, rad.
    #[serde(with = "vector3")]
    pub x: Vector3<f64>,
    /// Covariance `P`.
    #[serde(with = "matrix3")]
    pub p: Matrix3<f64>,
    #[serde(with = "matrix3")]
    v_hat: Matrix3<f64>,
    #[serde(with = "matrix3")]
    w_hat: Matrix3<f64>,
    integrator: Integrator,
}

/// A 3-vector as `[x, y, z]`.
mod vector3 {
    use nalgebra::Vector3;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Vector3<f64>, s: S) -> Result<S::Ok, S::Error> {
        [v.x, v.y, v.z].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vector3<f64>, D::Error> {
        let [x, y, z] = <[f64; 3]>::deserialize(d)?;
        Ok(Vector3::new(x, y, z))
    }
}

/// A 3×3 matrix as its rows.
mod matrix3 {
    use nalgebra::Matrix3;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(m: &Matrix3<f64>, s: S) -> Result<S::Ok, S::Error> {
        let rows: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
        rows.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Matrix3<f64>, D::Error> {
        let rows = <[[f64; 3]; 3]>::deserialize(d)?;
        Ok(Matrix3::from_fn(|r, c| rows[r][c]))
    }
}

impl Ekf {
    /// Starts at `x0` with `P = Ŵ` (the first measurement's own uncertainty).
    pub fn new(x0: Vector3<f64>, params: &EkfParams) -> Ekf {
        let w = params.w_hat();
        Ekf::with_covariance(x0, Matrix3::from_fn(|r, c| w[r][c]), params)
    }

    /// Starts at `x0` with covariance `p0`.
    pub fn with_covariance(x0: Vector3<f64>, p0: Matrix3<f64>, params: &EkfParams) -> Ekf {
        let w = params.w_hat();
        let w_hat = Matrix3::from_fn(|r, c| w[r][c]);
        Ekf {
            x: Vector3::new(x0.x, x0.y, wrap_pi(x0.z)),
            p: p0,
            v_hat: Matrix3::from_fn(|r, c| params.process_covariance[r][c]),
            w_hat,
            integrator: params.integrator,
        }
    }

    /// Prediction over `dt` s with input `u = [v, ω]` (mm/s, rad/s).
    pub fn predict(&mut self, u: &Vector2<f64>, dt: f64) {
        let f = state_jacobian(&self.x, u, dt, self.integrator);
        let mut x = step(&self.x, u, dt, self.integrator);
        x.z = wrap_pi(x.z);
        self.x = x;
        self.p = f * self.p * f.transpose() + self.v_hat;
    }

    /// `Ŵ` for `z`: with its own x–y variance, that in place of `Ŵ`'s x–y block (isotropic,
    /// uncorrelated with θ).
    fn measurement_covariance(&self, z: &Measurement) -> Matrix3<f64> {
        let mut w = self.w_hat;
        if let Some(v) = z.xy_variance_mm2 {
            w.fixed_view_mut::<2, 3>(0, 0).fill(0.0);
            w.fixed_view_mut::<3, 2>(0, 0).fill(0.0);
            w[(0, 0)] = v;
            w[(1, 1)] = v;
        }
        w
    }

    /// Update with the components `z` has; none: nothing changes. Returns false (and leaves the
    /// state alone) if the innovation covariance cannot be inverted.
    pub fn update(&mut self, z: &Measurement) -> bool {
        let comps = z.components();
        if comps.is_empty() {
            return true;
        }
        let m = comps.len();
        let h = DMatrix::from_fn(m, 3, |r, c| if comps[r].0 == c { 1.0 } else { 0.0 });
        let p = DMatrix::from_fn(3, 3, |r, c| self.p[(r, c)]);
        let w_full = self.measurement_covariance(z);
        let w = DMatrix::from_fn(m, m, |r, c| w_full[(comps[r].0, comps[c].0)]);
        let innovation = DVector::from_fn(m, |r, _| {
            let (i, v) = comps[r];
            let d = v - self.x[i];
            if i == 2 {
                wrap_pi(d)
            } else {
                d
            }
        });
        let s = &h * &p * h.transpose() + w;
        let Some(s_inv) = s.try_inverse() else { return false };
        let k = &p * h.transpose() * s_inv;
        let dx = &k * innovation;
        self.x += Vector3::new(dx[0], dx[1], dx[2]);
        self.x.z = wrap_pi(self.x.z);
        let p_new = &p - &k * &h * &p;
        self.p = Matrix3::from_fn(|r, c| p_new[(r, c)]);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two steps worked by hand with diagonal covariances, no rotation coupling (θ = 0, the
    /// Euler step along x): every number below follows from the formulas in the module docs.
    #[test]
    fn a_hand_computable_two_step_case() {
        let params = EkfParams {
            process_covariance: diag(0.5, 0.5, 0.1),
            measurement_covariance: Some(diag(1.0, 1.0, 0.2)),
            integrator: Integrator::Euler,
            ..EkfParams::default()
        };
        let mut f = Ekf::new(Vector3::new(0.0, 0.0, 0.0), &params);
        // Step 1: v = 10 mm/s, ω = 0, dt = 1 s. x̂ = (10, 0, 0). F = [[1,0,0],[0,1,10],[0,0,1]].
        f.predict(&Vector2::new(10.0, 0.0), 1.0);
        assert!((f.x - Vector3::new(10.0, 0.0, 0.0)).norm() < 1e-12);
        // P̂ = F·diag(1,1,0.2)·Fᵀ + diag(0.5,0.5,0.1): P̂yy = 1 + 100·0.2 + 0.5 = 21.5,
        // P̂yθ = 10·0.2 = 2, P̂θθ = 0.3, P̂xx = 1.5.
        assert!((f.p[(0, 0)] - 1.5).abs() < 1e-12 && (f.p[(1, 1)] - 21.5).abs() < 1e-12);
        assert!((f.p[(1, 2)] - 2.0).abs() < 1e-12 && (f.p[(2, 2)] - 0.3).abs() < 1e-12);
        // Update with x only (1×3 H): z = 11. K = P̂[:,0] / (1.5 + 1) = (0.6, 0, 0).
        f.update(&Measurement { x_mm: Some(11.0), ..Default::default() });
        assert!((f.x.x - 10.6).abs() < 1e-12 && f.x.y.abs() < 1e-12);
        assert!((f.p[(0, 0)] - 0.6).abs() < 1e-12, "P_xx = 1.5 − 0.6·1.5");
        // Step 2: only a prediction (no measurement), then y and θ together.
        f.predict(&Vector2::new(0.0, 0.0), 1.0);
        f.update(&Measurement::default());
        // With v = 0: F = I, P̂ = P + V̂: P̂yy = 22, P̂yθ = 2, P̂θθ = 0.4.
        assert!((f.p[(1, 1)] - 22.0).abs() < 1e-12 && (f.p[(2, 2)] - 0.4).abs() < 1e-12);
        f.update(&Measurement { y_mm: Some(1.0), theta_rad: Some(0.1), ..Default::default() });
        // S = [[23, 2], [2, 0.6]], det = 9.8; S⁻¹ = [[0.6, −2], [−2, 23]] / 9.8.
        // K = [[P̂yy, P̂yθ], [P̂θy, P̂θθ]]·S⁻¹ for rows y, θ; innovation (1, 0.1).
        let (a, b, d) = (22.0, 2.0, 0.4);
        let si = [[0.6 / 9.8, -2.0 / 9.8], [-2.0 / 9.8, 23.0 / 9.8]];
        let k = [
            [a * si[0][0] + b * si[1][0], a * si[0][1] + b * si[1][1]],
            [b * si[0][0] + d * si[1][0], b * si[0][1] + d * si[1][1]],
        ];
        let y = k[0][0] * 1.0 + k[0][1] * 0.1;
        let t = k[1][0] * 1.0 + k[1][1] * 0.1;
        assert!((f.x.y - y).abs() < 1e-12 && (f.x.z - t).abs() < 1e-12, "{} {}", f.x.y, f.x.z);
        assert!((f.x.x - 10.6).abs() < 1e-12, "x is uncorrelated with y and θ");
    }

    /// A measurement's own x–y variance replaces `Ŵ`'s block: a precise one pulls the state
    /// almost onto it, an imprecise one barely moves it; θ keeps `Ŵ`.
    #[test]
    fn own_xy_variance_weighs_the_update() {
        let params = EkfParams { measurement_covariance: Some(diag(1.0, 1.0, 0.2)), ..EkfParams::default() };
        let p0 = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.2));
        let update = |v: f64| {
            let mut f = Ekf::with_covariance(Vector3::zeros(), p0, &params);
            f.update(&Measurement {
                x_mm: Some(1.0),
                theta_rad: Some(0.1),
                xy_variance_mm2: Some(v),
                ..Default::default()
            });
            f.x
        };
        // K_x = P_xx / (P_xx + v); θ: 0.2 / (0.2 + 0.2) = 0.5 whatever v.
        for v in [1e-4, 1.0, 1e4] {
            let x = update(v);
            assert!((x.x - 1.0 / (1.0 + v)).abs() < 1e-12, "{v}: {}", x.x);
            assert!((x.z - 0.05).abs() < 1e-12, "{v}: {}", x.z);
        }
    }

    #[test]
    fn theta_innovations_wrap_across_pi() {
        let params = EkfParams::default();
        let mut f = Ekf::new(Vector3::new(0.0, 0.0, 3.1), &params);
        // A measurement at −3.1 rad is 0.083 rad away, not 6.2.
        f.update(&Measurement { theta_rad: Some(-3.1), ..Default::default() });
        assert!(f.x.z.abs() > 3.1 - 1e-9, "{}", f.x.z);
        assert!((f.x.z.abs() - std::f64::consts::PI).abs() < 0.05, "{}", f.x.z);
    }

    #[test]
    fn covariances_are_checked() {
        assert!(check_covariance(&EkfParams::default().process_covariance).is_ok());
        assert!(check_covariance(&DISSERTATION_MEASUREMENT_COVARIANCE).is_ok());
        assert_eq!(check_covariance(&diag(1.0, -1.0, 1.0)), Err(CovarianceError::NotPositiveDefinite));
        assert_eq!(
            check_covariance(&[[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            Err(CovarianceError::NotSymmetric)
        );
        assert_eq!(check_covariance(&diag(1.0, f64::NAN, 1.0)), Err(CovarianceError::NonFinite));
    }
}
