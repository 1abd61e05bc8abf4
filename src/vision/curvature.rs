//! Step 9d (beyond the dissertation): the bend the two edges of a bead share.
//!
//! Step 9 fits a straight line to each edge's points within `half_length_mm` of the
//! measuring line. A bead laid along a curve (a circular path, the centerline's wander) has
//! edges that bend, and a straight line fitted to an arc lies off it at the arc's middle: by
//! `κ·⟨s²⟩/2` for a curvature `κ` and points centred on the measuring line at a mean squared
//! distance `⟨s²⟩` from it, `κL²/6` for points spread evenly over `±L`. With `L` = 1 mm on a
//! 60 mm radius that is 2.8 µm, the same sign on both edges: the width keeps it out, the
//! centre does not.
//!
//! The two edges of one bead bend alike (concentric arcs, their radii a bead width apart), so their
//! bend is fitted jointly: each edge's residuals `rᵢ` about its line, at along-line positions `sᵢ`
//! from the foot of C0 on it, are modelled as `α_k + β_k·s + c·s²` with one `c` for both edges (`κ`
//! is `2c`). Each edge's place at the foot of C0 is then `α_k` off its line; the measuring line
//! crosses the edge there, or `d·tan φ` along it for an edge `d` from C0 that the measuring line
//! meets `φ` off its normal, where the curve's own slope `β_k` would add `β_k·d·tan φ` (0.007 px at
//! 5° on a 45 px half width), which is left out. Both edges then move by the mean of their two `α`
//! ([`bend_shift`]): the centre takes the bend, the width keeps what the straight fits give. The
//! bend's share in the width cancels where both edges were sampled alike (their `α` are equal), and
//! where one edge's points were fewer its own `α` would add the bend's noise to every width
//! (measured with each edge's own `α` and no span rule on the single-bead recordings: Xiris medians
//! 0.001 px and the NIT maximum 0.13 px worse). Fitted jointly, the bend costs the centre less than
//! a bend fitted per edge would. The fit runs on each edge's moments ([`CurveMoments`]), so the
//! points need not be kept.
//!
//! Where the width changes along the bead (a wire-feed ramp) the edges do not bend alike: they
//! bend apart, each straight fit lies off its own arc, and the width is off by the difference.
//! Where the two edges' own bends differ by more than [`BENDS_APART_MIN_Z`] standard
//! uncertainties, each line moves onto its own bend instead, and the width with it.

use crate::base::stats;
use crate::vision::lines::EdgeLine;

/// The sums a refined edge's points give the bend's least squares: `Σsᵏ` for `k` = 0 to 4,
/// `Σr·sᵏ` for `k` = 0 to 2 and `Σr²`, `s` along the line from the foot of C0 on it and `r`
/// across it from the line, px; and how much the correlation of neighbouring residuals about
/// the edge's own bent fit inflates the variance of what is fitted to them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CurveMoments {
    /// `Σsᵏ`, `k` = 0 to 4.
    pub s: [f64; 5],
    /// `Σr·sᵏ`, `k` = 0 to 2.
    pub rs: [f64; 3],
    /// `Σr²`.
    pub rr: f64,
    /// [`stats::correlation_inflation`] of the residuals about the edge's own `α + β·s + c·s²`
    /// (about the straight line, a bend's smooth residuals would count as correlated noise).
    pub inflation: f64,
}

