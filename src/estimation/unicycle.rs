//! The unicycle (eq. 5.8): `ẋ = v cos θ`, `ẏ = v sin θ`, `θ̇ = ω`, state `[x, y, θ]` (mm, mm,
//! rad), input `[v, ω]` (mm/s, rad/s), discretised over a step `δt`:
//! - Euler (eq. 5.9): `x_k = x_{k−1} + v δt cos θ_{k−1}`, …;
//! - second-order Runge–Kutta (eq. 5.10): the heading at mid-step, `θ_{k−1} + ω δt / 2`.
//!
//! The Jacobians `F = ∂f/∂x` and `G = ∂f/∂u` are eq. 5.11 and 5.12.

use nalgebra::{Matrix3, Matrix3x2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Which discretisation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Euler, eq. 5.9.
    Euler,
    /// Second-order Runge–Kutta, eq. 5.10.
    #[default]
    Rk2,
}

/// The heading the step's displacement is taken along.
fn step_heading(x: &Vector3<f64>, u: &Vector2<f64>, dt: f64, integrator: Integrator) -> f64 {
    match integrator {
        Integrator::Euler => x.z,
        Integrator::Rk2 => x.z + u.y * dt / 2.0,
    }
}

/// `x_k = f(x_{k−1}, u_k)` over `dt` s (θ not wrapped).
pub fn step(x: &Vector3<f64>, u: &Vector2<f64>, dt: f64, integrator: Integrator) -> Vector3<f64> {
    let h = step_heading(x, u, dt, integrator);
    Vector3::new(x.x + u.x * dt * h.cos(), x.y + u.x * dt * h.sin(), x.z + u.y * dt)
}

/// `F = ∂f/∂x` (eq. 5.11, 5.12).
pub fn state_jacobian(x: &Vector3<f64>, u: &Vector2<f64>, dt: f64, integrator: Integrator) -> Matrix3<f64> {
    let h = step_heading(x, u, dt, integrator);
    Matrix3::new(1.0, 0.0, -dt * u.x * h.sin(), 0.0, 1.0, dt * u.x * h.cos(), 0.0, 0.0, 1.0)
}

/// `G = ∂f/∂u` (eq. 5.11, 5.12).
pub fn input_jacobian(x: &Vector3<f64>, u: &Vector2<f64>, dt: f64, integrator: Integrator) -> Matrix3x2<f64> {
    let h = step_heading(x, u, dt, integrator);
    let (s, c) = h.sin_cos();
    let half = match integrator {
        Integrator::Euler => 0.0,
        Integrator::Rk2 => dt * dt * u.x / 2.0,
    };
    Matrix3x2::new(dt * c, -half * s, dt * s, half * c, 0.0, dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_state(x: &Vector3<f64>, u: &Vector2<f64>, dt: f64, i: Integrator) -> Matrix3<f64> {
        let h = 1e-6;
        let mut m = Matrix3::zeros();
        for k in 0..3 {
            let (mut a, mut b) = (*x, *x);
            a[k] += h;
            b[k] -= h;
            m.set_column(k, &((step(&a, u, dt, i) - step(&b, u, dt, i)) / (2.0 * h)));
        }
        m
    }

    fn fd_input(x: &Vector3<f64>, u: &Vector2<f64>, dt: f64, i: Integrator) -> Matrix3x2<f64> {
        let h = 1e-6;
        let mut m = Matrix3x2::zeros();
        for k in 0..2 {
            let (mut a, mut b) = (*u, *u);
            a[k] += h;
            b[k] -= h;
            m.set_column(k, &((step(x, &a, dt, i) - step(x, &b, dt, i)) / (2.0 * h)));
        }
        m
    }

    #[test]
    fn jacobians_match_finite_differences() {
        for i in [Integrator::Euler, Integrator::Rk2] {
            for (x, u, dt) in [
                (Vector3::new(10.0, -3.0, 0.4), Vector2::new(11.0, 0.3), 0.02),
                (Vector3::new(-1.0, 2.0, 3.0), Vector2::new(1.66, -2.0), 0.1),
                (Vector3::new(0.0, 0.0, -2.5), Vector2::new(16.0, 5.0), 0.5),
            ] {
                let e = (state_jacobian(&x, &u, dt, i) - fd_state(&x, &u, dt, i)).abs().max();
                assert!(e < 1e-6, "{i:?} F: {e}");
                let e = (input_jacobian(&x, &u, dt, i) - fd_input(&x, &u, dt, i)).abs().max();
                assert!(e < 1e-6, "{i:?} G: {e}");
            }
        }
    }

    #[test]
    fn euler_and_rk2_agree_as_the_step_shrinks() {
        // Over one second of a turning unicycle, the gap between the two shrinks as dt (first order).
        let x0 = Vector3::new(0.0, 0.0, 0.2);
        let u = Vector2::new(10.0, 0.8);
        let gap = |dt: f64| {
            let n = (1.0 / dt).round() as usize;
            let (mut a, mut b) = (x0, x0);
            for _ in 0..n {
                a = step(&a, &u, dt, Integrator::Euler);
                b = step(&b, &u, dt, Integrator::Rk2);
            }
            (a - b).norm()
        };
        let (g1, g2, g3) = (gap(0.1), gap(0.01), gap(0.001));
        assert!(g2 < g1 / 8.0 && g3 < g2 / 8.0, "{g1} {g2} {g3}");
        assert!(g3 < 5e-3, "{g3}");
        // For constant inputs RK2 follows the arc to second order per step: its endpoint is the circle's.
        let r = u.x / u.y;
        let exact =
            Vector3::new(r * ((0.2f64 + 0.8).sin() - 0.2f64.sin()), -r * ((0.2f64 + 0.8).cos() - 0.2f64.cos()), 1.0);
        let mut b = x0;
        for _ in 0..100 {
            b = step(&b, &u, 0.01, Integrator::Rk2);
        }
        assert!((b - exact).norm() < 1e-3, "{b} vs {exact}");
    }
}
