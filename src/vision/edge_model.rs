//! The edge model of step 9: where the bead's toe lies in the profile across an edge.
//!
//! The true edge is the bead's toe, where the bead meets the substrate. In the sharp image the
//! profile across the edge, `x` px towards the bead interior, is the outside level `a` until
//! the toe `x₀` and the bead's brightness beyond it, expanded in powers of the distance from
//! the toe `t = x − x₀`:
//!
//! `B(t) = b₀ + b_c·√t·(1 − t/4h) + b₁·t` (t ≥ 0),
//!
//! which holds a flat bead (a step `b₀`, a sloped plateau `b₁`) and a rounded one whose
//! brightness rises from the toe like a cap `√(1 − r²)` seen from above:
//! `√(1 − (1 − t/h)²) = √(2t/h)·(1 − t/4h − …)`, `h` the half width (the distance from the
//! edge to C0). The cap's curvature is tied to its rise, so that one level `b_c` says how
//! rounded the bead is; a free curvature would let the fit trade it against the blur and the
//! toe. The optics and the pipeline's smoothing blur `B` with a Gaussian of σ:
//!
//! `I(x) = a + b₀·Φ(z) + b_c·(σ^½·F½(z) − σ^{3/2}·F₃⁄₂(z)/4h) + b₁·σ·F₁(z)`, `z = (x − x₀)/σ`,
//! `Fₚ(z) = ∫₀^∞ τᵖ·φ(z − τ) dτ`
//!
//! (`F₀ = Φ`, `F₁ = z·Φ + φ`; `F½` and `F₃⁄₂` are tabulated). A profile shorter than
//! [`PlateauTerms::Short`]'s leaves the slope `b₁` out. [`fit_toe`] fits `x₀` and `σ`
//! by a grid search refined twice, the levels `a, bₚ` by linear least squares at each trial
//! (variable projection, Householder QR). The toe's standard uncertainty is
//! `u(x₀)² = s²·[(JᵀJ)⁻¹]ₓ₀ₓ₀ · (1 + r₁)/(1 − r₁)`: `J` the Jacobian in every parameter at the
//! fit, `s²` the residual variance, `r₁` the residuals' lag-1 autocorrelation (a misfit leaves
//! smooth residuals and widens it). The profile it is given is the mean of many profiles along the
//! edge, so its noise is small.
//!
//! The gradient maximum of a flat bead's blurred step is its toe; for a rounded bead it lies
//! inside the toe, by up to σ and more; the fitted toe does not.
//!
//! Between the two, [`gradient_offset`] sizes the gradient maximum's first departure from the
//! toe without a fit: a step `S` onto a plateau of slope `b` (`B(t) = S + b·t`), blurred by
//! σ, has the derivative `S·φ_σ(x − x₀) + b·Φ((x − x₀)/σ)`, whose maximum lies exactly
//! `σ²·b/S` inside the toe. The levels are read from the mean profile across the edge (the
//! plateau a quadratic over the bead's interior, its slope taken at the edge), and σ from the
//! profile's rise over the gradient maximum: `I(1) − I(−1) = S·(2Φ(1/σ) − 1) + b`. On a long
//! plateau of a bead that rises from its toe like a cap, the toe model's levels are fitted
//! with that σ and the toe placed where they put the model's own gradient maximum at the
//! profile's (`rounded_offset`).

use std::sync::OnceLock;

use crate::base::special::{blurred_step, normal_density};
use crate::base::stats::correlation_inflation;

/// Table range of `Fₚ`: `|z| ≤ TABLE_Z`; beyond, 0 (outside) or the asymptote (inside).
const TABLE_Z: f64 = 8.0;
/// Table spacing in `z`.
const TABLE_STEP: f64 = 0.005;
/// Quadrature nodes of each table entry: the integrands, taken in `s = √τ`, are even and
/// smooth in `s`, so the midpoint rule is exact to rounding with few nodes (32 match 320
/// within 1e-12, a test holds it).
const TABLE_NODES: usize = 32;
/// The blur searched, σ px (the pipeline's own smoothing is about 1 px): least, most, coarse step.
const SIGMA_RANGE_PX: (f64, f64, f64) = (0.8, 4.8, 0.4);
/// The toe searched, px from the located edge point, towards the interior: least, most,
/// coarse step. A rounded bead's toe lies outside its gradient maximum.
const TOE_RANGE_PX: (f64, f64, f64) = (-4.5, 1.5, 0.25);

/// The terms of the bead's brightness `B(t)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlateauTerms {
    /// Step, cap and slope: a long profile inside the edge.
    Full,
    /// Step and cap: a short one (a narrow bead in few pixels), too short to tell a slope
    /// from the rounding.
    Short,
}

impl PlateauTerms {
    /// Model columns, the outside level included.
    fn columns(self) -> usize {
        match self {
            PlateauTerms::Full => 4,
            PlateauTerms::Short => 3,
        }
    }
}

/// `F₀, F½, F₁, F₃⁄₂` and [`ridge_kernel`]'s `K` on `z = −TABLE_Z … TABLE_Z`, one entry per
/// node (one lookup for all the columns of a row).
struct Tables {
    nodes: Vec<[f64; 5]>,
}

fn tables() -> &'static Tables {
    static TABLES: OnceLock<Tables> = OnceLock::new();
    TABLES.get_or_init(|| {
        let n = (2.0 * TABLE_Z / TABLE_STEP).round() as usize + 1;
        let nodes = (0..n)
            .map(|i| {
                let z = -TABLE_Z + i as f64 * TABLE_STEP;
                [
                    blurred_step(z),
                    quadrature(0.5, z, TABLE_NODES),
                    f_one(z),
                    quadrature(1.5, z, TABLE_NODES),
                    ridge_quadrature(z, TABLE_NODES),
                ]
            })
            .collect();
        Tables { nodes }
    })
}

/// `F₁(z) = z·Φ(z) + φ(z)`.
fn f_one(z: f64) -> f64 {
    z * blurred_step(z) + normal_density(z)
}

/// The table's row at `z` (`|z| < TABLE_Z`), interpolated between its nodes.
fn table_row(z: f64) -> [f64; 5] {
    let nodes = &tables().nodes;
    let f = (z + TABLE_Z) / TABLE_STEP;
    let i = (f as usize).min(nodes.len() - 2);
    let a = f - i as f64;
    let (lo, hi) = (nodes[i], nodes[i + 1]);
    std::array::from_fn(|k| lo[k] * (1.0 - a) + hi[k] * a)
}

/// `[F₀, F½, F₁, F₃⁄₂](z)`: 0 below the table, the asymptotes above it, else interpolated.
fn f_all(z: f64) -> [f64; 4] {
    if z <= -TABLE_Z {
        return [0.0; 4];
    }
    if z >= TABLE_Z {
        // E[(z − X)ᵖ] for X ~ N(0, 1), to second order.
        let root = z.sqrt();
        let inv = 1.0 / (z * z);
        return [1.0, root * (1.0 - 0.125 * inv), z, z * root * (1.0 + 0.375 * inv)];
    }
    let row = table_row(z);
    [row[0], row[1], row[2], row[3]]
}

/// `Fₚ(z)` by the midpoint rule in `τ = s²` (smooth at the toe for `p = ½`); `p` a multiple
/// of ½.
fn quadrature(p: f64, z: f64, nodes: usize) -> f64 {
    // τᵖ·dτ = s^{2p}·2s·ds, an integer power (a float power is slow).
    let power = (2.0 * p).round() as i32;
    midpoint_in_s(z, nodes, |s| s.powi(power) * 2.0 * s)
}

/// `∫₀^∞ g(s)·φ(z − s²) ds` by the midpoint rule in `s`, up to `s² = z + TABLE_Z + 1`.
fn midpoint_in_s(z: f64, nodes: usize, g: impl Fn(f64) -> f64) -> f64 {
    let hi = (z + TABLE_Z + 1.0).max(0.0).sqrt();
    let d = hi / nodes as f64;
    let norm = 1.0 / (2.0 * std::f64::consts::PI).sqrt();
    let mut sum = 0.0;
    for i in 0..nodes {
        let s = (i as f64 + 0.5) * d;
        let w = z - s * s;
        sum += g(s) * (-0.5 * w * w).exp();
    }
    sum * d * norm
}

/// `Fₚ(z)`, `p` one of 0, ½, 1, 3⁄2.
#[cfg(test)]
fn f_p(p: f64, z: f64) -> f64 {
    let f = f_all(z);
    match p {
        0.0 => f[0],
        0.5 => f[1],
        1.0 => f[2],
        _ => f[3],
    }
}