impl CurveMoments {
    /// The moments of `samples`, `(sᵢ, rᵢ)` pairs in order of `s`, px.
    pub fn of(samples: &[(f64, f64)]) -> CurveMoments {
        let mut m = CurveMoments { inflation: 1.0, ..CurveMoments::default() };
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
        if let Some((qr, qq, _)) = m.bend_sums().filter(|&(_, qq, _)| qq > 0.0) {
            let c = qr / qq;
            if let Some((alpha, beta)) = m.straight_part(c) {
                let residuals = samples.iter().map(|&(s, r)| r - alpha - beta * s - c * s * s);
                m.inflation = stats::correlation_inflation(residuals);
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

    /// `(α, β)` of `r − c·s² ≈ α + β·s`: the straight part of the residuals with the bend `c`
    /// taken out; `α` is the edge's place at `s = 0` off its line.
    fn straight_part(&self, c: f64) -> Option<(f64, f64)> {
        self.linear(self.rs[0] - c * self.s[2], self.rs[1] - c * self.s[3])
    }
}

/// The shortest spread of an edge's points along it (the length of an even spread with the same
/// variance, `√(12·var(s))`) over which a bend is fitted, px. Over a shorter spread the bend is not
/// told from the points' noise: the NIT camera's fits span ±3 px (its 1 mm at 0.445 mm/px is fewer
/// pixels than the fit's minimum), over which the 60 mm circle's bend puts a straight fit 0.011 px
/// off (`κL²/6`), and fitting it there made the centres worse (median 0.0126 → 0.0166 px on a
/// 60-frame NIT recording). The Xiris' ±18 px span 36.
pub const MIN_BEND_SPAN_PX: f64 = 12.0;

/// How many standard uncertainties apart the two edges' own bends must be for the edges to
/// move each onto its own ([`bend_shift`]). Below it the two bends are taken as one: the noise
/// of one edge's bend would go into every width. On beads of constant width the difference's
/// z has a heavier tail than a normal's (3.0 to 6.6 on 2 to 5 % of the pairs of soft and
/// rounded edges), and at 3 those pairs read worse (the edge family's soft rows by 0.04 to
/// 0.05 px median); at 5 a wire-feed ramp's bent pairs are missed (Xiris 95th percentile 0.065
/// → 0.096 px).
pub const BENDS_APART_MIN_Z: f64 = 4.0;

/// The bend a pair's edges share, fitted to both edges' residuals, counted along the first
/// line's normal.
struct SharedBend {
    /// Each edge's place at the foot of C0 off its line, px.
    offsets_px: [f64; 2],
    /// The standard uncertainty of the two offsets' mean from the bend's own, px.
    mean_u_px: f64,
}

/// [`SharedBend`] of the pair's `lines` from `moments` (each about its own line). `None` when
/// either edge's points spread less than [`MIN_BEND_SPAN_PX`] along it or are too few for a
/// bend.
///
/// The bend `c = Σq·r / Σq²` over both edges, `q = s² − (a_k + b_k·s)` on each; its variance
/// `Σ_k σ_k²·f_k·Σq_k² / (Σq²)²`, `σ_k²` edge `k`'s residual variance about the joint fit and
/// `f_k` its [`CurveMoments::inflation`]. With the residuals about each edge's own straight
/// fit, `α_k = −c·a_k`, so the offsets' mean moves by `(a₀ + a₁)/2` per unit of `c`.
fn shared_bend(lines: [&EdgeLine; 2], moments: [&CurveMoments; 2]) -> Option<SharedBend> {
    let edges = along_first_normal(lines, moments)?;
    let sums = [edges[0].bend_sums()?, edges[1].bend_sums()?];
    let qq: f64 = sums.iter().map(|(_, qq, _)| qq).sum();
    if qq <= 0.0 {
        return None;
    }
    let c = sums.iter().map(|(qr, _, _)| qr).sum::<f64>() / qq;
    let mut offsets_px = [0.0; 2];
    let mut c_variance = 0.0;
    for (k, (edge, &(qr, qq_k, _))) in edges.iter().zip(&sums).enumerate() {
        offsets_px[k] = edge.straight_part(c)?.0;
        // The edge's residual sum of squares about the joint fit, with its line and half the
        // shared bend as its parameters.
        let ss = (edge.straight_ss()? - 2.0 * c * qr + c * c * qq_k).max(0.0);
        let dof = edge.s[0] - 2.5;
        if dof < 1.0 {
            return None;
        }
        c_variance += ss / dof * edge.inflation * qq_k;
    }
    let c_u = c_variance.sqrt() / qq;
    Some(SharedBend { offsets_px, mean_u_px: 0.5 * (sums[0].2 + sums[1].2).abs() * c_u })
}

/// Each edge's own bend, fitted to its residuals alone.
struct OwnBends {
    /// Each line's move onto its own bend at the foot of C0, along its own normal, px.
    offsets_px: [f64; 2],
    /// The width's change from those moves: its standard uncertainty from the two bends'
    /// noise, px.
    width_change_u_px: f64,
    /// How many standard uncertainties apart the two bends are (both along the first line's
    /// normal): `|c₁ − c₀| / √(var c₀ + var c₁)`.
    apart_z: f64,
}

/// [`OwnBends`] of the pair's `lines` from `moments` (each about its own line): edge `k`'s
/// bend `c_k = Σq·r / Σq²` over its own points, with variance `σ_k²·f_k / Σq_k²` (`σ_k²` its
/// residual variance about its own bent fit, `f_k` its [`CurveMoments::inflation`]), puts it at
/// `α_k = −c_k·a_k` off its line at the foot of C0. `None` as for [`shared_bend`].
fn own_bends(lines: [&EdgeLine; 2], moments: [&CurveMoments; 2]) -> Option<OwnBends> {
    let edges = along_first_normal(lines, moments)?;
    let (mut alpha, mut c, mut c_variance) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let mut width_variance = 0.0;
    for (k, edge) in edges.iter().enumerate() {
        let (qr, qq, a) = edge.bend_sums()?;
        if qq <= 0.0 {
            return None;
        }
        c[k] = qr / qq;
        alpha[k] = edge.straight_part(c[k])?.0;
        let ss = (edge.straight_ss()? - qr * qr / qq).max(0.0);
        let dof = edge.s[0] - 3.0;
        if dof < 1.0 {
            return None;
        }
        c_variance[k] = ss / dof * edge.inflation / qq;
        width_variance += a * a * c_variance[k];
    }
    // Bends that differ by rounding alone (noise-free points) are alike.
    let rounding = 1e-9 * (c[0].abs() + c[1].abs());
    let apart = ((c[1] - c[0]).abs() - rounding).max(0.0);
    let c_u = (c_variance[0] + c_variance[1]).sqrt();
    let apart_z = if c_u > 0.0 {
        apart / c_u
    } else if apart > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    let second_offset = if same_normal(lines) { alpha[1] } else { -alpha[1] };
    Some(OwnBends { offsets_px: [alpha[0], second_offset], width_change_u_px: width_variance.sqrt(), apart_z })
}

/// The pair's `moments` with the second edge's residuals counted along the first line's
/// normal; `None` when either edge's points spread less than [`MIN_BEND_SPAN_PX`] along it.
fn along_first_normal(lines: [&EdgeLine; 2], moments: [&CurveMoments; 2]) -> Option<[CurveMoments; 2]> {
    if moments.iter().any(|m| m.span_px() < MIN_BEND_SPAN_PX) {
        return None;
    }
    let second = if same_normal(lines) { *moments[1] } else { moments[1].flipped() };
    Some([*moments[0], second])
}

/// Whether the pair's lines have their normals the same way round.
fn same_normal(lines: [&EdgeLine; 2]) -> bool {
    let (n0, n1) = (lines[0].normal(), lines[1].normal());
    n0.x * n1.x + n0.y * n1.y >= 0.0
}

/// Step 9d on a refined pair: how far to move each line and how well the move is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BendShift {
    /// How far to move each of the pair's lines along its own normal, px (as
    /// [`EdgeLine::signed_distance`] counts).
    pub offsets_px: [f64; 2],
    /// The move's standard uncertainty in the centre where the edges move alike (from the
    /// shared bend's), px; 0 where each moves onto its own bend (`width_u_px` then holds it).
    pub u_px: f64,
    /// The move's standard uncertainty in the width, px: 0 where the edges move alike; where
    /// each moves onto its own bend, the two moves' noise (half of it in the centre).
    pub width_u_px: f64,
}

/// How far to move each of the pair's `lines`: both by the mean of the edges' offsets under
/// the bend they share, so that their mid-line lies on it at the foot of C0 and the distance
/// between them is unchanged; or, where the edges bend apart (the width changes along the
/// bead, as on a wire-feed ramp: their bends differ by more than [`BENDS_APART_MIN_Z`]
/// standard uncertainties), each onto its own bend, which moves the width too. `None` when either edge's
/// points spread less than [`MIN_BEND_SPAN_PX`] along it or are too few for a bend.
pub fn bend_shift(lines: [&EdgeLine; 2], moments: [&CurveMoments; 2]) -> Option<BendShift> {
    // Own bends need a point more per edge than the shared one, so where they are fitted
    // the shared one is too.
    if let Some(own) = own_bends(lines, moments).filter(|b| b.apart_z > BENDS_APART_MIN_Z) {
        return Some(BendShift { offsets_px: own.offsets_px, u_px: 0.0, width_u_px: own.width_change_u_px });
    }
    let bend = shared_bend(lines, moments)?;
    let mean = 0.5 * (bend.offsets_px[0] + bend.offsets_px[1]);
    let second = if same_normal(lines) { mean } else { -mean };
    Some(BendShift { offsets_px: [mean, second], u_px: bend.mean_u_px, width_u_px: 0.0 })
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
    fn the_shared_bend_puts_each_edge_on_its_arc() {
        // Two edges bending alike, sampled unevenly, each about the straight line fitted to it.
        let c = 5e-4;
        let about_fit = |pts: Vec<(f64, f64)>| {
            let m = CurveMoments::of(&pts);
            let (a, b) = m.linear(m.rs[0], m.rs[1]).unwrap();
            let line_offset = a; // the straight fit's place at s = 0
            (pts.iter().map(|&(s, r)| (s, r - a - b * s)).collect::<Vec<_>>(), line_offset)
        };
        let (e0, fit0) = about_fit(arc(0.3, c, (-18.0, 18.0), 1.0));
        let (e1, fit1) = about_fit(arc(-0.2, c, (-12.0, 18.0), 1.0));
        let line = EdgeLine { rho_px: 10.0, theta_rad: 0.0, votes: 1 };
        let offsets = shared_bend([&line, &line], [&CurveMoments::of(&e0), &CurveMoments::of(&e1)]).unwrap().offsets_px;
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
            |l: &EdgeLine| CurveMoments::of(&pts.iter().map(|p| (p.y, l.signed_distance(*p))).collect::<Vec<_>>());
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
        let m = CurveMoments::of(&pts);
        assert!(m.span_px() < MIN_BEND_SPAN_PX);
        assert!(bend_shift([&line, &line], [&m, &m]).is_none());
        let long = CurveMoments::of(&arc(0.0, 1e-2, (-8.0, 8.0), 1.0));
        assert!(bend_shift([&line, &line], [&long, &long]).is_some());
    }

    #[test]
    fn the_shift_uncertainty_is_the_scatter_of_the_shift_over_noisy_edges() {
        // Two edges of 37 points a side with independent noise, straight or bent like the
        // Xiris' view of the 60 mm circle: over many draws the shift's standard deviation
        // matches its stated u, and on the bent edges its mean is the bend's c·⟨s²⟩.
        let line = EdgeLine { rho_px: 0.0, theta_rad: 0.0, votes: 1 };
        for (c, noise_px) in [(0.0, 0.1), (4.6e-4, 0.02), (4.6e-4, 0.05)] {
            let mut rng = crate::base::rng::Rng::new(7);
            let (mut shifts, mut us) = (Vec::new(), Vec::new());
            for _ in 0..2000 {
                let mut edge = || {
                    let pts: Vec<(f64, f64)> =
                        (-18..=18).map(f64::from).map(|s| (s, c * s * s + noise_px * rng.gaussian())).collect();
                    // About the edge's own straight fit, as step 9 leaves it.
                    let m = CurveMoments::of(&pts);
                    let (a, b) = m.linear(m.rs[0], m.rs[1]).unwrap();
                    CurveMoments::of(&pts.iter().map(|&(s, r)| (s, r - a - b * s)).collect::<Vec<_>>())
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
            // ⟨s²⟩ of −18..=18 is 114: the straight fit lies c·114 above the arc's vertex.
            assert!((mean + c * 114.0).abs() < 0.1 * sd, "c {c}: mean shift {mean} against its scatter {sd}");
            assert!((u / sd - 1.0).abs() < 0.1, "c {c}, noise {noise_px}: stated u {u} against the scatter {sd}");
        }
    }

    #[test]
    fn edges_with_opposite_normals_bending_apart_each_land_on_their_arc() {
        // Two edges of a bead that narrows away from y = 0: x = 40 + c·y² and x = 60 − c·y²,
        // the first line with normal +x, the second with normal −x. Each shifted line passes
        // through its own arc's point at y = 0, (40, 0) and (60, 0), so the width is 20.
        let c = 1e-3;
        let arc = |x0: f64, c: f64| -> Vec<PointPx> {
            (-15..=15).map(|y| PointPx::new(x0 + c * f64::from(y * y), f64::from(y))).collect()
        };
        let (left, right) = (arc(40.0, c), arc(60.0, -c));
        let first = EdgeLine { rho_px: 40.15, theta_rad: 0.0, votes: 1 };
        let second = EdgeLine { rho_px: -59.85, theta_rad: std::f64::consts::PI, votes: 1 };
        let samples = |l: &EdgeLine, pts: &[PointPx]| {
            CurveMoments::of(&pts.iter().map(|p| (p.y, l.signed_distance(*p))).collect::<Vec<_>>())
        };
        let shift = bend_shift([&first, &second], [&samples(&first, &left), &samples(&second, &right)]).unwrap();
        let d0 = shifted(&first, shift.offsets_px[0]).signed_distance(PointPx::new(40.0, 0.0));
        let d1 = shifted(&second, shift.offsets_px[1]).signed_distance(PointPx::new(60.0, 0.0));
        assert!(d0.abs() < 1e-9 && d1.abs() < 1e-9, "{shift:?}: {d0} {d1}");
    }

    /// The moments of `pts` about their own straight fit, as step 9 leaves an edge, and that
    /// fit's place at `s = 0`.
    fn about_own_fit(pts: &[(f64, f64)]) -> (CurveMoments, f64) {
        let m = CurveMoments::of(pts);
        let (a, b) = m.linear(m.rs[0], m.rs[1]).unwrap();
        (CurveMoments::of(&pts.iter().map(|&(s, r)| (s, r - a - b * s)).collect::<Vec<_>>()), a)
    }

    #[test]
    fn edges_bending_apart_move_each_onto_its_own_bend() {
        // A width that changes along the bead: the edges bend opposite ways, and each
        // straight fit lies off its arc at s = 0 by its own c·⟨s²⟩, so the width is off.
        let line = EdgeLine { rho_px: 10.0, theta_rad: 0.0, votes: 1 };
        let c = 1e-3;
        let (m0, fit0) = about_own_fit(&arc(0.3, c, (-18.0, 18.0), 1.0));
        let (m1, fit1) = about_own_fit(&arc(-0.2, -c, (-12.0, 18.0), 1.0));
        let shift = bend_shift([&line, &line], [&m0, &m1]).unwrap();
        assert!((fit0 - 0.3).abs() > 0.05 && (fit1 + 0.2).abs() > 0.05, "{fit0} {fit1}");
        assert!((fit0 + shift.offsets_px[0] - 0.3).abs() < 1e-9, "{shift:?}");
        assert!((fit1 + shift.offsets_px[1] + 0.2).abs() < 1e-9, "{shift:?}");
        assert!(shift.width_u_px < 1e-6 && shift.u_px == 0.0, "{shift:?}");
        // Bending alike and sampled alike, the two keep their distance.
        let (m1, _) = about_own_fit(&arc(-0.2, c, (-18.0, 18.0), 1.0));
        let shift = bend_shift([&line, &line], [&m0, &m1]).unwrap();
        assert_eq!(shift.offsets_px[0], shift.offsets_px[1]);
        assert_eq!(shift.width_u_px, 0.0);
    }

    #[test]
    fn the_width_change_uncertainty_is_the_scatter_of_the_change_over_noisy_edges() {
        // Edges of 37 points bending apart (c = ±1.5e-3: each straight fit 0.17 px off its arc)
        // with independent noise: the width's change under the edges' own bends scatters as
        // its stated u, and its mean is the true change.
        let line = EdgeLine { rho_px: 0.0, theta_rad: 0.0, votes: 1 };
        let c = 1.5e-3;
        for noise_px in [0.02, 0.05] {
            let mut rng = crate::base::rng::Rng::new(11);
            let (mut changes, mut us) = (Vec::new(), Vec::new());
            for _ in 0..2000 {
                let mut edge = |c: f64| {
                    let pts: Vec<(f64, f64)> =
                        (-18..=18).map(f64::from).map(|s| (s, c * s * s + noise_px * rng.gaussian())).collect();
                    about_own_fit(&pts).0
                };
                let (m0, m1) = (edge(c), edge(-c));
                let shift = bend_shift([&line, &line], [&m0, &m1]).unwrap();
                changes.push(shift.offsets_px[1] - shift.offsets_px[0]);
                us.push(shift.width_u_px);
            }
            let n = changes.len() as f64;
            let mean = changes.iter().sum::<f64>() / n;
            let sd = (changes.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let u = us.iter().sum::<f64>() / n;
            // Each straight fit lies c_k·114 off its arc's vertex (⟨s²⟩ of −18..=18 is 114), the
            // two opposite ways: onto their arcs the edges move 2·c·114 apart.
            assert!((mean - 2.0 * c * 114.0).abs() < 0.1 * sd, "noise {noise_px}: mean {mean}, scatter {sd}");
            assert!((u / sd - 1.0).abs() < 0.1, "noise {noise_px}: stated u {u} against the scatter {sd}");
        }
    }

    #[test]
    fn too_few_points_give_no_bend() {
        let m = CurveMoments::of(&[(0.0, 0.1), (1.0, 0.2)]);
        let line = EdgeLine { rho_px: 0.0, theta_rad: 0.0, votes: 1 };
        assert!(bend_shift([&line, &line], [&m, &m]).is_none());
    }
}
