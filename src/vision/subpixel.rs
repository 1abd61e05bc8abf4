//! Step 9 (beyond the dissertation): sub-pixel edge refinement.
//!
//! The Hough transform quantises an edge to its ρ bin, and the edge of the thresholded mask
//! sits where the intensity crosses `T`, not where the bead ends. This stage moves each of
//! the two measured edge lines onto the intensity edge of the smoothed image:
//! 1. sample the line every `step_px` within `half_length_px` of the measuring line, starting
//!    on it and tracking outwards;
//! 2. at each sample, read the profile across the line (bilinear) and take its derivative
//!    towards the bead interior (the side C0 is on; rising for a bright bead);
//! 3. the strongest derivative within `search_px` of where the previous sample found the edge
//!    (within 2 × `search_px` of the Hough line, 3 × with `edge = "toe"`, for the first) is the edge; a parabola through it and its two
//!    neighbours places it to a fraction of a pixel; for the first, an edge outside the line
//!    within `reach_px` at least [`REACH_RATIO`] times as strong is taken instead (a faint edge
//!    whose bead ramps towards it: the threshold cut the ramp, inside it); where the first's
//!    maximum lies on its outer end, the search climbs outwards (`climb`);
//!    3b. with `edge = "toe"`, the profiles across the edge at those points, each
//!    read from its own point, are averaged and the bead's toe is fitted to the mean
//!    ([`crate::vision::edge_model`]); every point moves by the toe's offset from the
//!    gradient maximum; with `edge = "gradient"` the same fit only sizes the uncertainty's
//!    model term (how far the gradient maximum lies from the toe);
//! 4. fit a line to those points by total least squares, drop points more than
//!    `max_residual_px` off it, fit again.
//!
//! The edge is the bead's toe, where the bead meets the substrate. The gradient maximum is the
//! inflection of a blurred step, the toe of a bead whose brightness is level up to its edge;
//! a bead whose brightness falls off towards its toes (a rounded cross-section) has its
//! gradient maximum inside the toe, by up to the blur and more, which the fitted toe is not.
//! The mean profile runs `outside_px` outside the edge and up to `inside_px` inside it
//! (within 0.6 and 0.7 of the distance to C0), so a narrow bead's is short.

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::base::grid::{Plane, PointPx};
use crate::base::stats;
use crate::vision::codec::BlockJumps;
use crate::vision::curvature::CurveMoments;
use crate::vision::edge_model::{self, PlateauTerms};
use crate::vision::lines::EdgeLine;
use crate::vision::threshold::Polarity;

/// The `[subpixel]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SubpixelParams {
    /// Refine edges; `false` keeps the dissertation's pipeline (Hough lines as they are).
    pub enabled: bool,
    /// Length of edge used on each side of the measuring line, mm on the substrate (at least
    /// 3 px). In millimetres because the bead changes over millimetres, whatever the camera.
    pub half_length_mm: f64,
    /// Spacing of the samples along the edge, px.
    pub step_px: f64,
    /// How far across the line the edge is searched, px.
    pub search_px: f64,
    /// Points further than this from the first fit are dropped, px.
    pub max_residual_px: f64,
    /// Fewest points for a fit; with fewer the Hough line is kept.
    pub min_points: usize,
    /// The edge model's term in a refined gradient edge's uncertainty, px, with
    /// `model_term = "fixed"`, on a sharp and strong edge of 7 points (`·√(7/n)` on one of `n`:
    /// what few residuals cannot show of their own noise); a softer or weaker one's grows with
    /// step 9c's `σ²·L/S` ([`sensitivity_u_px`]); unused where the toe is fitted.
    pub model_u_px: f64,
    /// Standard uncertainty of an edge left unrefined (a Hough line: its ρ bin and the
    /// threshold level's distance from the bead's toe), px.
    pub unrefined_u_px: f64,
    /// The edge model: the gradient maximum (`gradient`, the default), or the bead's toe
    /// fitted to the mean profile (`toe`), for beads whose brightness falls off towards
    /// their toes.
    pub edge: EdgeModel,
    /// Length of the mean profile outside the edge, px (at most `outside_share` of the
    /// distance to C0).
    pub outside_px: f64,
    /// Length of the mean profile inside the edge, px (at most `inside_share` of the distance
    /// to C0).
    pub inside_px: f64,
    /// How the edge model's term of a gradient edge's uncertainty is sized: `model_u_px` alone
    /// (`fixed`, the default), or also from the toe fitted to its mean profile (`fit`: the
    /// fit's uncertainty and the distance from the gradient maximum to the toe), at the cost of
    /// a fit per edge (about as much as the rest of the frame's steps). A toe edge's term is
    /// always its fit's.
    pub model_term: ModelTerm,
    /// The mean profile outside the edge at most this share of the distance to C0 (the toe fit,
    /// step 3b), and step 9c's outside a rising boundary to an earlier bead at most this share
    /// of half the pair's width.
    pub outside_share: f64,
    /// The mean profile inside the edge at most this share of the distance to C0.
    pub inside_share: f64,
    /// How far outside an edge line a stronger edge is looked for, as a share of the pair's
    /// width at C0 (0: not at all). The thresholded mask's edge can lie well inside a faint
    /// edge whose bead brightness ramps towards it; the intensity step outside it, at least
    /// [`REACH_RATIO`] times as strong as any within the first search, is then the edge.
    pub reach_share: f64,
    /// Move each gradient edge of a pair onto the toe by the offset the slope of the bead's
    /// brightness next to it gives the gradient maximum ([`slope_offset`], step 9c): a bead
    /// whose brightness falls off towards its toes has its gradient maximum `σ²·b/S` inside.
    pub slope_correction: bool,
    /// Step 9c's mean profile outside a free edge or a falling boundary to an earlier bead, at
    /// most this share of half the pair's width (above 0, at most 2). A narrow bead's edge
    /// blurred by more than a pixel needs 2σ and a sample outside it for the outside level (on
    /// the 0.445 mm/px camera a bead is 15 px wide, its gradient edges about 12 px apart). A
    /// rising boundary (an earlier bead brighter than the toe) keeps `outside_share`: beyond
    /// it lies that bead's dome, whose fall a longer outside level takes in.
    pub slope_outside_share: f64,
}

/// The fixed model term's slope-sensitivity part at the reference sensitivity
/// [`SENSITIVITY_REFERENCE_PX2`], px ([`sensitivity_u_px`]).
pub const SENSITIVITY_U_PX: f64 = 0.01;
/// The reference slope sensitivity `σ²·L/S`, px²: an edge of σ 1.4 px whose brighter level is
/// 1.9 times its step (the default recordings' free edges).
pub const SENSITIVITY_REFERENCE_PX2: f64 = 1.4 * 1.4 * 1.9;
/// How the sensitivity part grows with `σ²·L/S` (its power).
pub const SENSITIVITY_U_POWER: f64 = 1.5;
/// The points of an edge whose fixed model term is `model_u_px` itself (the NIT camera's
/// beads: a line of 7 points); an edge of `n` points has `model_u_px·√(7/n)`.
pub const MODEL_U_REFERENCE_POINTS: f64 = 7.0;

