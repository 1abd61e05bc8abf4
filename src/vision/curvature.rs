//! Step 9d (beyond the dissertation): the bend the two edges of a bead share.
//!
//! Step 9 fits a straight line to each edge's points within `half_length_mm` of the
//! measuring line. A bead laid along a curve (a circular path, the centerline's wander) has
//! edges that bend, and a straight line fitted to an arc lies off it at the arc's middle: by
//! `κ·⟨s²⟩/2` for a curvature `κ` and the points' mean squared distance `⟨s²⟩` from the
//! measuring line, `κL²/6` for points spread evenly over `±L`. With `L` = 1 mm on a 60 mm
//! radius that is 2.8 µm, the same sign on both edges: the width keeps it out, the centre
//! does not.
//!
//! The two edges of one bead bend alike (concentric arcs, their radii a bead width apart), so
//! their bend is fitted jointly: each edge's residuals `rᵢ` about its line, at along-line
//! positions `sᵢ` from the measuring line, are modelled as `α_k + β_k·s + c·s²` with one `c`
//! for both edges (`κ = 2c`). Each edge's place at the measuring line is then `α_k` off its
//! line. Both edges then move by the mean of their two `α` ([`bend_shift`]): the centre
//! takes the bend, the width keeps what the straight fits give. The bend's share in the width
//! cancels where both edges were sampled alike (their `α` are equal), and where one edge's
//! points were fewer its own `α` would add the bend's noise to every width (on the single-bead
//! recordings, medians 0.001 px and the NIT maximum 0.13 px worse). Fitted jointly, the bend
//! costs the centre less than a bend fitted per edge would. The fit runs on each edge's
//! moments ([`CurveMoments`]), so the points need not be kept.

use crate::vision::lines::EdgeLine;

/// The sums a refined edge's points give the bend's least squares: `Σsᵏ` for `k` = 0 to 4,
/// `Σr·sᵏ` for `k` = 0 to 2 and `Σr²`, `s` along the line from the measuring line and `r`
/// across it from the line, px; and how much the residuals' correlation along the line
/// inflates the variance of what is fitted to them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CurveMoments {
    /// `Σsᵏ`, `k` = 0 to 4.
    pub s: [f64; 5],
    /// `Σr·sᵏ`, `k` = 0 to 2.
    pub rs: [f64; 3],
    /// `Σr²`.
    pub rr: f64,
    /// The variance's inflation from neighbouring residuals' correlation (1: independent).
    pub inflation: f64,
}

impl CurveMoments {
    /// The moments of `samples`, `(sᵢ, rᵢ)` pairs, px, whose residuals' correlation inflates a
    /// fitted quantity's variance by `inflation`.
    pub fn of(samples: &[(f64, f64)], inflation: f64) -> CurveMoments {
        let mut m = CurveMoments { inflation, ..CurveMoments::default() };
        for &(s, r) in samples {
            m.rr += r * r;
            let mut p = 1.0;
            for k in 0..5 {
                m.s[k] += p;
                if k < 3 {
                    m.rs[k] += r * p;
                }
                p *= s;
            }
        }
        m
    }

    /// The moments with every residual negated: the same points about a line whose normal
    /// points the other way.
    fn flipped(&self) -> CurveMoments {
        CurveMoments { rs: self.rs.map(|v| -v), ..*self }
    }

    /// `(a, b)` of the least-squares `a + b·s` to the targets `t₀ = Σt`, `t₁ = Σt·s`;
    /// `None` with fewer than 3 points or no spread along the line.
    fn linear(&self, t0: f64, t1: f64) -> Option<(f64, f64)> {
        let [n, s1, s2, ..] = self.s;
        let det = n * s2 - s1 * s1;
        if n < 3.0 || det <= 1e-9 * n * s2.max(1.0) {
            return None;
        }
        Some(((s2 * t0 - s1 * t1) / det, (n * t1 - s1 * t0) / det))
    }

    /// `s²` less its own straight fit `a + b·s`, against the residuals and against itself:
    /// `(Σq·r, Σq², a)` with `q = s² − (a + b·s)`.
    fn bend_sums(&self) -> Option<(f64, f64, f64)> {
        let (a, b) = self.linear(self.s[2], self.s[3])?;
        let qr = self.rs[2] - a * self.rs[0] - b * self.rs[1];
        let qq = self.s[4] - a * self.s[2] - b * self.s[3];
        Some((qr, qq, a))
    }