/// The toe fitted to a profile across an edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToeFit {
    /// The toe, in the profile's coordinate (px, + towards the bead interior).
    pub toe_px: f64,
    /// The blur fitted, σ px.
    pub sigma_px: f64,
    /// Root-mean-square residual of the fit, in the profile's units.
    pub rms: f64,
    /// Standard uncertainty of `toe_px`, px: its variance from the fit's covariance (all
    /// levels, the toe and the blur free), scaled by the residuals' own variance and by their
    /// correlation along the profile, so that a misfit (smooth residuals) widens it.
    pub toe_u_px: f64,
}

/// Fits the toe to `levels` sampled at `x` (px, + towards the bright bead interior, in
/// increasing order; the bead brighter than what lies outside), for a bead of half width
/// `half_width_px`. Returns `None` with fewer samples than the model has parameters plus
/// three, or when no trial fits.
pub fn fit_toe(x: &[f64], levels: &[f64], terms: PlateauTerms, half_width_px: f64) -> Option<ToeFit> {
    if x.len() != levels.len() || x.len() < terms.columns() + 5 || half_width_px.is_nan() || half_width_px <= 0.0 {
        return None;
    }
    let model = Model { terms, quarter_over_h: 0.25 / half_width_px };
    // 1. Coarse grid over (x₀, σ).
    let (s_lo, s_hi, s_step) = SIGMA_RANGE_PX;
    let (t_lo, t_hi, t_step) = TOE_RANGE_PX;
    let mut best: Option<(f64, f64, f64)> = None;
    let consider = |toe: f64, sigma: f64, best: &mut Option<(f64, f64, f64)>| {
        if let Some(r) = residual(x, levels, toe, sigma, &model) {
            if best.is_none_or(|b| r < b.0) {
                *best = Some((r, toe, sigma));
            }
        }
    };
    let n_s = ((s_hi - s_lo) / s_step).round() as usize;
    let n_t = ((t_hi - t_lo) / t_step).round() as usize;
    for i in 0..=n_s {
        for j in 0..=n_t {
            consider(t_lo + j as f64 * t_step, s_lo + i as f64 * s_step, &mut best);
        }
    }
    // 2. Two finer grids around the best trial.
    for (ds, dt) in [(s_step / 4.0, t_step / 5.0), (s_step / 16.0, t_step / 25.0)] {
        let (_, toe0, sigma0) = best?;
        for i in -2i32..=2 {
            for j in -5i32..=5 {
                let sigma = sigma0 + i as f64 * ds;
                let toe = toe0 + j as f64 * dt;
                if sigma >= s_lo * 0.5 && (t_lo - t_step..=t_hi + t_step).contains(&toe) {
                    consider(toe, sigma, &mut best);
                }
            }
        }
    }
    let (r, toe_px, sigma_px) = best?;
    // 3. The toe's uncertainty from the fit's covariance at the best trial.
    let toe_u_px = toe_variance(x, levels, toe_px, sigma_px, &model).sqrt();
    Some(ToeFit { toe_px, sigma_px, rms: (r / x.len() as f64).sqrt(), toe_u_px })
}

/// How far a gradient maximum lies inside the toe ([`gradient_offset`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GradientOffset {
    /// From the toe to the gradient maximum, px towards the interior (+ inside; at most
    /// [`MAX_OFFSET_SIGMAS`] σ, or σ on a rounded bead, and a quarter of the interior either
    /// way).
    pub offset_px: f64,
    /// The offset's standard uncertainty, px: [`QUADRATIC_OFFSET_U_SHARE`] or
    /// [`ROUNDED_OFFSET_U_SHARE`] of it, on the quadratic path in quadrature with the noise
    /// the profile's levels give it.
    pub offset_u_px: f64,
    /// The blur measured, σ px.
    pub sigma_px: f64,
    /// The step from the outside level to the plateau at the edge, in the profile's units.
    pub step: f64,
    /// The outside level, in the profile's units (the sign the profile gives the bead's
    /// polarity: negative for a dark bead).
    pub outside: f64,
}

impl GradientOffset {
    /// `σ²·L/S`, px²: how far a slope across the edge of `ε·L` per px (`L` the brighter of the
    /// two levels, `S` the step) moves the gradient maximum, per unit `ε`. A slope the levels
    /// do not show, one that changes from frame to frame (a fume's transmission, the glare, the
    /// ripples' bow), moves the edge by `ε·σ²·L/S` (the module's `σ²·b/S`): by more on a soft
    /// edge and on a weak step beside a bright earlier bead.
    pub fn slope_sensitivity_px2(&self) -> f64 {
        let level = self.outside.abs().max((self.outside + self.step).abs());
        self.sigma_px * self.sigma_px * level / self.step
    }
}

/// The standard uncertainty of the quadratic path's offset, as a share of it: the offset is
/// the first order of the gradient maximum's departure from the toe (the noise of the levels
/// it is read from is propagated on its own, [`GradientOffset::offset_u_px`]).
pub const QUADRATIC_OFFSET_U_SHARE: f64 = 0.5;
/// The same for the rounded path, whose model holds the cap's rise: what it leaves on the
/// generator's half-rounded beads is 10 to 25 % of its move.
pub const ROUNDED_OFFSET_U_SHARE: f64 = 0.25;

/// The largest offset [`gradient_offset`] gives, in σ: beyond it the step is weak beside the
/// slope, and the levels' noise, not the slope, sizes the offset.
pub const MAX_OFFSET_SIGMAS: f64 = 0.5;
/// The blur [`gradient_offset`] accepts, σ px: least, most.
const OFFSET_SIGMA_RANGE_PX: (f64, f64) = (0.5, 6.0);
/// Least samples of the plateau's quadratic.
const MIN_PLATEAU_SAMPLES: usize = 5;
/// Least samples of the outside level.
const MIN_OUTSIDE_SAMPLES: usize = 1;

/// The gradient maximum's offset from the toe. `profile[i]` is the mean profile at
/// `x = i − zero` px from the gradient maximum towards the bead interior, brighter inside;
/// the interior runs to `interior_px` (the other edge; the profile may end before it).
///
/// First the quadratic path, a blurred step between a flat outside level and a sloped
/// plateau (the module's `σ²·b/S`): the outside level is the mean beyond 2σ outside, the
/// plateau a quadratic from 2σ inside to 2σ short of the other edge or to the profile's end,
/// its value and slope taken at `x = 0`; σ starts at `sigma_start_px` for those ranges and is
/// measured twice over. Then, on a long plateau of a bead rounded towards its toe, the
/// rounded path (`rounded_offset`) replaces that offset. `None` when the profile is too
/// short for the quadratic's ranges, its step is not positive or the rise gives no σ.
pub fn gradient_offset(profile: &[f64], zero: usize, interior_px: f64, sigma_start_px: f64) -> Option<GradientOffset> {
    let at = |x: i64| -> Option<f64> { profile.get(usize::try_from(x + zero as i64).ok()?).copied() };
    let end = profile.len() as i64 - 1 - zero as i64;
    let quadratic = quadratic_offset(&at, zero, end, interior_px, sigma_start_px)?;
    Some(rounded_offset(&at, zero, end, interior_px, &quadratic).unwrap_or(quadratic))
}

/// [`gradient_offset`] with the plateau a quadratic (the module's `σ²·b/S`).
fn quadratic_offset(
    at: &impl Fn(i64) -> Option<f64>,
    zero: usize,
    end: i64,
    interior_px: f64,
    sigma_start_px: f64,
) -> Option<GradientOffset> {
    let mut sigma = sigma_start_px;
    let mut levels = None;
    for _ in 0..2 {
        let margin = (2.0 * sigma).ceil() as i64;
        let outside: Vec<f64> = (-(zero as i64)..=-margin).filter_map(at).collect();
        let last = ((interior_px - 2.0 * sigma).floor() as i64).min(end);
        if outside.len() < MIN_OUTSIDE_SAMPLES || last - margin + 1 < MIN_PLATEAU_SAMPLES as i64 {
            return None;
        }
        let out = outside.iter().sum::<f64>() / outside.len() as f64;
        let plateau = quadratic_at_zero(margin, last, at)?;
        let step = plateau.level - out;
        let rise = (at(1)? - at(-1)? - plateau.slope) / step;
        if !(step > 0.0 && rise > 0.0 && rise < 1.0) {
            return None;
        }
        // Φ(1/σ) = (1 + rise)/2.
        let (lo, hi) = OFFSET_SIGMA_RANGE_PX;
        sigma = (1.0 / inverse_blurred_step(0.5 * (1.0 + rise))).clamp(lo, hi);
        levels = Some(QuadraticLevels {
            plateau,
            outside: out,
            outside_var: plateau.residual_var / outside.len() as f64,
            step,
            rise,
        });
    }
    let levels = levels?;
    let (slope, step) = (levels.plateau.slope, levels.step);
    // Within σ/2, and within a quarter of the interior so that the two edges of a pair never
    // meet (σ can grow in the second pass).
    let limit = (MAX_OFFSET_SIGMAS * sigma).min(0.25 * interior_px);
    let offset_px = (sigma * sigma * slope / step).clamp(-limit, limit);
    let offset_u_px = levels.offset_noise_px(sigma).hypot(QUADRATIC_OFFSET_U_SHARE * offset_px.abs());
    Some(GradientOffset { offset_px, offset_u_px, sigma_px: sigma, step, outside: levels.outside })
}