/// The fixed model term's part from a gradient edge's slope sensitivity `σ²·L/S`
/// ([`edge_model::GradientOffset::slope_sensitivity_px2`], px²), px: a slope across the edge
/// that the levels do not show moves the gradient maximum in proportion to it, and what such
/// slopes leave grows faster than the sensitivity (a soft edge and a weak step also place
/// their gradient maximum less sharply): [`SENSITIVITY_U_PX`] at the reference, as its
/// [`SENSITIVITY_U_POWER`] beyond (an edge blurred by 3 px, σ 3.1 px, about 0.12 px; the weak
/// boundary to a bright earlier bead, σ 1.3 px and `L/S` about 14, about 0.16 px). Chosen with
/// the floor's √(7/n) on the recordings of docs/accuracy.md ("Uncertainty").
pub fn sensitivity_u_px(slope_sensitivity_px2: f64) -> f64 {
    SENSITIVITY_U_PX * (slope_sensitivity_px2.max(0.0) / SENSITIVITY_REFERENCE_PX2).powf(SENSITIVITY_U_POWER)
}

/// How much stronger (derivative into the bead) an edge outside the first search must be than
/// every one within it to be taken instead ([`SubpixelParams::reach_share`]).
pub const REACH_RATIO: f64 = 1.5;

/// How a gradient edge's model term is sized (`[subpixel] model_term`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelTerm {
    /// `model_u_px`.
    Fixed,
    /// From the toe fit: its uncertainty and its distance from the gradient maximum.
    Fit,
}

/// Where on the profile across an edge the edge is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeModel {
    /// The bead's toe, fitted to the mean profile across the edge ([`edge_model::fit_toe`]).
    Toe,
    /// The gradient maximum (the inflection of a blurred step).
    Gradient,
}

impl SubpixelParams {
    /// The spacing of the samples along an edge, px: `step_px`, at least 0.25 px.
    pub fn sample_step_px(&self) -> f64 {
        self.step_px.max(LEAST_STEP_PX)
    }

    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check::positive("half_length_mm", self.half_length_mm)?;
        check::positive("step_px", self.step_px)?;
        let s = self.search_px;
        check::require((1.0..=50.0).contains(&s), "search_px", s, "must be 1 to 50")?;
        check::positive("max_residual_px", self.max_residual_px)?;
        let m = self.model_u_px;
        check::require(m.is_finite() && m >= 0.0, "model_u_px", m, "must be 0 or positive")?;
        let u = self.unrefined_u_px;
        check::require(u.is_finite() && u > 0.0, "unrefined_u_px", u, "must be positive")?;
        check::positive("outside_px", self.outside_px)?;
        check::positive("inside_px", self.inside_px)?;
        let o = self.outside_share;
        check::require(o > 0.0 && o <= 2.0, "outside_share", o, "must be above 0 and at most 2")?;
        let i = self.inside_share;
        check::require(i > 0.0 && i <= 1.0, "inside_share", i, "must be above 0 and at most 1")?;
        let r = self.reach_share;
        check::require((0.0..=0.5).contains(&r), "reach_share", r, "must be 0 to 0.5")?;
        let so = self.slope_outside_share;
        check::require(so > 0.0 && so <= 2.0, "slope_outside_share", so, "must be above 0 and at most 2")?;
        Ok(())
    }
}

impl Default for SubpixelParams {
    fn default() -> Self {
        SubpixelParams {
            enabled: true,
            half_length_mm: 1.0,
            step_px: 1.0,
            search_px: 3.0,
            max_residual_px: 1.0,
            min_points: 6,
            model_u_px: 0.03,
            unrefined_u_px: 1.0,
            edge: EdgeModel::Gradient,
            outside_px: 10.0,
            inside_px: 30.0,
            model_term: ModelTerm::Fixed,
            outside_share: 0.6,
            inside_share: 0.7,
            reach_share: 0.5,
            slope_correction: true,
            slope_outside_share: 0.8,
        }
    }
}

