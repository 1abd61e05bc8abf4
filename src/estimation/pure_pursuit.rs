//! Pure pursuit (Figure 5.11, after Corke and Coulter): the unicycle follows a goal moving
//! along the trajectory, `lookahead_mm` ahead of where the unicycle should be.
//!
//! - speed: a PI controller on the error of the goal's distance (negative when the goal is
//!   behind the heading) against `lookahead_mm`, `v = K_p·e + K_i·∫e` (never negative);
//! - heading: the pursuit curvature `κ = 2·sin α / d` towards the goal at distance `d` and
//!   bearing `α = atan2(g_y − y, g_x − x) − θ`, so `ω = v·κ`: a proportional controller on the
//!   heading error with the gain `2v/d`, which follows a circle through the goal without a
//!   steady heading error.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::wrap_pi;

/// The pursuit gains of the simulation (fixed: the config has no table for them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PursuitParams {
    /// Proportional gain of the speed, 1/s.
    pub speed_kp: f64,
    /// Integral gain of the speed, 1/s².
    pub speed_ki: f64,
    /// Distance to keep behind the goal, mm.
    pub lookahead_mm: f64,
}

impl Default for PursuitParams {
    fn default() -> Self {
        PursuitParams { speed_kp: 4.0, speed_ki: 4.0, lookahead_mm: 5.0 }
    }
}

/// The controller's memory (the speed integral).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PurePursuit {
    params: PursuitParams,
    integral: f64,
}

impl PurePursuit {
    /// A controller starting at rest.
    pub fn new(params: &PursuitParams) -> Self {
        PurePursuit { params: params.clone(), integral: 0.0 }
    }

    /// A controller already moving at `speed_mm_s` (its integral preset so that a goal at the
    /// set distance keeps that speed): a bumpless start behind a goal that is already moving.
    pub fn moving_at(params: &PursuitParams, speed_mm_s: f64) -> Self {
        let integral = if params.speed_ki > 0.0 { speed_mm_s / params.speed_ki } else { 0.0 };
        PurePursuit { params: params.clone(), integral }
    }

    /// `u = [v, ω]` that drives `state` towards `goal` (mm), `lookahead_mm` behind it, over
    /// the next `dt` s.
    pub fn control(&mut self, state: &Vector3<f64>, goal: &Vector2<f64>, dt: f64) -> Vector2<f64> {
        self.control_behind(state, goal, self.params.lookahead_mm, dt)
    }

    /// [`PurePursuit::control`] keeping `behind_mm` behind the goal (when the goal's lead over
    /// the point to follow is known, e.g. on a curve where it differs from `lookahead_mm`).
    pub fn control_behind(
        &mut self,
        state: &Vector3<f64>,
        goal: &Vector2<f64>,
        behind_mm: f64,
        dt: f64,
    ) -> Vector2<f64> {
        let d = goal - Vector2::new(state.x, state.y);
        let dist = d.norm();
        // The distance, signed by whether the goal is ahead of the heading (so a goal behind
        // slows the unicycle instead of speeding it up).
        let along = d.x * state.z.cos() + d.y * state.z.sin();
        let e = dist.copysign(along) - behind_mm;
        self.integral += e * dt;
        let v = (self.params.speed_kp * e + self.params.speed_ki * self.integral).max(0.0);
        let omega = if dist > 1e-9 {
            let alpha = wrap_pi(d.y.atan2(d.x) - state.z);
            v * 2.0 * alpha.sin() / dist
        } else {
            0.0
        };
        Vector2::new(v, omega)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::unicycle::{step, Integrator};

    fn pursue(goal_at: impl Fn(f64) -> Vector2<f64>, x0: Vector3<f64>, speed: f64) -> Vec<Vector3<f64>> {
        let mut pp = PurePursuit::moving_at(&PursuitParams::default(), speed);
        let mut x = x0;
        let dt = 1.0 / 55.0;
        (0..1000)
            .map(|k| {
                let u = pp.control(&x, &goal_at(k as f64 * dt), dt);
                x = step(&x, &u, dt, Integrator::Rk2);
                x
            })
            .collect()
    }

    #[test]
    fn settles_behind_a_goal_on_a_line() {
        let xs = pursue(|t| Vector2::new(11.0 * t, 0.0), Vector3::new(-3.0, -2.0, 0.3), 11.0);
        let dt = 1.0 / 55.0;
        let last = xs[999];
        let goal = 11.0 * 999.0 * dt;
        assert!((goal - last.x - 5.0).abs() < 0.3 && last.y.abs() < 0.05, "{last}");
    }

    #[test]
    fn follows_a_circle_through_the_goal_without_lateral_bias() {
        // The goal runs around a 50 mm circle at 11 mm/s; the follower should stay on the circle.
        let r = 50.0;
        let goal = |t: f64| {
            let a = 11.0 * t / r;
            Vector2::new(r * a.sin(), r - r * a.cos())
        };
        let xs = pursue(goal, Vector3::new(-5.0, 0.0, 0.0), 11.0);
        for x in &xs[500..] {
            let off = (Vector2::new(x.x, x.y - r).norm() - r).abs();
            assert!(off < 0.02, "{off} mm off the circle");
        }
    }
}