/// The levels the quadratic path reads, with what it needs for its offset's noise.
#[derive(Clone, Copy, Debug)]
struct QuadraticLevels {
    plateau: PlateauFit,
    /// The outside level.
    outside: f64,
    /// Variance of the outside level's mean.
    outside_var: f64,
    /// `S`, the plateau at the edge less the outside level.
    step: f64,
    /// `(I(1) − I(−1) − b)/S`, which gives σ.
    rise: f64,
}

impl QuadraticLevels {
    /// The standard uncertainty of `σ²·b/S` from the profile's noise, px, to first order in
    /// the plateau's slope `b` and level (with their covariance), the outside level and the
    /// rise's difference `D = I(1) − I(−1)` (two samples of the residual variance), through
    /// `S` and through `σ = 1/Φ⁻¹((1 + rise)/2)`, `rise = (D − b)/S`, whose derivative in the
    /// rise is `−σ²/(2φ(1/σ))`.
    fn offset_noise_px(&self, sigma: f64) -> f64 {
        let p = &self.plateau;
        let (b, s) = (p.slope, self.step);
        let d_sigma = -sigma * sigma / (2.0 * normal_density(1.0 / sigma));
        // ∂(σ²b/S)/∂σ, and σ's derivatives in b, S and D through the rise.
        let by_sigma = 2.0 * sigma * b / s;
        let by_b = sigma * sigma / s - by_sigma * d_sigma / s;
        let by_step = -sigma * sigma * b / (s * s) - by_sigma * d_sigma * self.rise / s;
        let by_d = by_sigma * d_sigma / s;
        let var = by_b * by_b * p.slope_var
            + by_step * by_step * (p.level_var + self.outside_var)
            + 2.0 * by_b * by_step * p.level_slope_cov
            + by_d * by_d * 2.0 * p.residual_var;
        var.max(0.0).sqrt()
    }
}

/// Least plateau samples for [`rounded_offset`]: on fewer the cap's rise and the slope are
/// not told apart, and the quadratic alone is fitted.
const MIN_ROUNDED_SAMPLES: i64 = 12;
/// The largest offset [`rounded_offset`] gives, in σ (a half-round cap without a step has its
/// gradient maximum 0.765 σ inside its toe).
const MAX_ROUNDED_OFFSET_SIGMAS: f64 = 1.0;
/// The largest offset [`rounded_offset`] gives with the blur fitted ([`fitted_blur`]), in σ:
/// beside a step down at the toe a cap's gradient maximum lies further inside it (1.6 σ beside
/// a step down of a tenth of the cap's rise over the half width, about 2.7 σ beside the
/// generator's cool earlier bead, a quarter of it).
const MAX_DIP_OFFSET_SIGMAS: f64 = 3.0;

/// [`gradient_offset`] on a long plateau, which may rise from the toe like a rounded cap.
/// The module's toe model `I(x)` (a step `S`, a cap `C·√t·(1 − t/4h)` and a slope `b`,
/// blurred by σ; `h` half the interior) is fitted to the profile, up to 4σ short of the other
/// edge, with the blur held at the σ the `quadratic` path measured and the toe `x*`
/// outside the gradient maximum where the fitted levels put the model's own maximum at the
/// profile's ([`toe_at_blur`]). Where no toe at that σ has a positive step (a cap rising
/// from its toe without a step, or beside a step down: the quadratic path read the cap's rise
/// as a step's and its σ is too large, or too small beside the dip), the blur is fitted too
/// ([`fitted_blur`]), the step may be negative and the offset up to [`MAX_DIP_OFFSET_SIGMAS`].
/// The offset is used when the fitted cap rises at least [`MIN_CAP_SHARE`] of the step (of the
/// quadratic path's rise, beside a step down) over the half width. `None` when the plateau has
/// fewer than [`MIN_ROUNDED_SAMPLES`] (the fit takes at most [`MAX_SAMPLES`], the inner end
/// cut), the outside fewer than 2σ and one sample, the levels at the quadratic path's toe
/// show a cap share under [`PRECHECK_CAP_SHARE`], neither fit finds a toe, or the bead is not
/// that rounded. The outside level is the quadratic path's.
fn rounded_offset(
    at: &impl Fn(i64) -> Option<f64>,
    zero: usize,
    end: i64,
    interior_px: f64,
    quadratic: &GradientOffset,
) -> Option<GradientOffset> {
    let (sigma_px, quadratic_offset_px) = (quadratic.sigma_px, quadratic.offset_px);
    let model = Model { terms: PlateauTerms::Full, quarter_over_h: 0.5 / interior_px };
    let last = ((interior_px - 4.0 * sigma_px).floor() as i64).min(end).min(MAX_SAMPLES as i64 - 1 - zero as i64);
    let margin = (2.0 * sigma_px).ceil() as i64;
    if last - margin + 1 < MIN_ROUNDED_SAMPLES || (zero as i64) < margin + MIN_OUTSIDE_SAMPLES as i64 {
        return None;
    }
    let x: Vec<f64> = (-(zero as i64)..=last).map(|x| x as f64).collect();
    let y: Vec<f64> = (-(zero as i64)..=last).map(at).collect::<Option<_>>()?;
    // A flat bead shows no cap at the quadratic's toe already: the search is left out.
    let [_, step0, cap0, _] = model.levels(&x, &y, -quadratic_offset_px, sigma_px)?;
    if !holds_cap(cap0, step0, interior_px, PRECHECK_CAP_SHARE) {
        return None;
    }
    // The quadratic path's σ, read from the rise over the gradient maximum as a step's, is
    // too large where the cap's rise is most of it: without a toe at it, σ is fitted too.
    let (blur_fitted, sigma_px, (x_star, edge)) = match toe_at_blur(&x, &y, &model, sigma_px, false) {
        Some(found) => (false, sigma_px, found),
        None => {
            let (sigma, found) = fitted_blur(&x, &y, &model, quadratic)?;
            (true, sigma, found)
        }
    };
    let (step, cap) = (edge.step, edge.cap);
    // A bead that is not rounded keeps the quadratic (the cap's extra term only adds noise).
    // Beside a step down at the toe the cap is weighed against the quadratic path's rise.
    let step_up = if step > 0.0 { step } else { quadratic.step };
    if !holds_cap(cap, step_up, interior_px, MIN_CAP_SHARE) {
        return None;
    }
    let sigmas = if blur_fitted { MAX_DIP_OFFSET_SIGMAS } else { MAX_ROUNDED_OFFSET_SIGMAS };
    let limit = (sigmas * sigma_px).min(0.25 * interior_px);
    let offset_px = x_star.clamp(-limit, limit);
    let offset_u_px = ROUNDED_OFFSET_U_SHARE * offset_px.abs();
    // The step reported is positive (the slope sensitivity divides by it): beside a step down,
    // the quadratic path's.
    Some(GradientOffset { offset_px, offset_u_px, sigma_px, step: step_up, outside: quadratic.outside })
}

/// [`toe_over_blurs`] where its fit explains the profile: its residual at most
/// [`MAX_FITTED_BLUR_RESIDUAL`] of the model's with the quadratic path's toe and blur, and its
/// blur within the range searched (not on its upper end).
fn fitted_blur(x: &[f64], y: &[f64], model: &Model, quadratic: &GradientOffset) -> Option<(f64, (f64, RoundedEdge))> {
    let (rss, sigma, found) = toe_over_blurs(x, y, model)?;
    let before = residual(x, y, -quadratic.offset_px, quadratic.sigma_px, model)?;
    // The range's last blur, not one refined below it.
    let inside_range = sigma < SIGMA_RANGE_PX.1 - 0.1 * SIGMA_RANGE_PX.2;
    (rss <= MAX_FITTED_BLUR_RESIDUAL * before && inside_range).then_some((sigma, found))
}

/// [`fitted_blur`]'s least gain: its fit's residual at most this share of the quadratic
/// path's. On the generator's half-round caps the fit leaves 0.1 to 0.5 of it; on flat beads
/// of compressed video whose quadratic σ has no toe, 0.5 to 1.5 (a fit to the codec's
/// blocks, σ often at the range's end). Chosen on those recordings (docs/accuracy.md).
const MAX_FITTED_BLUR_RESIDUAL: f64 = 0.5;