/// Refines `line` onto the intensity edge of `smoothed` (step 9). `c0` (ROI px) marks the bead
/// interior side; `mm_per_px` converts `half_length_mm`; `reach_px` is how far outside the line
/// a stronger edge is looked for (0: not at all; [`SubpixelParams::reach_share`] of the pair's
/// width); `grid_origin` is the frame position of the ROI's corner (where a block codec's
/// grid lies, [`SubpixelEdge::block_jumps`]); `noise_inflation` is how much the smoothing's
/// own correlation inflates the variance of a mean of points `step_px` apart along the edge
/// ([`crate::vision::gaussian::GaussianParams::noise_inflation`]): the line fit's variance is
/// inflated by at least it ([`SubpixelEdge::of`]). Returns the line with its uncertainty at C0's
/// measuring line, or `None` when too few edge points were found.
#[allow(clippy::too_many_arguments)] // the stage's inputs, each a different quantity
pub fn refine_edge(
    smoothed: &Plane,
    line: &EdgeLine,
    c0: PointPx,
    polarity: Polarity,
    mm_per_px: f64,
    reach_px: f64,
    grid_origin: PointPx,
    noise_inflation: f64,
    params: &SubpixelParams,
) -> Option<SubpixelEdge> {
    let frame = ProfileFrame::of(line, c0, polarity);
    // `sign` turns "derivative along the normal" into "derivative into the bead".
    let ProfileFrame { foot, along, normal, inward, sign } = frame;
    let radius = params.search_px.max(1.0).ceil() as i64;
    let step = params.sample_step_px();
    let half_length_px = (params.half_length_mm / mm_per_px).max(3.0);
    let n_steps = (half_length_px / step).floor() as i64;

    // 1.–3. Edge points, tracked outwards from the measuring line: each sample searches
    // around the offset found at the previous one, so curved edges and gradual width
    // changes are followed.
    let mut points: Vec<PointPx> = Vec::new();
    // (along, across) offsets from the foot of each point, for step 3b.
    let mut located: Vec<(f64, f64)> = Vec::new();
    let mut buffer = vec![0f64; (2 * FIRST_SEARCH_FACTOR_TOE * radius + 3) as usize];
    let locate = |buffer: &mut Vec<f64>, s: f64, predicted: f64, radius: i64| -> Search {
        let base = PointPx::new(foot.x + s * along.x, foot.y + s * along.y);
        let profile = &mut buffer[..(2 * radius + 3) as usize];
        for (i, v) in profile.iter_mut().enumerate() {
            let o = predicted + i as f64 - (radius + 1) as f64;
            match smoothed.bilinear(base.x + o * normal.x, base.y + o * normal.y) {
                Some(level) => *v = level,
                None => return Search::Missed,
            }
        }
        let deriv = |j: usize| sign * (profile[j + 1] - profile[j - 1]) * 0.5;
        let (mut best_j, mut best) = (0usize, 0.0f64);
        for j in 1..profile.len() - 1 {
            let d = deriv(j);
            if d > best {
                best = d;
                best_j = j;
            }
        }
        // A maximum on the end of the search range is not a located edge, but it says which
        // way the derivative rises.
        let offset = |j: usize| predicted + j as f64 - (radius + 1) as f64;
        if best <= 0.0 {
            return Search::Missed;
        }
        if best_j <= 1 || best_j >= profile.len() - 2 {
            return Search::Rising(offset(best_j));
        }
        let delta = parabola_peak(deriv(best_j - 1), best, deriv(best_j + 1));
        Search::Found(offset(best_j) + delta)
    };
    // The Hough line can be a few px off where the edge bends: the first search is twice as
    // wide; three times with the toe model, as the Hough line of a bead whose brightness falls
    // off towards its toe lies far inside it.
    let to_c0_px = line.signed_distance(c0).abs();
    let first_factor = if params.edge == EdgeModel::Toe { FIRST_SEARCH_FACTOR_TOE } else { 2 };
    let first_window = first_factor * radius;
    let start = match stronger_outside(smoothed, &frame, first_window as f64, reach_px, step) {
        Some(outside) => outside,
        None => climb(|predicted| locate(&mut buffer, 0.0, predicted, first_window), first_window, to_c0_px, inward)?,
    };
    points.push(PointPx::new(foot.x + start * normal.x, foot.y + start * normal.y));
    located.push((0.0, start));
    for dir in [1.0, -1.0] {
        let mut predicted = start;
        let mut misses = 0;
        for k in 1..=n_steps {
            let s = dir * k as f64 * step;
            match locate(&mut buffer, s, predicted, radius).found() {
                Some(o) => {
                    predicted = o;
                    misses = 0;
                    points.push(PointPx::new(foot.x + s * along.x + o * normal.x, foot.y + s * along.y + o * normal.y));
                    located.push((s, o));
                }
                None => {
                    misses += 1;
                    if misses > 2 {
                        break;
                    }
                }
            }
        }
    }

    // 3b. The toe, from the mean profile across the edge. With the gradient maximum the toe
    // fit only gives the model term of the uncertainty: how far the two models disagree.
    let fitted_toe = params.edge == EdgeModel::Toe || params.model_term == ModelTerm::Fit;
    let toe = if fitted_toe { toe_shift(smoothed, &located, &frame, to_c0_px, params) } else { None };
    let (model_u_px, toe_inward_px) = match (params.edge, toe) {
        (EdgeModel::Toe, Some(t)) => {
            for p in points.iter_mut() {
                *p = PointPx::new(p.x + t.shift_px * normal.x, p.y + t.shift_px * normal.y);
            }
            (t.model_u_px(), None)
        }
        (EdgeModel::Gradient, Some(t)) => (t.model_u_px(), Some(inward * t.shift_px)),
        (EdgeModel::Toe, None) => (UNFITTED_MODEL_U_PX, None),
        (EdgeModel::Gradient, None) => (params.model_u_px, None),
    };
    let fixed_term = params.edge == EdgeModel::Gradient && toe.is_none();

    // 4. Fit, trim, fit again.
    let first = fit_line(&points, line.theta_rad)?;
    let kept: Vec<PointPx> =
        points.iter().copied().filter(|p| first.signed_distance(*p).abs() <= params.max_residual_px).collect();
    if kept.len() < params.min_points.max(2) {
        return None;
    }
    let fitted = fit_line(&kept, line.theta_rad)?;
    let fitted = EdgeLine { votes: line.votes, ..fitted };
    // The fixed term's floor: what a few residuals cannot show of their own noise, as a line
    // term falls with its points.
    let model_u_px =
        if fixed_term { model_u_px * (MODEL_U_REFERENCE_POINTS / kept.len() as f64).sqrt() } else { model_u_px };
    Some(SubpixelEdge::of(fitted, &kept, c0, model_u_px, toe_inward_px, grid_origin, noise_inflation))
}

/// A refined edge (step 9) with how well its place is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubpixelEdge {
    /// The fitted line, ROI px.
    pub line: EdgeLine,
    /// The line fit's statistical part of the uncertainty of its place across itself where the
    /// measuring line through C0 crosses it, px.
    pub line_u_px: f64,
    /// The edge model's term, px: `model_u_px·√(7/n)` of the edge's `n` points, or the toe
    /// fit's own uncertainty.
    pub model_u_px: f64,
    /// For a gradient edge whose toe was fitted (`model_term = "fit"`): where the toe lies from
    /// the line, px towards the interior (negative: outside it), a term of the uncertainty.
    pub toe_inward_px: Option<f64>,
    /// The points' moments about the line, for the bend the pair's edges share (step 9d).
    pub moments: CurveMoments,
    /// The jumps of the points' residuals at a block codec's boundaries and within its blocks
    /// (step 11's codec term).
    pub block_jumps: BlockJumps,
}

impl SubpixelEdge {
    /// The uncertainty of `line`, fitted to `points`, at the foot of `c0` on it.
    ///
    /// The line's offset at along-line position `s = 0` (the measuring line) from a straight
    /// fit of `n` points at positions `sᵢ` with residual variance `σ² = Σrᵢ²/(n − 2)` has the
    /// variance `σ²(1/n + s̄²/Σ(sᵢ − s̄)²)`. Neighbouring points share image noise (the
    /// Gaussian of step 3 and the bead's ripples span several samples), so `n` is the effective
    /// count `n(1 − r₁)/(1 + r₁)`, `r₁` the lag-1 autocorrelation of the residuals in order
    /// along the line (clamped to 0 to 0.95), but never more than `n / noise_inflation`: the
    /// smoothing's own correlation, which a few residuals cannot show (seven points of a
    /// narrow bead's edge give a lag-1 estimate near 0 whatever their correlation).
    /// `model_u_px` stands for what those residuals cannot show: the edge model's own error
    /// on the mean profile (step 3b). `grid_origin` is the frame position of the points'
    /// origin (the ROI's corner), where a block codec's grid lies.
    pub fn of(
        line: EdgeLine,
        points: &[PointPx],
        c0: PointPx,
        model_u_px: f64,
        toe_inward_px: Option<f64>,
        grid_origin: PointPx,
        noise_inflation: f64,
    ) -> SubpixelEdge {
        let foot = line.foot(c0);
        let along = line.direction();
        let mut located: Vec<(f64, f64, PointPx)> = points
            .iter()
            .map(|p| {
                let s = (p.x - foot.x) * along.x + (p.y - foot.y) * along.y;
                (s, line.signed_distance(*p), PointPx::new(p.x + grid_origin.x, p.y + grid_origin.y))
            })
            .collect();
        located.sort_by(|a, b| a.0.total_cmp(&b.0));
        let samples: Vec<(f64, f64)> = located.iter().map(|&(s, r, _)| (s, r)).collect();
        SubpixelEdge {
            line,
            line_u_px: offset_variance(&samples, noise_inflation).sqrt(),
            model_u_px: model_u_px.max(0.0),
            toe_inward_px,
            moments: CurveMoments::of(&samples),
            block_jumps: BlockJumps::of(&located, along),
        }
    }