    /// The residuals' sum of squares about their own straight fit.
    fn straight_ss(&self) -> Option<f64> {
        let (a, b) = self.linear(self.rs[0], self.rs[1])?;
        Some((self.rr - a * self.rs[0] - b * self.rs[1]).max(0.0))
    }

    /// The points' spread along the line as the length of an even spread with the same
    /// variance, `√(12·var(s))`, px.
    fn span_px(&self) -> f64 {
        let [n, s1, s2, ..] = self.s;
        if n < 1.0 {
            return 0.0;
        }
        (12.0 * (s2 / n - (s1 / n).powi(2)).max(0.0)).sqrt()
    }

    /// This edge's place at `s = 0` off its line with the bend `c` taken out: `α` of
    /// `r − c·s² ≈ α + β·s`.
    fn offset_at_zero(&self, c: f64) -> Option<f64> {
        self.linear(self.rs[0] - c * self.s[2], self.rs[1] - c * self.s[3]).map(|(alpha, _)| alpha)
    }
}

/// The shortest spread of an edge's points along it ([`CurveMoments::span_px`]) over which a
/// bend is fitted, px. Shorter fits see no bend: the NIT camera's ±3 px (its 1 mm at 0.445
/// mm/px is fewer pixels than the fit's minimum) would show the 60 mm circle's bend as
/// 0.0002 px, far under the points' noise, and fitting it there made the centres worse
/// (median 0.0126 → 0.0166 px on a 60-frame NIT recording). The Xiris' ±18 px span 36.
pub const MIN_BEND_SPAN_PX: f64 = 12.0;

/// The bend a pair's edges share, fitted to both edges' residuals.
struct SharedBend {
    /// Each edge's place at the measuring line off its line, px along the line's own normal
    /// (as [`EdgeLine::signed_distance`] counts).
    offsets_px: [f64; 2],
    /// The standard uncertainty of the two offsets' mean (along the first line's normal)
    /// from the bend's own, px.
    mean_u_px: f64,
}

/// [`SharedBend`] of the pair's `lines` from `moments` (each about its own line). `None` when
/// either edge's points spread less than [`MIN_BEND_SPAN_PX`] along it or are too few for a
/// bend.
///
/// The bend `c = Σq·r / Σq²` over both edges; its variance `σ²·f / Σq²`, `σ²` the residual
/// variance about the joint fit (`N − 5` degrees of freedom) and `f` the edges' mean
/// [`CurveMoments::inflation`]; each edge's offset `α_k` moves by `−a_k` per unit of `c`
/// (`a_k` the intercept of `s²` on its straight fit), so their mean by `−(a₀ + a₁)/2`.
fn shared_bend(lines: [&EdgeLine; 2], moments: [&CurveMoments; 2]) -> Option<SharedBend> {
    if moments.iter().any(|m| m.span_px() < MIN_BEND_SPAN_PX) {
        return None;
    }
    // Both edges' residuals counted along the first line's normal.
    let (n0, n1) = (lines[0].normal(), lines[1].normal());
    let same = n0.x * n1.x + n0.y * n1.y >= 0.0;
    let second = if same { *moments[1] } else { moments[1].flipped() };
    let (qr0, qq0, a0) = moments[0].bend_sums()?;
    let (qr1, qq1, a1) = second.bend_sums()?;
    let qq = qq0 + qq1;
    let dof = moments[0].s[0] + second.s[0] - 5.0;
    if qq <= 0.0 || dof < 1.0 {
        return None;
    }
    let c = (qr0 + qr1) / qq;
    let alpha0 = moments[0].offset_at_zero(c)?;
    let alpha1 = second.offset_at_zero(c)?;
    let ss = (moments[0].straight_ss()? + second.straight_ss()? - c * (qr0 + qr1)).max(0.0);
    let inflation = 0.5 * (moments[0].inflation + second.inflation);
    let c_u = (ss / dof * inflation / qq).sqrt();
    Some(SharedBend {
        offsets_px: [alpha0, if same { alpha1 } else { -alpha1 }],
        mean_u_px: 0.5 * (a0 + a1).abs() * c_u,
    })
}