/// [`toe_at_blur`] over the blurs of [`SIGMA_RANGE_PX`], the one whose fit leaves the least
/// residual: at its coarse steps, then at a half, a quarter and an eighth of a step either
/// side of the best so far (0.05 px apart at the end); its residual, blur and toe. For where
/// the quadratic path's σ, read from the profile's rise as if it were a step's, has no toe (a
/// cap rising from its toe without a step, or beside a step down).
fn toe_over_blurs(x: &[f64], y: &[f64], model: &Model) -> Option<(f64, f64, (f64, RoundedEdge))> {
    let (lo, hi, step) = SIGMA_RANGE_PX;
    let fit = |sigma: f64| -> Option<(f64, f64, (f64, RoundedEdge))> {
        let found = toe_at_blur(x, y, model, sigma, true)?;
        let rss = residual(x, y, -found.0, sigma, model).filter(|r| r.is_finite())?;
        Some((rss, sigma, found))
    };
    let n = ((hi - lo) / step).round() as usize;
    let mut best = (0..=n).filter_map(|i| fit(lo + step * i as f64)).min_by(|a, b| a.0.total_cmp(&b.0))?;
    for refine in [0.5 * step, 0.25 * step, 0.125 * step] {
        let centre = best.1;
        for sigma in [centre - refine, centre + refine] {
            if let Some(tried) = fit(sigma).filter(|t| (lo..=hi).contains(&sigma) && t.0 < best.0) {
                best = tried;
            }
        }
    }
    Some(best)
}

/// Whether the cap rises at least `share` of the step over the half width (`C·√h ≥ share·S`,
/// `h` half of `interior_px`; false on NaN).
fn holds_cap(cap: f64, step: f64, interior_px: f64, share: f64) -> bool {
    cap > 0.0 && cap * (0.5 * interior_px).sqrt() >= share * step
}