    /// Standard uncertainty of the line's place at the measuring line once moved `moved_out_px`
    /// outwards with the standard uncertainty `move_u_px` (step 9c; 0 and 0: as refined), px:
    /// the statistical part, the model's term, the distance left to a fitted toe and the
    /// move's own, combined in quadrature. `slope_sensitivity_px2` is step 9c's `σ²·L/S` of
    /// the edge (0: not measured): with the fixed term (no toe fitted) the model's term is
    /// [`sensitivity_u_px`] of it where that is more than `model_u_px`.
    pub fn offset_u_px(&self, moved_out_px: f64, move_u_px: f64, slope_sensitivity_px2: f64) -> f64 {
        let to_toe = self.toe_inward_px.map_or(0.0, |t| t + moved_out_px);
        let model_u_px = match self.toe_inward_px {
            None => self.model_u_px.max(sensitivity_u_px(slope_sensitivity_px2)),
            Some(_) => self.model_u_px,
        };
        self.line_u_px.hypot(model_u_px).hypot(to_toe).hypot(move_u_px)
    }
}

/// Variance of a fitted line's offset at `s = 0`, px², from `(sᵢ, rᵢ)` in order of `s`:
/// along-line positions and residuals, inflated by their correlation, at least by
/// `least_inflation`. Infinite with fewer than 3 points or no spread.
fn offset_variance(samples: &[(f64, f64)], least_inflation: f64) -> f64 {
    let n = samples.len();
    if n < 3 {
        return f64::INFINITY;
    }
    let nf = n as f64;
    let sigma2 = samples.iter().map(|(_, r)| r * r).sum::<f64>() / (nf - 2.0);
    let s_mean = samples.iter().map(|(s, _)| s).sum::<f64>() / nf;
    let sss: f64 = samples.iter().map(|(s, _)| (s - s_mean).powi(2)).sum();
    if sss <= 0.0 {
        return f64::INFINITY;
    }
    let inflation = stats::correlation_inflation(samples.iter().map(|p| p.1)).max(least_inflation);
    sigma2 * (1.0 / nf + s_mean * s_mean / sss) * inflation
}

/// Where the profiles across an edge are read: the foot of C0 on the line, the directions
/// along it and across it, and the signs towards the interior and of a bright bead.
struct ProfileFrame {
    foot: PointPx,
    along: PointPx,
    normal: PointPx,
    /// +1 if the interior is along `normal`, else −1.
    inward: f64,
    /// `inward`, negated for a dark bead: the profile's sign that makes the bead bright.
    sign: f64,
}

impl ProfileFrame {
    /// The frame of `line` with `c0` on its interior side, for a bead of `polarity`.
    fn of(line: &EdgeLine, c0: PointPx, polarity: Polarity) -> ProfileFrame {
        let inward = inward_sign(line, c0);
        let sign = inward * if polarity == Polarity::Bright { 1.0 } else { -1.0 };
        ProfileFrame { foot: line.foot(c0), along: line.direction(), normal: line.normal(), inward, sign }
    }

    /// The mean of the profiles across the line at `points` (`(s, o)`: `s` px along the line
    /// from the foot, `o` px across it along `normal`), each sampled 1 px apart from `lo` to
    /// `hi` px towards the interior from its point, the bead bright; a profile that leaves
    /// the image is left out. `None` with fewer than [`MIN_PROFILES`] profiles.
    fn mean_profile(
        &self,
        smoothed: &Plane,
        points: impl IntoIterator<Item = (f64, f64)>,
        (lo, hi): (i64, i64),
    ) -> Option<Vec<f64>> {
        let n = usize::try_from(hi - lo + 1).ok()?;
        let mut sum = vec![0.0f64; n];
        let mut profile = vec![0.0f64; n];
        let mut count = 0usize;
        'points: for (s, o) in points {
            let base = PointPx::new(self.foot.x + s * self.along.x, self.foot.y + s * self.along.y);
            for (k, v) in profile.iter_mut().enumerate() {
                let across = o + self.inward * (lo + k as i64) as f64;
                match smoothed.bilinear(base.x + across * self.normal.x, base.y + across * self.normal.y) {
                    Some(level) => *v = self.sign * self.inward * level,
                    None => continue 'points,
                }
            }
            for (a, v) in sum.iter_mut().zip(&profile) {
                *a += v;
            }
            count += 1;
        }
        (count >= MIN_PROFILES).then(|| sum.iter().map(|v| v / count as f64).collect())
    }
}

/// Profiles across the line averaged for [`stronger_outside`]: at the measuring line and this
/// many steps either side of it.
const REACH_PROFILES_EACH_SIDE: i64 = 2;

/// The offset (px along `normal`) of an edge outside the line, beyond `window_px` and within
/// `reach_px` of it, that is at least [`REACH_RATIO`] times as strong as the strongest within
/// `window_px` on the mean profile across the line at the measuring line; `None` when there
/// is none, when nothing within `window_px` rises into the bead, or when the first search
/// leaves the image (the reach ends where the profile does). The derivative is taken into the bead, so an
/// edge of the other polarity does not count.
fn stronger_outside(smoothed: &Plane, f: &ProfileFrame, window_px: f64, reach_px: f64, step_px: f64) -> Option<f64> {
    let (window, reach) = (window_px.ceil() as i64, reach_px.floor() as i64);
    if reach <= window + 1 {
        return None;
    }
    // Offsets `t` px outwards (against `inward`), from −window − 1 to reach + 1; the reach
    // ends where a profile leaves the image (the first search must fit).
    let mut n = (window + reach + 3) as usize;
    let mut mean = vec![0.0f64; n];
    for k in -REACH_PROFILES_EACH_SIDE..=REACH_PROFILES_EACH_SIDE {
        let s = k as f64 * step_px;
        let base = PointPx::new(f.foot.x + s * f.along.x, f.foot.y + s * f.along.y);
        for (i, v) in mean.iter_mut().enumerate().take(n) {
            let o = -f.inward * (i as i64 - window - 1) as f64;
            match smoothed.bilinear(base.x + o * f.normal.x, base.y + o * f.normal.y) {
                Some(level) => *v += level,
                None if i as i64 > 2 * window + 3 => {
                    n = i;
                    break;
                }
                None => return None,
            }
        }
    }
    mean.truncate(n);
    // Into the bead is towards smaller `t`: the derivative in `t`, negated, times the sign
    // that makes the bead bright (`sign` is `inward`'s, for derivatives along `normal`).
    let into_bead = f.sign * f.inward;
    let deriv = |i: usize| -into_bead * (mean[i + 1] - mean[i - 1]) * 0.5;
    let t_of = |i: usize| i as i64 - window - 1;
    let (mut within, mut best, mut best_i) = (0.0f64, 0.0f64, 0usize);
    for i in 1..n - 1 {
        let d = deriv(i);
        if t_of(i).abs() <= window {
            within = within.max(d);
        } else if t_of(i) > window && d > best {
            best = d;
            best_i = i;
        }
    }
    // A line with no edge of its polarity near it (a spurious line) is not moved.
    if within <= 0.0 || best < REACH_RATIO * within || best_i <= 1 || best_i >= n - 2 {
        return None;
    }
    let delta = parabola_peak(deriv(best_i - 1), best, deriv(best_i + 1));
    // Back to an offset along `normal`.
    Some(-f.inward * (t_of(best_i) as f64 + delta))
}