/// Step 9d on a refined pair: how far to move each line and how well the move is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BendShift {
    /// How far to move each of the pair's lines along its own normal, px (as
    /// [`EdgeLine::signed_distance`] counts).
    pub offsets_px: [f64; 2],
    /// The move's standard uncertainty, px: the centre's, from the bend's.
    pub u_px: f64,
}

/// How far to move each of the pair's `lines` so that their mid-line lies where the bend the
/// two share puts it at the measuring line, the distance between them unchanged: both by the
/// mean of the edges' offsets. `None` when either edge's points spread less than
/// [`MIN_BEND_SPAN_PX`] along it or are too few for a bend.
pub fn bend_shift(lines: [&EdgeLine; 2], moments: [&CurveMoments; 2]) -> Option<BendShift> {
    let bend = shared_bend(lines, moments)?;
    let [a0, a1] = bend.offsets_px;
    let (n0, n1) = (lines[0].normal(), lines[1].normal());
    let same = n0.x * n1.x + n0.y * n1.y >= 0.0;
    // The second edge's offset counted along the first line's normal, and back.
    let mean = 0.5 * (a0 + if same { a1 } else { -a1 });
    Some(BendShift { offsets_px: [mean, if same { mean } else { -mean }], u_px: bend.mean_u_px })
}