/// The toe at blur `sigma`: where the levels fitted with the toe held put the model's own
/// gradient maximum at the profile's (x = 0). `x*` is the root of `σ·z(x*) − x*` (a scan over
/// [`TOE_SCAN_SIGMAS`] up to its first fall through zero, then regula falsi), `z` the zero of the fitted model's curvature
/// ([`RoundedEdge::curvature`], with [`ridge_kernel`]). With `dip`, a step down at the toe
/// (negative) is allowed where the cap rises, and the scan reaches [`DIP_TOE_SCAN_SIGMAS`].
/// Returns the toe's offset `x*` and the fitted edge there.
fn toe_at_blur(x: &[f64], y: &[f64], model: &Model, sigma: f64, dip: bool) -> Option<(f64, RoundedEdge)> {
    // With the toe `x_star` outside the maximum: the levels' own maximum and the levels.
    let peak = |x_star: f64| -> Option<(f64, RoundedEdge)> {
        let [_, step, cap, slope] = model.levels(x, y, -x_star, sigma)?;
        if step.is_nan() || cap.is_nan() || (step <= 0.0 && !(dip && cap > 0.0)) {
            return None;
        }
        let edge = RoundedEdge { sigma, step, cap, cap_curvature: cap * model.quarter_over_h, slope };
        Some((sigma * edge.peak_z()?, edge))
    };
    let gap = |x_star: f64| peak(x_star).map(|(p, _)| p - x_star);
    // The scan, outwards, up to the first fall through zero.
    let (lo, hi) = if dip { DIP_TOE_SCAN_SIGMAS } else { TOE_SCAN_SIGMAS };
    let mut previous: Option<(f64, f64)> = None;
    let mut bracket = None;
    for i in 0..=TOE_SCAN_STEPS {
        let t = sigma * (lo + (hi - lo) * i as f64 / TOE_SCAN_STEPS as f64);
        let g = gap(t);
        if let (Some((ta, ga)), Some(gb)) = (previous, g) {
            if ga >= 0.0 && gb < 0.0 {
                bracket = Some(((ta, ga), (t, gb)));
                break;
            }
        }
        previous = g.map(|g| (t, g));
    }
    let ((mut a, mut ga), (mut b, mut gb)) = bracket?;
    // The Illinois variant of regula falsi within the bracket (`gap` is smooth there).
    let mut side = 0i8;
    for _ in 0..TOE_ROOT_STEPS {
        let c = (a * gb - b * ga) / (gb - ga);
        let gc = gap(c)?;
        if gc.abs() < TOE_ROOT_TOLERANCE_PX {
            a = c;
            b = c;
            break;
        }
        if gc >= 0.0 {
            (a, ga) = (c, gc);
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            (b, gb) = (c, gc);
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
    }
    let x_star = 0.5 * (a + b);
    let (_, edge) = peak(x_star)?;
    Some((x_star, edge))
}

/// The least rise of the cap over the half width, `C·√h`, as a share of the step `S`, for
/// [`rounded_offset`] to hold a bead rounded: a flat dome's is 0 within the noise (where the
/// extra term only adds noise to the offset), a half-rounded bead's fitted one 0.3 to 1.6.
/// Chosen on the generator's edge family and single-bead recordings (docs/accuracy.md).
const MIN_CAP_SHARE: f64 = 0.5;
/// The cap share below which, at the quadratic path's toe, [`rounded_offset`] does not search
/// (half of [`MIN_CAP_SHARE`]: the share moves little between the two toes).
const PRECHECK_CAP_SHARE: f64 = 0.5 * MIN_CAP_SHARE;
/// The toe's scan in [`rounded_offset`], σ outside the gradient maximum (− inside): from, to.
const TOE_SCAN_SIGMAS: (f64, f64) = (-1.0, 2.0);
/// The scan of [`toe_over_blurs`]: beside a step down at the toe the gradient maximum can lie
/// several σ inside it (up to [`PEAK_Z_RANGE`]'s 3σ).
const DIP_TOE_SCAN_SIGMAS: (f64, f64) = (-1.0, 3.0);
/// Steps of that scan.
const TOE_SCAN_STEPS: usize = 12;
/// Most regula falsi steps after it, and the gap `σ·z − x*` at which it stops, px.
const TOE_ROOT_STEPS: usize = 12;
const TOE_ROOT_TOLERANCE_PX: f64 = 1e-4;

/// A blurred step `S` onto a plateau rising like a cap `C·√t` with slope `b` at the toe.
#[derive(Clone, Copy)]
struct RoundedEdge {
    /// The blur σ, px.
    sigma: f64,
    step: f64,
    cap: f64,
    /// The cap's curvature `C/4h`.
    cap_curvature: f64,
    slope: f64,
}

/// The search range of the gradient maximum, in σ from the toe.
const PEAK_Z_RANGE: (f64, f64) = (-3.0, 3.0);
/// The scan of [`RoundedEdge::peak_z`] where the curvature is not positive at the range's
/// outer end: steps over [`PEAK_Z_RANGE`] (a quarter σ each).
const PEAK_SCAN_STEPS: usize = 24;
/// Bisection steps of [`RoundedEdge::peak_z`].
const PEAK_BISECTION_STEPS: usize = 24;

impl RoundedEdge {
    /// `σ²·I″` at `z` from the toe (zero at the gradient maximum, positive before it):
    /// `−S·z·φ(z) − C·σ^½·K(z) + b·σ·φ(z) − (C/4h)·σ^{3/2}·¾F₋½(z)`, with `F₋½ = 2F½′`
    /// (`Fₚ′ = p·Fₚ₋₁`).
    fn curvature(&self, z: f64) -> f64 {
        let sigma = self.sigma;
        let phi = normal_density(z);
        let h = 2.0 * TABLE_STEP;
        let f_minus_half = (f_all(z + h)[1] - f_all(z - h)[1]) / h;
        let root = sigma.sqrt();
        -self.step * z * phi - self.cap * root * ridge_kernel(z) + self.slope * sigma * phi
            - self.cap_curvature * sigma * root * 0.75 * f_minus_half
    }

    /// The gradient maximum, in σ from the toe (+ inside): where the curvature falls through
    /// zero within [`PEAK_Z_RANGE`], from positive at its outer end to negative at its inner
    /// end; where the step is down and the curvature not positive at the outer end (the
    /// substrate under the bead darker than beside it, a dip before the cap's rise), the first
    /// such fall on a scan of [`PEAK_SCAN_STEPS`] inwards. `None` without a fall.
    fn peak_z(&self) -> Option<f64> {
        let (from, to) = PEAK_Z_RANGE;
        let (mut lo, mut hi) = if self.curvature(from) > 0.0 && self.curvature(to) < 0.0 {
            (from, to)
        } else if self.step > 0.0 {
            return None;
        } else {
            let z_at = |i: usize| from + (to - from) * i as f64 / PEAK_SCAN_STEPS as f64;
            let i =
                (0..PEAK_SCAN_STEPS).find(|&i| self.curvature(z_at(i)) > 0.0 && self.curvature(z_at(i + 1)) < 0.0)?;
            (z_at(i), z_at(i + 1))
        };
        for _ in 0..PEAK_BISECTION_STEPS {
            let mid = 0.5 * (lo + hi);
            if self.curvature(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    }
}

/// `K(z) = ∫₀^∞ (z − s²)·φ(z − s²) ds`, tabulated on `|z| < TABLE_Z`: a cap's `√t` rise
/// blurred gives `I″ ∝ −K`, negative up to `z = 0.765` and positive beyond. Beyond the table
/// it returns 0, which is K's limit outside (z → −∞) but not inside (about `1/(4z^{3/2})`):
/// its one caller, [`RoundedEdge::peak_z`], searches within [`PEAK_Z_RANGE`].
fn ridge_kernel(z: f64) -> f64 {
    if z.is_nan() || z.abs() >= TABLE_Z {
        return 0.0;
    }
    table_row(z)[4]
}

/// [`ridge_kernel`] by the midpoint rule in `s`.
fn ridge_quadrature(z: f64, nodes: usize) -> f64 {
    midpoint_in_s(z, nodes, |s| z - s * s)
}

/// The least-squares quadratic through a plateau's samples, taken at `x = 0`: its value and
/// slope there and their covariance from the residuals.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PlateauFit {
    level: f64,
    slope: f64,
    /// Variances of `level` and `slope` and their covariance, profile units² (and per px):
    /// `s²·gᵀ(XᵀX)⁻¹g`, `s²` the residual variance inflated by the residuals' correlation
    /// along the profile.
    level_var: f64,
    slope_var: f64,
    level_slope_cov: f64,
    /// The residual variance `s²`, inflated the same way.
    residual_var: f64,
}

/// The least-squares quadratic through `at(x)`, `x = from..=to` (centred for conditioning),
/// at 0; `None` if a sample is missing, there are fewer than four or the fit is degenerate.
/// The residual variance has `n − 3` degrees of freedom.
fn quadratic_at_zero(from: i64, to: i64, at: &impl Fn(i64) -> Option<f64>) -> Option<PlateauFit> {
    if to - from < 3 {
        return None;
    }
    let c = 0.5 * (from + to) as f64;
    // Normal equations in u = x − c: sums of uᵏ and of uᵏ·y.
    let (mut su, mut sy) = ([0.0f64; 5], [0.0f64; 3]);
    for x in from..=to {
        let (u, y) = (x as f64 - c, at(x)?);
        let mut p = 1.0;
        for (k, s) in su.iter_mut().enumerate() {
            *s += p;
            if k < 3 {
                sy[k] += p * y;
            }
            p *= u;
        }
    }
    let lu = nalgebra::Matrix3::new(su[0], su[1], su[2], su[1], su[2], su[3], su[2], su[3], su[4]).lu();
    let q = lu.solve(&nalgebra::Vector3::new(sy[0], sy[1], sy[2]))?;
    let inverse = lu.try_inverse()?;
    if !q.iter().chain(inverse.iter()).all(|v| v.is_finite()) {
        return None;
    }
    // Every sample was read above.
    let residuals = (from..=to).map(|x| {
        let u = x as f64 - c;
        at(x).unwrap_or(0.0) - (q[0] + q[1] * u + q[2] * u * u)
    });
    let rss: f64 = residuals.clone().map(|r| r * r).sum();
    let residual_var = rss / (to - from - 2) as f64 * correlation_inflation(residuals);
    // y = q0 + q1·u + q2·u², at x = 0 (u = −c): the value's gradient in q is (1, −c, c²), the
    // slope's (0, 1, −2c).
    let g_level = nalgebra::Vector3::new(1.0, -c, c * c);
    let g_slope = nalgebra::Vector3::new(0.0, 1.0, -2.0 * c);
    let form = |a: &nalgebra::Vector3<f64>, b: &nalgebra::Vector3<f64>| residual_var * a.dot(&(inverse * b));
    Some(PlateauFit {
        level: q[0] - q[1] * c + q[2] * c * c,
        slope: q[1] - 2.0 * q[2] * c,
        level_var: form(&g_level, &g_level),
        slope_var: form(&g_slope, &g_slope),
        level_slope_cov: form(&g_level, &g_slope),
        residual_var,
    })
}

/// `z` with `Φ(z) = p`, for `p` in (0.5, 1): Newton's method from `z = 1`, kept within
/// `[0, 6]` (Φ is concave there, so each step from above the root lands at or below it and
/// the steps from below climb to it).
fn inverse_blurred_step(p: f64) -> f64 {
    let mut z = 1.0f64;
    for _ in 0..8 {
        z = (z - (blurred_step(z) - p) / normal_density(z).max(1e-12)).clamp(0.0, 6.0);
    }
    z
}

/// Most model columns: the outside level, the step, the cap and the slope.
const MAX_COLUMNS: usize = 4;
/// Most parameters of the covariance: the columns, the toe and the blur.
const MAX_PARAMS: usize = MAX_COLUMNS + 2;

/// The model's terms and the cap's curvature `1/4h`.
struct Model {
    terms: PlateauTerms,
    quarter_over_h: f64,
}

impl Model {
    /// The columns at `x` for a toe at `toe` blurred by `sigma` (the slope's 0 when unused).
    fn row(&self, x: f64, toe: f64, sigma: f64) -> [f64; MAX_COLUMNS] {
        let z = (x - toe) / sigma;
        let [f0, f_half, f1, f_three_halves] = f_all(z);
        let root = sigma.sqrt();
        let cap = root * f_half - sigma * root * f_three_halves * self.quarter_over_h;
        let slope = if self.terms == PlateauTerms::Short { 0.0 } else { sigma * f1 };
        [1.0, f0, cap, slope]
    }

    /// The least-squares levels `[a, b₀, b_c, b₁]` in the profile's units at a held toe and
    /// blur ([`levels_fit`] solves for the coefficients of the scaled columns).
    fn levels(&self, x: &[f64], y: &[f64], toe: f64, sigma: f64) -> Option<[f64; MAX_COLUMNS]> {
        let (scaled, _) = levels_fit(x, y, toe, sigma, self)?;
        let end = self.row(*x.last()?, toe, sigma);
        Some(std::array::from_fn(|k| scaled[k] / end[k].abs().max(1e-12)))
    }

    /// The columns at every sample, scaled to about 1 at the inner end (for conditioning).
    fn design(&self, x: &[f64], toe: f64, sigma: f64, a: &mut [[f64; MAX_COLUMNS]]) {
        let end = self.row(x[x.len() - 1], toe, sigma);
        let scale: [f64; MAX_COLUMNS] = std::array::from_fn(|k| 1.0 / end[k].abs().max(1e-12));
        for (row, &xi) in a.iter_mut().zip(x) {
            let raw = self.row(xi, toe, sigma);
            *row = std::array::from_fn(|k| raw[k] * scale[k]);
        }
    }
}

/// Most samples of a profile the fit takes on the stack; longer ones are refused.
const MAX_SAMPLES: usize = 128;

/// The least-squares levels and residual sum of squares for a toe at `toe` blurred by
/// `sigma`, by Householder QR of the design (the plateau's powers are nearly collinear);
/// `None` if the columns are degenerate or the profile too long.
fn levels_fit(x: &[f64], y: &[f64], toe: f64, sigma: f64, model: &Model) -> Option<([f64; MAX_COLUMNS], f64)> {
    let n = x.len();
    let m = model.terms.columns();
    if n > MAX_SAMPLES || n <= m {
        return None;
    }
    let mut a = [[0.0f64; MAX_COLUMNS]; MAX_SAMPLES];
    model.design(x, toe, sigma, &mut a[..n]);
    let mut b = [0.0f64; MAX_SAMPLES];
    b[..n].copy_from_slice(y);
    let mut diag = [0.0f64; MAX_COLUMNS];
    for k in 0..m {
        let norm = (k..n).map(|i| a[i][k] * a[i][k]).sum::<f64>().sqrt();
        if norm <= 1e-12 {
            return None;
        }
        let alpha = if a[k][k] > 0.0 { -norm } else { norm };
        // v = a_k − α e_k, stored in place.
        a[k][k] -= alpha;
        let vv = (k..n).map(|i| a[i][k] * a[i][k]).sum::<f64>();
        if vv <= 0.0 {
            return None;
        }
        for j in k + 1..m {
            let d = (k..n).map(|i| a[i][k] * a[i][j]).sum::<f64>() * 2.0 / vv;
            for row in a.iter_mut().take(n).skip(k) {
                row[j] -= d * row[k];
            }
        }
        let d = (k..n).map(|i| a[i][k] * b[i]).sum::<f64>() * 2.0 / vv;
        for (bi, row) in b.iter_mut().zip(a.iter()).take(n).skip(k) {
            *bi -= d * row[k];
        }
        diag[k] = alpha;
    }
    // R has `diag` on its diagonal and a[k][j] above it.
    let norm = diag.iter().take(m).map(|d| d.abs()).fold(0.0, f64::max);
    let mut c = [0.0f64; MAX_COLUMNS];
    for k in (0..m).rev() {
        if diag[k].abs() <= 1e-10 * norm {
            return None;
        }
        let s: f64 = (k + 1..m).map(|j| a[k][j] * c[j]).sum();
        c[k] = (b[k] - s) / diag[k];
    }
    let rss = b[m..n].iter().map(|v| v * v).sum::<f64>();
    Some((c, rss))
}

/// The residual sum of squares of the best levels for a toe at `toe` blurred by `sigma`.
fn residual(x: &[f64], y: &[f64], toe: f64, sigma: f64, model: &Model) -> Option<f64> {
    levels_fit(x, y, toe, sigma, model).map(|(_, r)| r)
}

/// Variance of the fitted toe, px²: `s²·[(JᵀJ)⁻¹]ₓ₀ₓ₀`, `J` the Jacobian in all parameters
/// (the scaled levels, the toe, the blur), `s²` the residual variance inflated by the
/// residuals' lag-1 autocorrelation `r₁` as `(1 + r₁)/(1 − r₁)` (0 to 0.95): neighbouring
/// samples share the smoothing's noise, and a model that misses the profile leaves smooth
/// residuals. Infinite if the fit is degenerate.
fn toe_variance(x: &[f64], y: &[f64], toe: f64, sigma: f64, model: &Model) -> f64 {
    let n = x.len();
    let m = model.terms.columns();
    let p = m + 2;
    let Some((c, _)) = levels_fit(x, y, toe, sigma, model) else {
        return f64::INFINITY;
    };
    if n <= p || n > MAX_SAMPLES {
        return f64::INFINITY;
    }
    // The scaled design of the best trial (the levels are its coefficients) and the model's
    // derivatives in the toe and the blur, by central differences at fixed levels.
    let mut a = [[0.0f64; MAX_COLUMNS]; MAX_SAMPLES];
    model.design(x, toe, sigma, &mut a[..n]);
    let end = model.row(x[n - 1], toe, sigma);
    let scale: [f64; MAX_COLUMNS] = std::array::from_fn(|k| 1.0 / end[k].abs().max(1e-12));
    let fitted = |toe: f64, sigma: f64, xi: f64| -> f64 {
        let raw = model.row(xi, toe, sigma);
        (0..m).map(|k| raw[k] * scale[k] * c[k]).sum()
    };
    let h = 1e-3;
    let mut jt = [[0.0f64; MAX_PARAMS]; MAX_SAMPLES];
    let mut resid = [0.0f64; MAX_SAMPLES];
    for i in 0..n {
        jt[i][..m].copy_from_slice(&a[i][..m]);
        jt[i][m] = (fitted(toe + h, sigma, x[i]) - fitted(toe - h, sigma, x[i])) / (2.0 * h);
        jt[i][m + 1] = (fitted(toe, sigma + h, x[i]) - fitted(toe, sigma - h, x[i])) / (2.0 * h);
        resid[i] = y[i] - fitted(toe, sigma, x[i]);
    }
    let rss: f64 = resid[..n].iter().map(|r| r * r).sum();
    let s2 = rss / (n - p) as f64;
    let inflation = crate::base::stats::correlation_inflation(resid[..n].iter().copied());
    // JᵀJ and the toe's diagonal element of its inverse: solve (JᵀJ)·v = e_toe.
    let mut normal = [[0.0f64; MAX_PARAMS]; MAX_PARAMS];
    for row in jt.iter().take(n) {
        for a in 0..p {
            for b in 0..p {
                normal[a][b] += row[a] * row[b];
            }
        }
    }
    let mut e = [0.0f64; MAX_PARAMS];
    e[m] = 1.0;
    match solve(&mut normal, &mut e, p) {
        Some(v) if v[m] > 0.0 => s2 * inflation * v[m],
        _ => f64::INFINITY,
    }
}

/// Solves `A·c = b` (`m` × `m`, symmetric positive definite) by Gaussian elimination with
/// partial pivoting; `None` if singular.
fn solve(a: &mut [[f64; MAX_PARAMS]; MAX_PARAMS], b: &mut [f64; MAX_PARAMS], m: usize) -> Option<[f64; MAX_PARAMS]> {
    let norm = (0..m).map(|i| a[i][i].abs()).fold(0.0, f64::max);
    for col in 0..m {
        let pivot = (col..m).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-14 * norm.max(f64::MIN_POSITIVE) {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let pivot_row = a[col];
        for r in col + 1..m {
            let f = a[r][col] / pivot_row[col];
            for (v, p) in a[r].iter_mut().zip(&pivot_row).take(m).skip(col) {
                *v -= f * p;
            }
            b[r] -= f * b[col];
        }
    }
    let mut c = [0.0f64; MAX_PARAMS];
    for r in (0..m).rev() {
        let s: f64 = (r + 1..m).map(|k| a[r][k] * c[k]).sum();
        c[r] = (b[r] - s) / a[r][r];
    }
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tabulated_functions_match_their_closed_forms_and_asymptotes() {
        // F₀ and F₁ have closed forms; the quadrature must reproduce them (at ten times the
        // table's nodes: their integrands in `s` are odd, the tabulated ones even).
        for z in [-3.0, -0.5, 0.0, 1.2, 4.0] {
            assert!((quadrature(0.0, z, 10 * TABLE_NODES) - blurred_step(z)).abs() < 1e-5, "F0({z})");
            assert!((quadrature(1.0, z, 10 * TABLE_NODES) - f_one(z)).abs() < 1e-5, "F1({z})");
            assert!((f_p(0.0, z) - blurred_step(z)).abs() < 1e-5, "table F0({z})");
            assert!((f_p(1.0, z) - f_one(z)).abs() < 1e-5, "table F1({z})");
        }
        // Continuous across the table's end.
        for p in [0.5, 1.5] {
            let (inside, outside) = (f_p(p, TABLE_Z - 1e-9), f_p(p, TABLE_Z + 1e-9));
            assert!((inside - outside).abs() < 2e-3 * outside, "F{p}: {inside} vs {outside}");
        }
    }

    /// A profile sampled every px: outside level 40, a toe at `toe`, the bead `b(t)` beyond
    /// it, blurred by σ (a fine numerical convolution, independent of the tables).
    fn profile(toe: f64, sigma: f64, b: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (-10..=30).map(f64::from).collect();
        let levels = x
            .iter()
            .map(|&xi| {
                let n = 4000;
                let (lo, hi) = (-6.0 * sigma, 6.0 * sigma);
                let dv = (hi - lo) / n as f64;
                let mut sum = 0.0;
                for k in 0..n {
                    let v = lo + (k as f64 + 0.5) * dv;
                    let t = xi + v - toe;
                    let level = if t > 0.0 { 40.0 + b(t) } else { 40.0 };
                    sum += level * (-0.5 * (v / sigma).powi(2)).exp();
                }
                sum * dv / (sigma * (2.0 * std::f64::consts::PI).sqrt())
            })
            .collect();
        (x, levels)
    }

    /// Noise-free profiles, toe 0.37 px outside the sampling grid's 0: within 0.05 px on the
    /// flat and the half-rounded bead at every blur; within 0.15 px on the half-round cap,
    /// whose toe has no step (σ 1.1 and 1.8 px).
    #[test]
    fn the_toe_of_flat_and_rounded_beads_is_found() {
        type Case = (&'static str, fn(f64) -> f64, &'static [f64], f64);
        let cases: [Case; 3] = [
            ("flat", |t| 120.0 - 0.05 * t, &[1.1, 1.8, 3.2], 0.05),
            (
                "half-rounded",
                |t| 60.0 + 60.0 * (2.0 * t / 58.0 - (t / 58.0).powi(2)).max(0.0).sqrt(),
                &[1.1, 1.8, 3.2],
                0.05,
            ),
            ("rounded", |t| 120.0 * (2.0 * t / 58.0 - (t / 58.0).powi(2)).max(0.0).sqrt(), &[1.1, 1.8], 0.15),
        ];
        let toe = -0.37;
        let mut misses = Vec::new();
        for (name, b, sigmas, tolerance) in cases {
            for &sigma in sigmas {
                let (x, levels) = profile(toe, sigma, b);
                let fit = fit_toe(&x, &levels, PlateauTerms::Full, 58.0).unwrap();
                if (fit.toe_px - toe).abs() > tolerance {
                    misses.push(format!("{name} σ {sigma}: toe {:.3} vs {toe}", fit.toe_px));
                }
            }
        }
        assert!(misses.is_empty(), "{misses:?}");
    }

    /// The toe's uncertainty is about nothing on a noise-free profile and grows with noise,
    /// and the noisy toe lies within 3u of the truth (and a sampling allowance of 0.02 px).
    #[test]
    fn the_toes_uncertainty_follows_the_noise() {
        let toe = -0.37;
        let (x, clean) = profile(toe, 1.8, |t| 120.0 - 0.05 * t);
        let quiet = fit_toe(&x, &clean, PlateauTerms::Full, 58.0).unwrap();
        let mut state = 12345u64;
        let noisy_levels: Vec<f64> = clean
            .iter()
            .map(|v| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                v + 8.0 * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect();
        let noisy = fit_toe(&x, &noisy_levels, PlateauTerms::Full, 58.0).unwrap();
        assert!(quiet.toe_u_px < 0.01, "{quiet:?}");
        assert!(noisy.toe_u_px > 5.0 * quiet.toe_u_px && noisy.toe_u_px < 1.0, "{noisy:?}");
        assert!((noisy.toe_px - toe).abs() < 3.0 * noisy.toe_u_px + 0.02, "{noisy:?}");
    }

    #[test]
    fn too_short_a_profile_is_refused() {
        assert!(fit_toe(&[0.0, 1.0, 2.0], &[1.0, 2.0, 3.0], PlateauTerms::Short, 7.0).is_none());
    }

    /// `y(x)` of a toe at 0 blurred by σ: outside level 40, the bead `b(t)` beyond it (a fine
    /// numerical convolution over the bead, `40 + ∫₀ b(t)·φ_σ(x − t) dt`, whose integrand is
    /// smooth).
    fn blurred(x: f64, sigma: f64, b: &dyn Fn(f64) -> f64) -> f64 {
        let n = 4000;
        let (lo, hi) = ((x - 7.0 * sigma).max(0.0), (x + 7.0 * sigma).max(0.0));
        let dt = (hi - lo) / n as f64;
        let mut sum = 0.0;
        for k in 0..n {
            let t = lo + (k as f64 + 0.5) * dt;
            sum += b(t) * (-0.5 * ((x - t) / sigma).powi(2)).exp();
        }
        40.0 + sum * dt / (sigma * (2.0 * std::f64::consts::PI).sqrt())
    }

    /// The naive reference: the gradient maximum of the blurred profile (central differences
    /// 0.1 px wide), searched every 0.002 px from the toe to 2σ inside.
    fn gradient_maximum(sigma: f64, b: &dyn Fn(f64) -> f64) -> f64 {
        let (step, h) = (0.002, 0.05);
        (0..=(2.0 * sigma / step) as usize)
            .map(|i| i as f64 * step)
            .map(|x| (x, blurred(x + h, sigma, b) - blurred(x - h, sigma, b)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
            .0
    }

    #[test]
    fn the_tables_quadrature_matches_one_ten_times_finer() {
        for i in (0..=320).map(|i| -TABLE_Z + i as f64 * 0.05) {
            for got in [
                (quadrature(0.5, i, TABLE_NODES), quadrature(0.5, i, 10 * TABLE_NODES)),
                (quadrature(1.5, i, TABLE_NODES), quadrature(1.5, i, 10 * TABLE_NODES)),
                (ridge_quadrature(i, TABLE_NODES), ridge_quadrature(i, 10 * TABLE_NODES)),
            ] {
                assert!((got.0 - got.1).abs() < 1e-12 * got.1.abs().max(1.0), "z {i}: {got:?}");
            }
        }
    }

    #[test]
    fn the_inverse_blurred_step_inverts_it() {
        for p in [0.501, 0.55, 0.7, 0.84, 0.95, 0.99, 0.999] {
            let z = inverse_blurred_step(p);
            assert!((blurred_step(z) - p).abs() < 1e-6, "p {p}: z {z}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
        /// The quadratic path: on a step onto a sloped, domed plateau, the offset is the gradient maximum's
        /// distance from the toe (the naive reference) within 0.02 px and a tenth of it (the
        /// dome's curvature is beyond the first order), and the blur is measured within 10 %
        /// (its rise is read around the maximum, not the toe).
        #[test]
        fn the_offset_is_where_the_gradient_maximum_lies(
            sigma in 0.8f64..3.0,
            step in 20.0f64..120.0,
            slope_share in 0.0f64..1.0,
            domed in proptest::bool::ANY,
        ) {
            let width = 60.0;
            // A slope up to what puts the maximum at 0.45 σ (within the clamp).
            let slope = slope_share * 0.45 * step / sigma;
            let curvature = if domed { slope / (2.0 * width) } else { 0.0 };
            let b = move |t: f64| step + slope * t - curvature * t * t;
            let peak = gradient_maximum(sigma, &b);
            let zero = 10usize;
            let profile: Vec<f64> = (0..zero + 60).map(|i| blurred(peak + i as f64 - zero as f64, sigma, &b)).collect();
            let at = |x: i64| profile.get(usize::try_from(x + zero as i64).ok()?).copied();
            let got = quadratic_offset(&at, zero, 59, width, 1.17).unwrap();
            proptest::prop_assert!((got.offset_px - peak).abs() <= 0.02 + 0.1 * peak, "{got:?} vs {peak}");
            proptest::prop_assert!((got.sigma_px / sigma - 1.0).abs() <= 0.1, "{got:?} vs σ {sigma}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]
        /// On a step onto a plateau rising like a rounded cap (`C·√t·(1 − t/4h)` beside a
        /// slope), a long profile, the offset is the gradient maximum's
        /// distance from the toe (the naive reference) within 0.03 px and 5 % of it, given the
        /// blur.
        #[test]
        fn a_rounded_plateaus_offset_is_where_the_gradient_maximum_lies(
            sigma in 0.8f64..3.2,
            step in 30.0f64..120.0,
            cap_share in 0.6f64..2.0,
            slope in 0.0f64..0.3,
        ) {
            let (width, half) = (115.0f64, 57.5f64);
            // Up to the half-rounded bead's rise: a cap of the step's size over the half width.
            let cap = cap_share * step / half.sqrt();
            let b = move |t: f64| step + cap * t.sqrt() * (1.0 - t / (4.0 * half)) + slope * t;
            let peak = gradient_maximum(sigma, &b);
            let zero = 10usize;
            let profile: Vec<f64> = (0..zero + 31).map(|i| blurred(peak + i as f64 - zero as f64, sigma, &b)).collect();
            let at = |x: i64| profile.get(usize::try_from(x + zero as i64).ok()?).copied();
            let quadratic = GradientOffset { offset_px: 0.0, offset_u_px: 0.0, sigma_px: sigma, step, outside: 0.0 };
            let got = rounded_offset(&at, zero, 30, width, &quadratic).unwrap();
            proptest::prop_assert!((got.offset_px - peak).abs() <= 0.03 + 0.05 * peak.abs(), "{got:?} vs {peak}");
        }
    }

    /// The gradient maximum's distance from the toe of the plateau `b` blurred by `sigma` (the
    /// naive reference), and on the 41-sample profile from 10 px outside it (a bead `width`
    /// px wide) the whole chain's offset and the quadratic path's alone.
    fn chain_and_quadratic(sigma: f64, width: f64, b: &dyn Fn(f64) -> f64) -> (f64, GradientOffset, GradientOffset) {
        let peak = gradient_maximum(sigma, b);
        let zero = 10usize;
        let profile: Vec<f64> = (0..zero + 31).map(|i| blurred(peak + i as f64 - zero as f64, sigma, b)).collect();
        let chain = gradient_offset(&profile, zero, width, 1.17).unwrap();
        let at = |x: i64| profile.get(usize::try_from(x + zero as i64).ok()?).copied();
        let quadratic = quadratic_offset(&at, zero, 30, width, 1.17).unwrap();
        (peak, chain, quadratic)
    }

    /// Through the whole chain (σ measured by the quadratic path on a profile whose rise is
    /// partly the cap's), on beads rounded like the generator's half-rounded one: the rounded
    /// path lands within 0.03 px of the gradient maximum's distance from the toe (0.001 to
    /// 0.006 px when written), and nearer it than the quadratic path alone (0.03 to 0.11 px
    /// short).
    #[test]
    fn on_a_rounded_bead_the_chain_lands_nearer_the_toe_than_the_quadratic() {
        let (width, half) = (115.0f64, 57.5f64);
        for (sigma, cap_share) in [(1.1, 1.2), (1.8, 1.2), (1.8, 0.8), (3.2, 1.2)] {
            let step = 60.0;
            let cap = cap_share * step / half.sqrt();
            let b = move |t: f64| step + cap * t.sqrt() * (1.0 - t / (4.0 * half));
            let (peak, chain, quadratic) = chain_and_quadratic(sigma, width, &b);
            assert!((chain.offset_px - peak).abs() <= 0.03, "σ {sigma}: {chain:?} vs {peak}");
            assert!(
                (chain.offset_px - peak).abs() < (quadratic.offset_px - peak).abs(),
                "σ {sigma}: {chain:?} {quadratic:?} vs {peak}"
            );
        }
    }

    /// A half-round cap that rises from its toe without a step, or beside a step down there
    /// (the substrate under the bead darker than beside it), at σ 1.1 to 3.23 px, on the
    /// search's steps and between them: the chain fits the blur too (within 0.06 px) and lands
    /// within 0.1 px of the gradient maximum's distance from the toe (0.8 to 3.9 px), where
    /// the quadratic path, which reads the cap's rise as a step's, falls 0.5 to 2.3 px short.
    #[test]
    fn a_cap_without_a_step_up_lands_nearer_its_toe_than_the_quadratic() {
        let (width, half) = (115.0f64, 57.5f64);
        for (sigma, down) in [(1.1, 0.0), (1.15, 10.0), (1.8, 0.0), (2.45, 10.0), (3.2, 0.0), (3.23, 10.0)] {
            let cap = 100.0 / half.sqrt();
            let b = move |t: f64| -down + cap * t.sqrt() * (1.0 - t / (4.0 * half));
            let (peak, chain, quadratic) = chain_and_quadratic(sigma, width, &b);
            let label = format!("σ {sigma}, down {down}: {chain:?} {quadratic:?} vs {peak}");
            assert!((chain.sigma_px - sigma).abs() <= 0.06, "{label}");
            assert!((chain.offset_px - peak).abs() <= 0.1, "{label}");
            assert!(peak - quadratic.offset_px > 0.5, "{label}");
        }
    }

    /// The gradient maximum of a blurred √ onset without a step lies 0.765 σ inside the toe
    /// (the root of `K`).
    #[test]
    fn a_caps_gradient_maximum_lies_three_quarters_of_the_blur_inside() {
        let (mut lo, mut hi) = (0.0, 2.0);
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if ridge_kernel(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        assert!((lo - 0.765).abs() < 0.002, "{lo}");
        let sigma = 1.5;
        let peak = gradient_maximum(sigma, &|t: f64| 50.0 * t.sqrt());
        assert!((peak / sigma - lo).abs() < 0.01, "{peak} vs {}", lo * sigma);
    }

    /// A flat plateau has no offset; one sloping up towards the edge (a lit neighbour) puts the
    /// maximum outside the toe; a step that is not positive, or a profile too short for the
    /// levels, gives none.
    #[test]
    fn the_offsets_sign_follows_the_slope_and_short_profiles_give_none() {
        let flat = |_: f64| 80.0;
        let falling = |t: f64| 80.0 - 2.0 * t;
        // Sampled from the gradient maximum, `peak` from the toe.
        let sample_from = |b: &dyn Fn(f64) -> f64, n: usize, peak: f64| -> Vec<f64> {
            (0..n).map(|i| blurred(i as f64 - 8.0 + peak, 1.2, b)).collect()
        };
        let sample = |b: &dyn Fn(f64) -> f64, n: usize| sample_from(b, n, 0.0);
        let level = gradient_offset(&sample(&flat, 48), 8, 40.0, 1.17).unwrap();
        assert!(level.offset_px.abs() < 0.01, "{level:?}");
        let expected = -1.2f64.powi(2) * 2.0 / 80.0;
        let outward = gradient_offset(&sample_from(&falling, 48, expected), 8, 40.0, 1.17).unwrap();
        assert!((outward.offset_px - expected).abs() < 0.01, "{outward:?} vs {expected}");
        let dark: Vec<f64> = sample(&flat, 48).iter().map(|v| -v).collect();
        assert_eq!(gradient_offset(&dark, 8, 40.0, 1.17), None);
        assert_eq!(gradient_offset(&sample(&flat, 48), 8, 8.0, 1.17), None);
        assert_eq!(gradient_offset(&sample(&flat, 48)[7..], 1, 40.0, 1.17), None);
    }

    /// The plateau quadratic's stated variances of its level and slope at the edge match their
    /// scatter over noisy plateaus (white noise, 3 000 draws) within 10 %.
    #[test]
    fn the_plateau_fits_variances_match_their_scatter() {
        let mut rng = crate::base::rng::Rng::new(7);
        let (mut levels, mut slopes, mut level_var, mut slope_var) = (Vec::new(), Vec::new(), 0.0, 0.0);
        let draws = 3000;
        for _ in 0..draws {
            let y: Vec<f64> = (0..=40).map(|x| 100.0 + 0.5 * x as f64 - 0.01 * (x * x) as f64 + rng.normal()).collect();
            let fit = quadratic_at_zero(3, 40, &|x: i64| y.get(usize::try_from(x).ok()?).copied()).unwrap();
            levels.push(fit.level);
            slopes.push(fit.slope);
            level_var += fit.level_var / draws as f64;
            slope_var += fit.slope_var / draws as f64;
        }
        let scatter = |v: &[f64]| crate::base::stats::mean_std(v).1.unwrap();
        for (name, got, stated) in
            [("level", scatter(&levels), level_var.sqrt()), ("slope", scatter(&slopes), slope_var.sqrt())]
        {
            assert!((stated / got - 1.0).abs() < 0.1, "{name}: stated {stated}, scatter {got}");
        }
    }

    /// The quadratic path's offset noise, propagated from the profile's levels, matches the
    /// offset's scatter over noisy profiles of a blurred step onto a sloped plateau (0.5 levels
    /// of white noise on a step of 60, 2 000 draws) within 15 %.
    #[test]
    fn the_quadratic_offsets_noise_matches_its_scatter() {
        let (sigma, slope) = (1.5, 0.3);
        let b = move |t: f64| 60.0 + slope * t;
        let peak = gradient_maximum(sigma, &b);
        let clean: Vec<f64> = (0..48).map(|i| blurred(i as f64 - 8.0 + peak, sigma, &b)).collect();
        let mut rng = crate::base::rng::Rng::new(11);
        let (mut offsets, mut noise_var) = (Vec::new(), 0.0);
        let draws = 2000;
        for _ in 0..draws {
            let profile: Vec<f64> = clean.iter().map(|v| v + 0.5 * rng.normal()).collect();
            let at = |x: i64| profile.get(usize::try_from(x + 8).ok()?).copied();
            let o = quadratic_offset(&at, 8, 39, 40.0, 1.17).unwrap();
            offsets.push(o.offset_px);
            // Less the share of the offset itself.
            noise_var += (o.offset_u_px.powi(2) - (QUADRATIC_OFFSET_U_SHARE * o.offset_px).powi(2)) / draws as f64;
        }
        let scatter = crate::base::stats::mean_std(&offsets).1.unwrap();
        assert!((noise_var.sqrt() / scatter - 1.0).abs() < 0.15, "stated {}, scatter {scatter}", noise_var.sqrt());
    }

    /// A slope outside the edge, which the quadratic path takes as flat, moves its toe by
    /// `σ²·g/S`: the slope sensitivity's `g/L` share, within 25 % (the step and σ it measures
    /// take the slope in part).
    #[test]
    fn an_outside_slope_moves_the_edge_by_its_share_of_the_sensitivity() {
        let (sigma, outside, step) = (2.0f64, 40.0f64, 60.0f64);
        for g in [-0.4f64, 0.4] {
            // The sharp profile: `outside + g·t` before the toe, `outside + step` after it.
            let sharp = move |t: f64| if t < 0.0 { outside + g * t } else { outside + step };
            let blur = |x: f64| -> f64 {
                let n = 4000;
                let dt = 14.0 * sigma / n as f64;
                (0..n)
                    .map(|k| x - 7.0 * sigma + (k as f64 + 0.5) * dt)
                    .map(|t| sharp(t) * normal_density((x - t) / sigma))
                    .sum::<f64>()
                    * dt
                    / sigma
            };
            let (dx, h) = (0.002, 0.05);
            let peak = (0..=(2.0 * sigma / dx) as usize)
                .map(|i| -sigma + i as f64 * dx)
                .max_by(|a, b| (blur(a + h) - blur(a - h)).total_cmp(&(blur(b + h) - blur(b - h))))
                .unwrap();
            let profile: Vec<f64> = (0..60).map(|i| blur(i as f64 - 12.0 + peak)).collect();
            let got = gradient_offset(&profile, 12, 47.0, 2.0).unwrap();
            let error = got.offset_px - peak;
            let expected = g / (outside + step) * got.slope_sensitivity_px2();
            assert!((error / expected - 1.0).abs() < 0.25, "g {g}: error {error}, expected {expected}, {got:?}");
        }
    }
}