/// One search across an edge for the strongest derivative into the bead.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Search {
    /// The maximum within the range, px across the line (to a fraction by its parabola).
    Found(f64),
    /// The maximum on an end of the range, px across the line: the derivative may still rise
    /// beyond it.
    Rising(f64),
    /// No derivative into the bead in range, or the range left the image.
    Missed,
}

impl Search {
    /// The edge's offset, if the search found one.
    fn found(self) -> Option<f64> {
        match self {
            Search::Found(o) => Some(o),
            _ => None,
        }
    }
}

/// The first sample's edge (step 3): `search(centre)` searches a range of `window_px` either
/// side of `centre` px across the line; where its maximum lies on the range's outer end (away
/// from the interior, which lies towards the sign of `inward`), the range's centre moves there
/// and it searches again, up the derivative, until it finds a maximum within the range. The
/// centre moves at most [`CLIMB_SHARE`] of `to_c0_px` (the line's distance to C0) from the
/// line, so the edge found lies within that and a range's half width of it. The thresholded
/// mask's edge of a bead whose brightness falls off towards its toes lies far inside the toe,
/// where the derivative rises outwards over many px; inwards nothing of the kind is expected
/// (a maximum on the inner end is the bead's own texture or an earlier bead's boundary).
fn climb(mut search: impl FnMut(f64) -> Search, window_px: i64, to_c0_px: f64, inward: f64) -> Option<f64> {
    let limit = CLIMB_SHARE * to_c0_px;
    let mut centre = 0.0;
    // Each step moves the centre by `window_px` (to the range's end); the limit bounds their
    // count.
    for _ in 0..=(limit / window_px.max(1) as f64).ceil() as usize {
        match search(centre) {
            Search::Found(o) => return Some(o),
            Search::Rising(at) if (at - centre) * inward < 0.0 && at.abs() <= limit => centre = at,
            Search::Rising(_) | Search::Missed => return None,
        }
    }
    None
}