/// `line` moved `offset_px` along its own normal.
pub fn shifted(line: &EdgeLine, offset_px: f64) -> EdgeLine {
    EdgeLine { rho_px: line.rho_px + offset_px, ..*line }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::grid::PointPx;

    /// `(s, r)` of points on the arc `r = offset + c·s²` at `s` in `range` every `step`,
    /// about the line `r = 0`.
    fn arc(offset: f64, c: f64, range: (f64, f64), step: f64) -> Vec<(f64, f64)> {
        let n = ((range.1 - range.0) / step).round() as usize;
        (0..=n).map(|i| range.0 + i as f64 * step).map(|s| (s, offset + c * s * s)).collect()
    }

    #[test]
    fn a_straight_fit_of_an_arc_is_off_it_by_the_mean_square_bend() {
        // The naive reference: a straight least-squares fit of points on r = c·s², evenly over
        // ±L, lies c·L²/3 off the arc at s = 0 (the κL²/6 of the module's note).
        let (c, l) = (4.6e-4, 18.0);
        let pts = arc(0.0, c, (-l, l), 0.01);
        let mean_r = pts.iter().map(|p| p.1).sum::<f64>() / pts.len() as f64;
        assert!((mean_r - c * l * l / 3.0).abs() < 1e-4, "{mean_r}");
    }

    #[test]
    fn the_shared_bend_puts_each_edge_on_its_arc() {
        // Two edges bending alike, sampled unevenly, each about the straight line fitted to it.
        let c = 5e-4;
        let about_fit = |pts: Vec<(f64, f64)>| {
            let m = CurveMoments::of(&pts, 1.0);
            let (a, b) = m.linear(m.rs[0], m.rs[1]).unwrap();
            let line_offset = a; // the straight fit's place at s = 0
            (pts.iter().map(|&(s, r)| (s, r - a - b * s)).collect::<Vec<_>>(), line_offset)
        };
        let (e0, fit0) = about_fit(arc(0.3, c, (-18.0, 18.0), 1.0));
        let (e1, fit1) = about_fit(arc(-0.2, c, (-12.0, 18.0), 1.0));
        let line = EdgeLine { rho_px: 10.0, theta_rad: 0.0, votes: 1 };
        let offsets =
            shared_bend([&line, &line], [&CurveMoments::of(&e0, 1.0), &CurveMoments::of(&e1, 1.0)]).unwrap().offsets_px;
        // The straight fits were off the arcs' true places (0.3 and −0.2 at s = 0) ...
        assert!((fit0 - 0.3).abs() > 0.03 && (fit1 + 0.2).abs() > 0.03, "{fit0} {fit1}");
        // ... the shared bend brings both back.
        assert!((fit0 + offsets[0] - 0.3).abs() < 1e-9, "{offsets:?}");
        assert!((fit1 + offsets[1] + 0.2).abs() < 1e-9, "{offsets:?}");
    }

    #[test]
    fn edges_with_opposite_normals_bend_the_same_way_in_the_image() {
        // The arc x = 50 + c·y² about the line x = 50.2, written once with normal +x and once
        // with normal −x (ρ and the residuals negated): either way the shifted line passes
        // through the arc's point (50, 0).
        let c = 1e-3;
        let pts: Vec<PointPx> = (-15..=15).map(|y| PointPx::new(50.0 + c * f64::from(y * y), f64::from(y))).collect();
        let plus = EdgeLine { rho_px: 50.2, theta_rad: 0.0, votes: 1 };
        let minus = EdgeLine { rho_px: -50.2, theta_rad: std::f64::consts::PI, votes: 1 };
        let samples =
            |l: &EdgeLine| CurveMoments::of(&pts.iter().map(|p| (p.y, l.signed_distance(*p))).collect::<Vec<_>>(), 1.0);
        for lines in [[&plus, &minus], [&minus, &plus]] {
            let o = bend_shift(lines, [&samples(lines[0]), &samples(lines[1])]).unwrap().offsets_px;
            for (line, offset) in lines.iter().zip(o) {
                let d = shifted(line, offset).signed_distance(PointPx::new(50.0, 0.0));
                assert!(d.abs() < 1e-9, "{o:?}");
            }
        }
    }

    #[test]
    fn a_short_edge_fit_sees_no_bend() {
        // The same arc over ±5 px (an even spread of 10 px): under the span a bend needs.
        let pts = arc(0.0, 1e-2, (-5.0, 5.0), 1.0);
        let line = EdgeLine { rho_px: 0.0, theta_rad: 0.0, votes: 1 };
        let m = CurveMoments::of(&pts, 1.0);
        assert!(m.span_px() < MIN_BEND_SPAN_PX);
        assert!(bend_shift([&line, &line], [&m, &m]).is_none());
        let long = CurveMoments::of(&arc(0.0, 1e-2, (-8.0, 8.0), 1.0), 1.0);
        assert!(bend_shift([&line, &line], [&long, &long]).is_some());
    }

    #[test]
    fn the_shift_uncertainty_is_the_scatter_of_the_shift_over_noisy_edges() {
        // Two straight edges (no bend) with independent noise of 0.1 px on each of 37 points
        // a side: over many draws the shift's standard deviation matches its stated u.
        let mut rng = crate::base::rng::Rng::new(7);
        let line = EdgeLine { rho_px: 0.0, theta_rad: 0.0, votes: 1 };
        let (mut shifts, mut us) = (Vec::new(), Vec::new());
        for _ in 0..2000 {
            let mut edge = || {
                let pts: Vec<(f64, f64)> = (-18..=18).map(|s| (f64::from(s), 0.1 * rng.gaussian())).collect();
                // About the edge's own straight fit, as step 9 leaves it.
                let m = CurveMoments::of(&pts, 1.0);
                let (a, b) = m.linear(m.rs[0], m.rs[1]).unwrap();
                CurveMoments::of(&pts.iter().map(|&(s, r)| (s, r - a - b * s)).collect::<Vec<_>>(), 1.0)
            };
            let (m0, m1) = (edge(), edge());
            let shift = bend_shift([&line, &line], [&m0, &m1]).unwrap();
            shifts.push(shift.offsets_px[0]);
            us.push(shift.u_px);
        }
        let n = shifts.len() as f64;
        let mean = shifts.iter().sum::<f64>() / n;
        let sd = (shifts.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let u = us.iter().sum::<f64>() / n;
        assert!(mean.abs() < 0.1 * sd, "mean shift {mean} against its scatter {sd}");
        assert!((u / sd - 1.0).abs() < 0.1, "stated u {u} against the scatter {sd}");
    }

    #[test]
    fn too_few_points_give_no_bend() {
        let m = CurveMoments::of(&[(0.0, 0.1), (1.0, 0.2)], 1.0);
        let line = EdgeLine { rho_px: 0.0, theta_rad: 0.0, votes: 1 };
        assert!(bend_shift([&line, &line], [&m, &m]).is_none());
    }
}