/// Where the parabola through three equally spaced samples `a, b, c` (`b` the largest) peaks,
/// in samples from `b` (within ±0.5; 0 when they make no peak).
fn parabola_peak(a: f64, b: f64, c: f64) -> f64 {
    let denom = a - 2.0 * b + c;
    if denom < 0.0 {
        (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// The first sample's search range with the toe model, in `search_px` (twice it with the
/// gradient maximum).
const FIRST_SEARCH_FACTOR_TOE: i64 = 3;
/// How far the first sample's search climbs the derivative from the line ([`climb`]), as a
/// share of the line's distance to C0.
const CLIMB_SHARE: f64 = 0.5;
/// Fewest points whose profiles make the mean profile.
const MIN_PROFILES: usize = 3;
/// Shortest mean profile on either side of the edge, px.
const MIN_PROFILE_SIDE_PX: f64 = 3.0;
/// A mean profile at least this long inside the edge shows the plateau's curvature
/// ([`PlateauTerms::Full`]).
const FULL_TERMS_INSIDE_PX: f64 = 12.0;

/// The term a short profile's toe fit adds to its own uncertainty, px: what its few samples
/// beyond the model's parameters cannot show (the narrow NIT beads).
const SHORT_PROFILE_U_PX: f64 = 0.05;

/// The model term of a toe edge whose toe could not be fitted (too short a profile:
/// the points stay on the gradient maximum), px.
const UNFITTED_MODEL_U_PX: f64 = 0.25;

/// The toe fitted to an edge's mean profile.
#[derive(Clone, Copy, Debug)]
struct ToeShift {
    /// From the gradient maxima to the toe, px along `normal`.
    shift_px: f64,
    /// The toe's standard uncertainty from the fit, px.
    u_px: f64,
    /// Whether the profile was short ([`PlateauTerms::Short`]).
    short: bool,
}

impl ToeShift {
    /// The edge model's term, px: the fit's uncertainty, combined in quadrature with
    /// [`SHORT_PROFILE_U_PX`] for a short profile, whose few samples beyond the model's
    /// parameters cannot show its misfit.
    fn model_u_px(&self) -> f64 {
        if self.short {
            self.u_px.hypot(SHORT_PROFILE_U_PX)
        } else {
            self.u_px
        }
    }
}

/// Step 3b: the distance (px along `normal`) from the gradient maxima at `located` to the toe
/// fitted to their mean profile, and its uncertainty; `None` (the points stay) with too few
/// profiles or no fit.
fn toe_shift(
    smoothed: &Plane,
    located: &[(f64, f64)],
    f: &ProfileFrame,
    to_c0_px: f64,
    params: &SubpixelParams,
) -> Option<ToeShift> {
    let outside = params.outside_px.min(params.outside_share * to_c0_px).floor();
    let inside = params.inside_px.min(params.inside_share * to_c0_px).floor();
    if outside < MIN_PROFILE_SIDE_PX || inside < MIN_PROFILE_SIDE_PX || located.len() < MIN_PROFILES {
        return None;
    }
    // The mean profile, `j` px from each point towards the interior.
    let (lo, hi) = (-(outside as i64), inside as i64);
    let mean = f.mean_profile(smoothed, located.iter().copied(), (lo, hi))?;
    let x: Vec<f64> = (lo..=hi).map(|j| j as f64).collect();
    let terms = if inside >= FULL_TERMS_INSIDE_PX { PlateauTerms::Full } else { PlateauTerms::Short };
    let fit = edge_model::fit_toe(&x, &mean, terms, to_c0_px)?;
    Some(ToeShift { shift_px: f.inward * fit.toe_px, u_px: fit.toe_u_px, short: terms == PlateauTerms::Short })
}

/// Profiles across an edge averaged for [`slope_offset`]: this far either side of the
/// measuring line, px, 1 px apart (the bead's levels change over millimetres; 17 profiles
/// average the noise and the ripples of a narrow bead).
const SLOPE_PROFILES_HALF_PX: i64 = 8;
/// The blur a sharp camera adds to the pipeline's smoothing, σ px: where [`slope_offset`]'s
/// measurement of σ starts.
pub const OPTICS_SIGMA_START_PX: f64 = 0.6;

/// The least spacing of the samples along an edge, px (`step_px` below it is raised to it).
const LEAST_STEP_PX: f64 = 0.25;

/// What [`slope_offset`] reads beyond [`SubpixelParams`]: where its measurement of σ starts
/// and how far outside the edge its profile may run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlopeProfile {
    /// The blur σ starts from, px (the pipeline's smoothing and [`OPTICS_SIGMA_START_PX`]).
    pub sigma_start_px: f64,
    /// The profile outside the edge at most this share of the pair's half width:
    /// `slope_outside_share`, or `outside_share` on a rising boundary to an earlier bead.
    pub outside_share: f64,
}

/// Step 9c: how far the gradient edge `line` of a pair lies inside the bead's toe
/// ([`edge_model::gradient_offset`] on the mean of the profiles across it near the measuring
/// line, read from `params.outside_px` outside it, at most `profile.outside_share` of the
/// pair's half width, up to the pair's `other` edge or `params.inside_px` inside it, whichever
/// is nearer), starting from the blur `profile.sigma_start_px`.
/// `None` when the profiles leave the image or the levels give no offset.
pub fn slope_offset(
    smoothed: &Plane,
    line: &EdgeLine,
    other: &EdgeLine,
    c0: PointPx,
    polarity: Polarity,
    profile: SlopeProfile,
    params: &SubpixelParams,
) -> Option<edge_model::GradientOffset> {
    let SlopeProfile { sigma_start_px, outside_share } = profile;
    let frame = ProfileFrame::of(line, c0, polarity);
    let interior = other.signed_distance(frame.foot).abs();
    let outside = params.outside_px.min(outside_share * 0.5 * interior).floor().max(0.0) as usize;
    let inside = interior.min(params.inside_px).floor().max(0.0) as usize;
    let along = (-SLOPE_PROFILES_HALF_PX..=SLOPE_PROFILES_HALF_PX).map(|k| (k as f64, 0.0));
    let mean = frame.mean_profile(smoothed, along, (-(outside as i64), inside as i64))?;
    edge_model::gradient_offset(&mean, outside, interior, sigma_start_px)
}

/// +1 if `c0` (the bead's interior) lies on the side of `line`'s normal, else −1.
fn inward_sign(line: &EdgeLine, c0: PointPx) -> f64 {
    if line.signed_distance(c0) >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// `line` moved `offset_px` outwards, away from `c0` (negative: towards it).
pub fn moved_outwards(line: &EdgeLine, c0: PointPx, offset_px: f64) -> EdgeLine {
    let inward = inward_sign(line, c0);
    EdgeLine { rho_px: line.rho_px - inward * offset_px, ..*line }
}

/// Total-least-squares line through `points`, its normal aligned with `theta_ref_rad`.
pub fn fit_line(points: &[PointPx], theta_ref_rad: f64) -> Option<EdgeLine> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.x).sum::<f64>() / n;
    let my = points.iter().map(|p| p.y).sum::<f64>() / n;
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.x - mx, p.y - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    // Direction of largest spread; the normal is orthogonal to it.
    let dir = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let theta = dir + std::f64::consts::FRAC_PI_2;
    if !theta.is_finite() {
        return None;
    }
    let line = EdgeLine { rho_px: mx * theta.cos() + my * theta.sin(), theta_rad: theta, votes: 0 };
    Some(line.aligned_to(theta_ref_rad))
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::base::special::erf;
    use crate::vision::gaussian::{gaussian_blur, GaussianParams};

    /// [`refine_edge`]'s line, the ROI's corner at the frame's origin.
    fn refined(
        plane: &Plane,
        line: &EdgeLine,
        c0: PointPx,
        polarity: Polarity,
        mm_per_px: f64,
        reach_px: f64,
        params: &SubpixelParams,
    ) -> Option<EdgeLine> {
        refine_edge(plane, line, c0, polarity, mm_per_px, reach_px, PointPx::new(0.0, 0.0), 1.0, params).map(|e| e.line)
    }

    /// A bright band between two edges, each a blurred step (erf profile) at a sub-pixel place.
    pub(crate) fn analytic_band(w: usize, h: usize, left: f64, right: f64, tilt_rad: f64) -> Plane {
        let erf_step = |d: f64| 0.5 * (1.0 + erf(d / (0.8 * std::f64::consts::SQRT_2)));
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                let across = x * tilt_rad.cos() + (y - h as f64 / 2.0) * tilt_rad.sin();
                (40.0 + 160.0 * erf_step(across - left) * erf_step(right - across)) as f32
            })
            .collect();
        Plane::from_vec(w, h, data).unwrap()
    }

    #[test]
    fn refined_edges_land_on_the_true_edges() {
        let tilt = 4f64.to_radians();
        let plane = gaussian_blur(&analytic_band(120, 100, 40.3, 77.85, tilt), &GaussianParams::default());
        let c0 = PointPx::new(60.0, 50.0);
        for (guess, truth) in [(41.0, 40.3), (77.0, 77.85)] {
            let rough = EdgeLine { rho_px: guess + (50.0) * tilt.sin(), theta_rad: tilt, votes: 1 };
            let fine = refined(&plane, &rough, c0, Polarity::Bright, 0.05, 0.0, &SubpixelParams::default()).unwrap();
            let want = truth + 50.0 * tilt.sin();
            assert!((fine.rho_px - want).abs() < 0.05, "{} vs {}", fine.rho_px, want);
            assert!((fine.theta_rad - tilt).abs() < 0.002);
        }
    }

    /// The fixed model term: its floor falls as √(7/n) with the edge's points, and its
    /// sensitivity part is 0.01 px at the reference and grows as the 1.5 power.
    #[test]
    fn the_fixed_model_term_falls_with_the_points_and_grows_with_the_sensitivity() {
        let tilt = 4f64.to_radians();
        let plane = gaussian_blur(&analytic_band(120, 100, 40.3, 77.85, tilt), &GaussianParams::default());
        let c0 = PointPx::new(60.0, 50.0);
        let rough = EdgeLine { rho_px: 41.0 + 50.0 * tilt.sin(), theta_rad: tilt, votes: 1 };
        let p = SubpixelParams::default();
        for (mm_per_px, half_length_px) in [(0.1, 10.0), (0.05, 20.0)] {
            let e = refine_edge(&plane, &rough, c0, Polarity::Bright, mm_per_px, 0.0, PointPx::new(0.0, 0.0), 1.0, &p)
                .unwrap();
            let n = (2.0 * half_length_px / p.sample_step_px()).round() + 1.0;
            let want = p.model_u_px * (7.0 / n).sqrt();
            assert!((e.model_u_px - want).abs() < 0.15 * want, "{} points: {} vs {want}", n, e.model_u_px);
        }
        assert!((sensitivity_u_px(SENSITIVITY_REFERENCE_PX2) - 0.01).abs() < 1e-12);
        assert!((sensitivity_u_px(4.0 * SENSITIVITY_REFERENCE_PX2) - 0.08).abs() < 1e-12);
        assert_eq!(sensitivity_u_px(-1.0), 0.0);
    }

    /// A vertical band `left..right` whose brightness across it is `shape(r)` (`r` from −1 to
    /// 1 over the band, 0 outside it), blurred by σ (a fine midpoint sum), each pixel
    /// `level(blurred shape)`.
    fn blurred_band(
        (w, h): (usize, usize),
        (left, right): (f64, f64),
        sigma: f64,
        shape: impl Fn(f64) -> f64,
        level: impl Fn(f64) -> f64,
    ) -> Plane {
        let (centre, half) = (0.5 * (left + right), 0.5 * (right - left));
        let column: Vec<f32> = (0..w)
            .map(|x| {
                let n = 400;
                let mut sum = 0.0;
                for k in 0..n {
                    let v = -6.0 * sigma + 12.0 * sigma * (k as f64 + 0.5) / n as f64;
                    let r = (x as f64 + v - centre) / half;
                    let inside = if r.abs() < 1.0 { shape(r) } else { 0.0 };
                    sum += inside * (-0.5 * (v / sigma).powi(2)).exp();
                }
                level(sum * 12.0 * sigma / n as f64 / (sigma * (2.0 * std::f64::consts::PI).sqrt())) as f32
            })
            .collect();
        Plane::from_vec(w, h, (0..w * h).map(|i| column[i % w]).collect()).unwrap()
    }

    /// A bright band whose brightness rises from each toe like a half-round cap
    /// `√(1 − r²)` (nothing of a step), blurred by σ = 1.5 px.
    fn rounded_band(w: usize, h: usize, left: f64, right: f64) -> Plane {
        blurred_band((w, h), (left, right), 1.5, |r| (1.0 - r * r).sqrt(), |cap| 40.0 + 160.0 * cap)
    }

    #[test]
    fn the_toe_model_finds_a_rounded_beads_toe_where_the_gradient_does_not() {
        let plane = gaussian_blur(&rounded_band(140, 80, 20.4, 119.6), &GaussianParams::default());
        let c0 = PointPx::new(70.0, 40.0);
        let toe = SubpixelParams { edge: EdgeModel::Toe, ..SubpixelParams::default() };
        for (guess, truth) in [(24.0, 20.4), (116.0, 119.6)] {
            let rough = EdgeLine { rho_px: guess, theta_rad: 0.0, votes: 1 };
            let fine = refined(&plane, &rough, c0, Polarity::Bright, 0.05, 0.0, &toe).unwrap();
            assert!((fine.rho_px - truth).abs() < 0.15, "toe {} vs {}", fine.rho_px, truth);
            let steepest =
                refined(&plane, &rough, c0, Polarity::Bright, 0.05, 0.0, &SubpixelParams::default()).unwrap();
            assert!((steepest.rho_px - truth).abs() > 0.5, "gradient {} vs {}", steepest.rho_px, truth);
        }
    }

    /// A line far inside a half-round cap's toe (where a threshold cuts its rise) has the
    /// derivative rising outwards over the whole first search: the search climbs it to the
    /// gradient maximum, about 0.77 σ inside the toe (σ ≈ 1.8 px with the pipeline's
    /// Gaussian), where it found no edge before. Beyond [`CLIMB_SHARE`] of the distance to C0
    /// it does not climb.
    #[test]
    fn the_first_search_climbs_to_a_rounded_beads_gradient_maximum() {
        let plane = gaussian_blur(&rounded_band(140, 80, 20.4, 119.6), &GaussianParams::default());
        let c0 = PointPx::new(70.0, 40.0);
        let params = SubpixelParams::default();
        for (guess, truth, inward) in [(28.4, 20.4, 1.0), (111.6, 119.6, -1.0)] {
            let rough = EdgeLine { rho_px: guess, theta_rad: 0.0, votes: 1 };
            let fine = refined(&plane, &rough, c0, Polarity::Bright, 0.05, 0.0, &params).unwrap();
            let inside = inward * (fine.rho_px - truth);
            assert!((0.8..2.0).contains(&inside), "{} vs toe {truth}: {inside} px inside", fine.rho_px);
        }
        // 12 px inside the toe, C0 8 px from the line: the first search (±6 px) ends rising
        // beyond the climb's 4 px.
        let near = PointPx::new(40.4, 40.0);
        let rough = EdgeLine { rho_px: 32.4, theta_rad: 0.0, votes: 1 };
        assert_eq!(refined(&plane, &rough, near, Polarity::Bright, 0.05, 0.0, &params), None);
    }

    #[test]
    fn a_climb_follows_rising_ends_to_a_maximum_within_its_limit() {
        // The derivative peaks at −14 px: each search sees ±4 px around where it is put.
        let search = |at: f64| {
            let best = (at - 4.0).max(-14.0).min(at + 4.0);
            if best == -14.0 {
                Search::Found(-14.0)
            } else {
                Search::Rising(best)
            }
        };
        // Outwards (the interior at +) it climbs within its limit; inwards it does not.
        assert_eq!(climb(search, 4, 30.0, 1.0), Some(-14.0));
        assert_eq!(climb(search, 4, 20.0, 1.0), None);
        assert_eq!(climb(search, 4, 30.0, -1.0), None);
        assert_eq!(climb(|_| Search::Missed, 4, 30.0, 1.0), None);
        assert_eq!(climb(|_| Search::Found(1.5), 4, 30.0, 1.0), Some(1.5));
    }

    /// A narrow bright band (NIT-like, 15 px) whose brightness falls off towards its toes like
    /// a dome `1 − 0.3·r²`, its steps blurred by σ = 0.6 px; dark mirrors it.
    fn domed_band(w: usize, h: usize, left: f64, right: f64, dark: bool) -> Plane {
        let level = |dome: f64| if dark { 200.0 - (40.0 + 120.0 * dome) } else { 40.0 + 120.0 * dome };
        blurred_band((w, h), (left, right), 0.6, |r| 1.0 - 0.3 * r * r, level)
    }

    /// On a domed band the gradient maxima lie inside the toes (the band reads narrow by more
    /// than 0.25 px); moved by their slope offsets they land within 0.05 px of the toes, for
    /// either polarity.
    #[test]
    fn the_slope_offset_moves_a_domed_beads_gradient_edges_onto_its_toes() {
        let (left, right) = (40.3, 55.3);
        let c0 = PointPx::new(47.8, 30.0);
        let params = SubpixelParams::default();
        for dark in [false, true] {
            let polarity = if dark { Polarity::Dark } else { Polarity::Bright };
            let plane = gaussian_blur(&domed_band(96, 60, left, right, dark), &GaussianParams::default());
            let refine = |guess: f64| {
                let rough = EdgeLine { rho_px: guess, theta_rad: 0.0, votes: 1 };
                refined(&plane, &rough, c0, polarity, 0.445, 0.0, &params).unwrap()
            };
            let (l, r) = (refine(41.0), refine(55.0));
            assert!((r.rho_px - l.rho_px) < right - left - 0.25, "gradient width {}", r.rho_px - l.rho_px);
            let profile = SlopeProfile {
                sigma_start_px: 1f64.hypot(OPTICS_SIGMA_START_PX),
                outside_share: params.slope_outside_share,
            };
            for (line, other, truth) in [(l, r, left), (r, l, right)] {
                let offset = slope_offset(&plane, &line, &other, c0, polarity, profile, &params).unwrap();
                let moved = moved_outwards(&line, c0, offset.offset_px);
                assert!((moved.rho_px - truth).abs() < 0.05, "dark {dark}: {} vs {truth} ({offset:?})", moved.rho_px);
            }
        }
    }

    /// A bead whose brightness ramps down towards a faint left edge (a step of `faint` of the
    /// right edge's) at `left`, a strong right edge at `right`; both blurred steps, `dark`
    /// mirrors the levels.
    fn faint_ramp_band(w: usize, h: usize, left: f64, right: f64, faint: f64, dark: bool) -> Plane {
        let erf_step = |d: f64| 0.5 * (1.0 + erf(d / (0.8 * std::f64::consts::SQRT_2)));
        let centre = 0.5 * (left + right);
        let data = (0..w * h)
            .map(|i| {
                let x = (i % w) as f64;
                // Full glow from the centre rightwards, falling linearly to `faint` at the left toe.
                let r = ((centre - x) / (centre - left)).clamp(0.0, 1.0);
                let glow = 160.0 * (1.0 - (1.0 - faint) * r);
                let v = 40.0 + glow * erf_step(x - left) * erf_step(right - x);
                (if dark { 255.0 - v } else { v }) as f32
            })
            .collect();
        Plane::from_vec(w, h, data).unwrap()
    }

    /// A line put inside a faint edge (where a threshold cuts the bead's ramp) moves onto the
    /// faint edge with `reach_px`, for either polarity, and stays without it; a plain edge
    /// does not move, whatever the reach. (Within 0.3 px: the ramp inside the faint step
    /// moves the gradient maximum about 0.2 px inwards, the gradient model's own bias on a
    /// sloped plateau.)
    #[test]
    fn a_faint_edge_outside_the_line_is_reached() {
        let c0 = PointPx::new(70.0, 40.0);
        for dark in [false, true] {
            let polarity = if dark { Polarity::Dark } else { Polarity::Bright };
            let plane = gaussian_blur(&faint_ramp_band(140, 80, 30.3, 99.6, 0.3, dark), &GaussianParams::default());
            let inside = EdgeLine { rho_px: 46.0, theta_rad: 0.0, votes: 1 };
            let params = SubpixelParams::default();
            let reached = refined(&plane, &inside, c0, polarity, 0.05, 0.45 * 53.6, &params).unwrap();
            assert!((reached.rho_px - 30.3).abs() < 0.3, "dark {dark}: reached {}", reached.rho_px);
            let stayed = refined(&plane, &inside, c0, polarity, 0.05, 0.0, &params).map(|l| l.rho_px);
            assert!(stayed.is_none_or(|r| (r - 30.3).abs() > 5.0), "dark {dark}: without reach {stayed:?}");
        }
        // Near the image's border the reach ends where the image does: the faint edge 8 px
        // from it is still reached by a reach that would run past it.
        let plane = gaussian_blur(&faint_ramp_band(100, 80, 8.3, 77.6, 0.3, false), &GaussianParams::default());
        let inside = EdgeLine { rho_px: 24.0, theta_rad: 0.0, votes: 1 };
        let c0 = PointPx::new(43.0, 40.0);
        let reached = refined(&plane, &inside, c0, Polarity::Bright, 0.05, 30.0, &SubpixelParams::default());
        assert!((reached.unwrap().rho_px - 8.3).abs() < 0.3, "{reached:?}");
        let c0 = PointPx::new(70.0, 40.0);
        // A plain band: both edges stay where the first search finds them.
        let plain = gaussian_blur(&analytic_band(140, 80, 30.3, 99.6, 0.0), &GaussianParams::default());
        for (guess, truth) in [(31.0, 30.3), (99.0, 99.6)] {
            let rough = EdgeLine { rho_px: guess, theta_rad: 0.0, votes: 1 };
            let fine = refined(&plain, &rough, c0, Polarity::Bright, 0.05, 30.0, &SubpixelParams::default());
            assert!((fine.unwrap().rho_px - truth).abs() < 0.05);
        }
    }

    /// The line's variance against the naive formula `σ²(1/n + s̄²/Σ(sᵢ − s̄)²)·F`: seven
    /// residuals whose lag-1 estimate is negative (no inflation of their own) take the
    /// smoothing's `F`; a slowly varying set keeps its own, larger one.
    #[test]
    fn a_short_edges_line_variance_counts_the_smoothings_correlation() {
        let naive = |samples: &[(f64, f64)], f: f64| {
            let n = samples.len() as f64;
            let sigma2 = samples.iter().map(|(_, r)| r * r).sum::<f64>() / (n - 2.0);
            let mean = samples.iter().map(|(s, _)| s).sum::<f64>() / n;
            let sss: f64 = samples.iter().map(|(s, _)| (s - mean).powi(2)).sum();
            sigma2 * (1.0 / n + mean * mean / sss) * f
        };
        let smoothing = GaussianParams::default().noise_inflation(1.0);
        let alternating: Vec<(f64, f64)> =
            (0..7).map(|i| (f64::from(i) - 2.0, if i % 2 == 0 { 0.1 } else { -0.1 })).collect();
        assert!((offset_variance(&alternating, smoothing) - naive(&alternating, smoothing)).abs() < 1e-12);
        assert!((offset_variance(&alternating, 1.0) - naive(&alternating, 1.0)).abs() < 1e-12);
        // A ramp's r₁ (0.925 over 40 points, stats::correlation_inflation, tested against its
        // own naive formula) inflates by 25.8, more than the smoothing's 3.48.
        let slow: Vec<(f64, f64)> = (0..40).map(|i| (f64::from(i) - 20.0, (f64::from(i) * 0.01).sin())).collect();
        let own = stats::correlation_inflation(slow.iter().map(|p| p.1));
        assert!(own > 5.0 * smoothing, "{own}");
        assert!((offset_variance(&slow, smoothing) - naive(&slow, own)).abs() < 1e-9 * naive(&slow, own));
    }

    #[test]
    fn fit_line_recovers_a_line() {
        let pts: Vec<PointPx> = (0..20).map(|i| PointPx::new(10.0 + 0.1 * i as f64, i as f64)).collect();
        let l = fit_line(&pts, 0.0).unwrap();
        assert!(l.theta_rad.abs() < 0.2);
        for p in &pts {
            assert!(l.signed_distance(*p).abs() < 1e-9);
        }
    }
}
