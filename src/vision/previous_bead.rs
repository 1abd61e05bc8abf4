//! Step 8b of Figure 5.2 for beads beside an earlier one: the W2 pattern (section 5.1.1,
//! Figure 5.5).
//!
//! A layer's first bead meets the substrate on both edges (W1). Every later bead meets it on
//! one edge and the earlier bead's flank on the other (W2). The earlier bead is still warm
//! and lit by the arc, so it can read above the adaptive threshold (eq. 5.1): in the mask the
//! two beads merge, the edge between them vanishes, and the nearest line on that side of C0
//! is the earlier bead's far edge, which reads `w + d` (about 1.67 w at the flat model's
//! step-over). The current bead's own edge is still in the image, a weaker falling step.
//!
//! So on the earlier bead's side the edge comes from the **cross profile**: the smoothed
//! image along the measuring line through C0, each point the mean of a stretch along travel
//! (`support_half_length_px` of `[width]`, so spatter and noise average out). Outwards from
//! C0 on that side the current bead's edge is the *first* falling step (bright polarity;
//! rising for dark) of at least `w2_min_step` × the free edge's step; the earlier bead's far
//! edge lies further out and is never reached. Step 9 then refines that line like any other.
//!
//! For `previous_bead_side = "auto"` the same profile says where an earlier bead is: beyond
//! a bead edge that meets the substrate the profile falls to the substrate's level; beyond an
//! edge that meets an earlier bead it stays up on the earlier bead's plateau.
//! [`CrossProfile::neighbour_side`] compares the plateau just beyond each edge with the
//! substrate (the profile's lowest level) in units of the bead's own contrast.

use serde::{Deserialize, Serialize};

use crate::base::grid::{Plane, PointPx};
use crate::vision::threshold::Polarity;

/// A side of the bead as seen moving along the travel direction in the image as displayed
/// (u right, v down): travel 90° (down the screen) with the earlier bead at smaller u (screen
/// left) is [`BeadSide::Right`]. In the pipeline's terms left is `+n`, right is `−n`, with
/// `n = (sin φ, −cos φ)` the measuring direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeadSide {
    /// On the `+n` side of the measuring line.
    Left,
    /// On the `−n` side.
    Right,
}

impl BeadSide {
    /// The side across the bead from this one.
    pub fn other(self) -> BeadSide {
        match self {
            BeadSide::Left => BeadSide::Right,
            BeadSide::Right => BeadSide::Left,
        }
    }

    /// `left` or `right`.
    pub fn code(self) -> &'static str {
        match self {
            BeadSide::Left => "left",
            BeadSide::Right => "right",
        }
    }

    /// [`BeadSide::code`] of `side`, or `none` when there is no earlier bead (W1).
    pub fn code_or_none(side: Option<BeadSide>) -> &'static str {
        side.map_or("none", BeadSide::code)
    }

    /// The sign of this side along the measuring direction `n`.
    pub fn sign_along_n(self) -> f64 {
        match self {
            BeadSide::Left => 1.0,
            BeadSide::Right => -1.0,
        }
    }
}

/// `[layer] previous_bead_side`: where the earlier bead of a layer lies (pattern W2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PreviousBeadSide {
    /// Decided from the image, per bead, for beads 2 and later.
    #[default]
    Auto,
    /// Every bead is W1: both edges against the substrate.
    None,
    /// The earlier bead is on the left, for every bead.
    Left,
    /// The earlier bead is on the right, for every bead.
    Right,
}

/// The thresholds of step 8b (set by the `[layer]` table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct W2Params {
    /// Auto: a side holds an earlier bead when the brightness just beyond the bead's edge
    /// there stays above the substrate by at least this share of the bead's own contrast,
    /// 0 to 1.
    pub neighbour_contrast: f64,
    /// The current bead's edge on the earlier bead's side is the first falling step,
    /// outwards from C0, of at least this share of the free edge's step, 0 to 1.
    pub w2_min_step: f64,
    /// A weak step (falling or rising) of at least this share of the free edge's step, with
    /// the earlier bead's plateau beyond it, is the current bead's edge when it lies inside
    /// that first falling step, 0 to 1.
    pub w2_weak_step: f64,
}

impl Default for W2Params {
    fn default() -> Self {
        W2Params { neighbour_contrast: 0.3, w2_min_step: 0.2, w2_weak_step: 0.06 }
    }
}

/// Where [`CrossProfile::weak_step`] searches, px from C0, and its threshold.
struct WeakRange {
    /// The plateau windows' length, px.
    window: i64,
    /// The last distance searched, px.
    last: i64,
    /// The least gradient of a weak step, px⁻¹ (`w2_weak_step` × the reference step).
    min_gradient: f64,
}

/// The current bead's edge on one side, as the cross profile places it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileEdge {
    /// The side it is on.
    pub side: BeadSide,
    /// Distance from C0 along the side, px (≥ 1).
    pub distance_px: i64,
    /// The profile rises outwards there (an earlier bead brighter than the current bead's
    /// toe); otherwise it falls.
    pub rising: bool,
    /// A weak step inside the first strong one (the boundary to an earlier bead).
    pub weak: bool,
}

impl ProfileEdge {
    /// Where the edge crosses the measuring line: `t` px along `n` from C0 (signed).
    pub fn t_px(&self) -> f64 {
        self.side.sign_along_n() * self.distance_px as f64
    }
}

/// The smoothed image across the bead, along the measuring line, oriented so that the bead
/// is bright (dark polarity is negated).
#[derive(Clone, Debug, PartialEq)]
pub struct CrossProfile {
    /// Profile values at `t = first, first + 1, …` px along `n` from C0.
    values: Vec<f64>,
    /// `t` of `values[0]` (0 or negative).
    first: i64,
    /// The largest falling step outwards on the left and on the right, and its distance from
    /// C0 (px; 0 where the profile never falls), found once.
    strongest: [(f64, i64); 2],
}

/// A strong step on the earlier bead's side is its far edge only if it lies at least this
/// many times as far from C0 as the free edge (see `CrossProfile::weak_step`).
const FAR_EDGE_MIN_RATIO: f64 = 1.4;

/// Along-travel samples are taken this far apart, px: ripples whose pitch is a few pixels
/// average out (5 px apart saw the same ripple phase on a 0.445 mm/px camera, whose ripples
/// are 2.5 px apart; 2 px apart steps through five phases of them). Every pixel read the
/// same on the NIT recordings beside an earlier bead (valid shares within 1.7 %) at twice
/// the cost (8 % of the pipeline's instructions).
const ALONG_STEP_PX: f64 = 2.0;

/// A valley's rise (see `CrossProfile::weak_step`) lies at most this far beyond the fall
/// inside it, px: about three blur widths.
const VALLEY_MAX_GAP_PX: f64 = 5.0;
/// A valley's rise is a gradient of at least this share of `w2_weak_step`'s.
const VALLEY_RISE_SHARE: f64 = 0.2;
/// A valley's rise is a gradient of at least this share of the fall inside it (the rise of
/// ripples beyond a strong boundary step is a smaller share).
const VALLEY_RISE_OF_FALL: f64 = 0.2;
/// A valley is at least this share of the bead's contrast deep (its floor to the level just
/// beyond its rise).
const VALLEY_MIN_DEPTH: f64 = 0.005;

/// The cross profile of `smoothed` through `c0` (ROI px) along `n = (cos θ_c, sin θ_c)`, each
/// point the mean of samples within `half_length_px` along travel (nearest pixel: the profile
/// only places the edge to a pixel, step 9 refines it); it ends where the measuring line
/// leaves the ROI.
pub fn cross_profile(
    smoothed: &Plane,
    c0: PointPx,
    theta_c_rad: f64,
    polarity: Polarity,
    half_length_px: f64,
) -> CrossProfile {
    let n = PointPx::new(theta_c_rad.cos(), theta_c_rad.sin());
    // Along travel: n turned by 90°.
    let d = PointPx::new(-n.y, n.x);
    let sign = if polarity == Polarity::Bright { 1.0 } else { -1.0 };
    let k_max = (half_length_px.max(0.0) / ALONG_STEP_PX).floor() as i64;
    // Offsets along travel, with the half pixel that turns truncation into rounding.
    let offsets: Vec<(f64, f64)> = (-k_max..=k_max)
        .map(|k| (k as f64 * ALONG_STEP_PX * d.x + 0.5, k as f64 * ALONG_STEP_PX * d.y + 0.5))
        .collect();
    let (w, h) = (smoothed.width, smoothed.height);
    let at = |t: i64| -> Option<f64> {
        let (bx, by) = (c0.x + t as f64 * n.x, c0.y + t as f64 * n.y);
        if !(bx >= 0.0 && by >= 0.0 && bx <= (w - 1) as f64 && by <= (h - 1) as f64) {
            return None;
        }
        let (mut sum, mut count) = (0.0f32, 0u32);
        for &(ox, oy) in &offsets {
            let (x, y) = (bx + ox, by + oy);
            if x >= 0.0 && y >= 0.0 {
                let (xi, yi) = (x as usize, y as usize);
                if xi < w && yi < h {
                    sum += smoothed.data[yi * w + xi];
                    count += 1;
                }
            }
        }
        Some(sign * f64::from(sum) / f64::from(count.max(1)))
    };
    let mut negative = Vec::new();
    let mut t = -1;
    while let Some(v) = at(t) {
        negative.push(v);
        t -= 1;
    }
    let first = -(negative.len() as i64);
    let mut values: Vec<f64> = negative.into_iter().rev().collect();
    let mut t = 0;
    while let Some(v) = at(t) {
        values.push(v);
        t += 1;
    }
    let mut profile = CrossProfile { values, first, strongest: [(0.0, 0); 2] };
    profile.strongest = [profile.scan_strongest(BeadSide::Left), profile.scan_strongest(BeadSide::Right)];
    profile
}

/// What the profile says about the two sides of the bead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideEvidence {
    /// The side that holds an earlier bead, if either does.
    pub side: Option<BeadSide>,
    /// Plateau beyond the left (`+n`) edge over the substrate, in units of the bead's contrast.
    pub left_contrast: f64,
    /// The same beyond the right (`−n`) edge.
    pub right_contrast: f64,
}

impl CrossProfile {
    /// The profile at `t` px from C0, if inside.
    pub fn at(&self, t: i64) -> Option<f64> {
        let i = t - self.first;
        (i >= 0).then(|| self.values.get(i as usize).copied()).flatten()
    }

    /// The falling step outwards at `i` px from C0 on `side` (positive where the bead ends).
    fn step_out(&self, side: BeadSide, i: i64) -> Option<f64> {
        let s = side.sign_along_n() as i64;
        Some((self.at(s * (i - 1))? - self.at(s * (i + 1))?) * 0.5)
    }

    /// The largest falling step outwards on `side`.
    pub fn strongest_step(&self, side: BeadSide) -> f64 {
        self.strongest_of(side).0
    }

    /// Distance from C0 (px) of the largest falling step outwards on `side` (0: none).
    fn strongest_distance(&self, side: BeadSide) -> i64 {
        self.strongest_of(side).1
    }

    fn strongest_of(&self, side: BeadSide) -> (f64, i64) {
        match side {
            BeadSide::Left => self.strongest[0],
            BeadSide::Right => self.strongest[1],
        }
    }

    /// The largest falling step outwards on `side` and its distance from C0, the first of equals.
    fn scan_strongest(&self, side: BeadSide) -> (f64, i64) {
        (1..).map_while(|i| self.step_out(side, i).map(|g| (g, i))).fold((0.0, 0), |best, (g, i)| {
            if g > best.0 {
                (g, i)
            } else {
                best
            }
        })
    }

    /// Distance from C0 (px, ≥ 1) of the first falling step on `side` that reaches `min_step`
    /// and is a local maximum: the current bead's own edge.
    pub fn first_step(&self, side: BeadSide, min_step: f64) -> Option<i64> {
        let mut i = 1;
        while let Some(here) = self.step_out(side, i) {
            if here >= min_step && here > 0.0 {
                let before = self.step_out(side, i - 1).unwrap_or(f64::NEG_INFINITY);
                let after = self.step_out(side, i + 1).unwrap_or(f64::NEG_INFINITY);
                if here >= before && here >= after {
                    return Some(i);
                }
            }
            i += 1;
        }
        None
    }

    /// The mean of the profile over `lo..=hi` px from C0 on `side` (`None`: none inside).
    fn mean_over(&self, side: BeadSide, lo: i64, hi: i64) -> Option<f64> {
        let s = side.sign_along_n() as i64;
        let v: Vec<f64> = (lo..=hi).filter_map(|k| self.at(s * k)).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    }

    /// The current bead's edge on `side`, with `reference` the step (px⁻¹ gradient) that
    /// the thresholds are shares of: the first falling step of `w2_min_step` × `reference`,
    /// unless a weak step lies inside it with a plateau beyond (see `weak_step`).
    /// Where the ROI cuts the earlier bead before its far edge, there is no strong step: the
    /// weak step is then searched up to the profile's end.
    pub fn own_edge(&self, side: BeadSide, reference: f64, params: &W2Params) -> Option<ProfileEdge> {
        let Some(strong) = self.first_step(side, params.w2_min_step * reference) else {
            return self.weak_step(side, self.reach(side), reference, params);
        };
        Some(self.weak_step(side, strong, reference, params).unwrap_or(ProfileEdge {
            side,
            distance_px: strong,
            rising: false,
            weak: false,
        }))
    }

    /// The last distance from C0 on `side` inside the profile, px.
    fn reach(&self, side: BeadSide) -> i64 {
        let last = self.first + self.values.len() as i64 - 1;
        match side {
            BeadSide::Left => last,
            BeadSide::Right => -self.first,
        }
    }

    /// A weak step on `side` inside the strong falling step at `strong` px: an earlier bead
    /// about as bright as the current bead's toe makes the boundary between them a small step,
    /// falling or rising, and the first strong step is then the earlier bead's far edge. The
    /// candidate is the largest local extremum of the gradient between C0 and `strong`, at
    /// least `w2_weak_step` × `reference`, with a plateau beyond it at least a quarter of
    /// the bead's width long (the earlier bead's visible surface) whose level differs from
    /// the bead's just inside by at least half that share of the bead's contrast, and lies
    /// above the substrate by `neighbour_contrast` of it. Unless that candidate is a rise, a
    /// **valley** comes first: a rise within [`VALLEY_MAX_GAP_PX`] beyond the largest fall, at
    /// least [`VALLEY_RISE_SHARE`] of the threshold and [`VALLEY_RISE_OF_FALL`] of the fall,
    /// from a floor at least [`VALLEY_MIN_DEPTH`] of the contrast deep (the current bead's
    /// dome falls off towards a toe darker than the earlier bead beside it).
    fn weak_step(&self, side: BeadSide, strong: i64, reference: f64, params: &W2Params) -> Option<ProfileEdge> {
        let WeakRange { window, last, min_gradient } = self.weak_range(side, strong, reference, params)?;
        // The largest falling and the largest rising local extremum of the gradient.
        let fall = self.largest_extremum(side, 2..=last, 1.0);
        let rise = self.largest_extremum(side, 2..=last, -1.0);
        let substrate = self.values.iter().copied().fold(f64::INFINITY, f64::min);
        let bead = self.mean_over(side, 0, 2)?;
        let contrast = bead - substrate;
        let plateau_above = |i: i64| {
            self.mean_over(side, i + 2, strong - 2)
                .is_some_and(|p| p - substrate >= params.neighbour_contrast * contrast)
        };
        // The strongest extremum, falling or rising, with the level stepping by half its
        // share of the contrast across it.
        let stepped = |i: i64| -> Option<ProfileEdge> {
            let inside = self.mean_over(side, (i - 2 - window).max(0), i - 2)?;
            let beyond = self.mean_over(side, i + 2, i + 2 + window)?;
            let ok =
                contrast > 0.0 && (inside - beyond).abs() >= 0.5 * params.w2_weak_step * contrast && plateau_above(i);
            ok.then_some(ProfileEdge { side, distance_px: i, rising: beyond > inside, weak: true })
        };
        if rise.0 > fall.0 && rise.0 >= min_gradient {
            if let Some(edge) = stepped(rise.1) {
                return Some(edge);
            }
        }
        if contrast > 0.0 {
            let valley = self.valley_rise(side, fall, last, min_gradient, window, contrast);
            if let Some(i) = valley.filter(|&i| plateau_above(i)) {
                return Some(ProfileEdge { side, distance_px: i, rising: true, weak: true });
            }
        }
        (fall.0 >= rise.0 && fall.0 >= min_gradient).then(|| stepped(fall.1)).flatten()
    }

    /// Where `weak_step` searches on `side` inside the strong step at `strong` px: `None` where
    /// there is no free edge, or where the strong step is the current bead's own edge.
    fn weak_range(&self, side: BeadSide, strong: i64, reference: f64, params: &W2Params) -> Option<WeakRange> {
        // The width so far: the strong step's distance plus the free side's.
        let other = side.other();
        let free = self.first_step(other, params.w2_min_step * reference)?;
        // The earlier bead's far edge lies beyond the current bead's own half-width by the
        // step-over (about 1.17 w from C0 against the free edge's 0.5 w at the flat model's
        // 0.667 w). A strong step no further out than 1.4 times the free edge's distance is
        // the current bead's own edge, and a falloff inside it (a bead rounded towards its
        // toes) is no boundary to an earlier bead.
        if strong < self.reach(side) && (strong as f64) < FAR_EDGE_MIN_RATIO * free as f64 {
            return None;
        }
        let plateau_min = ((strong.min(2 * free) + free) / 4).max(3);
        Some(WeakRange {
            // The level step of an edge spreads over the blur; the plateau windows stay 2 px off it.
            window: ((free / 6).max(2)).min(plateau_min),
            last: strong - plateau_min,
            min_gradient: params.w2_weak_step * reference,
        })
    }

    /// The boundaries on `side` other than `chosen` ([`CrossProfile::w2_edge`]'s) that the
    /// profile offers, nearest C0 first: the largest fall and the largest rise of `weak_step`'s range
    /// (at least 0.2 of its threshold, the valley's share) and the first strong step. Which is
    /// the bead's own edge a frame alone cannot always tell (a boundary of a few levels beside
    /// an earlier bead as bright as the current one); the recording, knowing the bead's width
    /// so far, can.
    pub fn w2_other_edges(&self, side: BeadSide, chosen: Option<ProfileEdge>, params: &W2Params) -> Vec<ProfileEdge> {
        let reference = self.strongest_step(side.other());
        let strong = self.first_step(side, params.w2_min_step * reference);
        let mut edges: Vec<ProfileEdge> = Vec::new();
        if let Some(range) = self.weak_range(side, strong.unwrap_or_else(|| self.reach(side)), reference, params) {
            for (sign, rising) in [(1.0, false), (-1.0, true)] {
                let (size, i) = self.largest_extremum(side, 2..=range.last, sign);
                if i > 0 && size >= VALLEY_RISE_SHARE * range.min_gradient {
                    edges.push(ProfileEdge { side, distance_px: i, rising, weak: true });
                }
            }
        }
        if let Some(i) = strong {
            edges.push(ProfileEdge { side, distance_px: i, rising: false, weak: false });
        }
        edges.retain(|e| chosen.is_none_or(|c| c.distance_px != e.distance_px));
        edges.sort_by_key(|e| e.distance_px);
        edges.dedup_by_key(|e| e.distance_px);
        edges
    }

    /// The largest local extremum of the outward falling step (`sign` 1) or rising step
    /// (`sign` −1) on `side` within `range` px from C0, as `(size, distance)`; `(0, 0)` when
    /// there is none.
    fn largest_extremum(&self, side: BeadSide, range: std::ops::RangeInclusive<i64>, sign: f64) -> (f64, i64) {
        let extremum = |i: i64| -> Option<f64> {
            let (here, before, after) =
                (self.step_out(side, i)?, self.step_out(side, i - 1)?, self.step_out(side, i + 1)?);
            ((here >= before && here >= after) || (here <= before && here <= after)).then_some(here)
        };
        range.filter_map(|i| extremum(i).map(|g| (sign * g, i))).filter(|&(g, _)| g > 0.0).fold((0.0, 0), |b, c| {
            if c.0 > b.0 {
                c
            } else {
                b
            }
        })
    }

    /// A valley's rise beyond the largest `fall` (size, distance) on `side`, no further out than
    /// `last` px: where the current bead's dome darkens its toe below an earlier bead's level,
    /// the profile falls (the dome, at a pixel scale coarse against the bead often the
    /// stronger gradient) and rises again at the boundary within [`VALLEY_MAX_GAP_PX`]. The
    /// boundary is the rise, at least [`VALLEY_RISE_SHARE`] of `min_gradient` and
    /// [`VALLEY_RISE_OF_FALL`] of the fall, the profile rising from its floor between the two
    /// by [`VALLEY_MIN_DEPTH`] of `contrast` within `window` px beyond it; its distance.
    fn valley_rise(
        &self,
        side: BeadSide,
        fall: (f64, i64),
        last: i64,
        min_gradient: f64,
        window: i64,
        contrast: f64,
    ) -> Option<i64> {
        if fall.1 == 0 {
            return None;
        }
        let gap = VALLEY_MAX_GAP_PX as i64;
        let (rise, i) = self.largest_extremum(side, fall.1 + 1..=(fall.1 + gap).min(last), -1.0);
        if i == 0 || rise < VALLEY_RISE_SHARE * min_gradient || rise < VALLEY_RISE_OF_FALL * fall.0 {
            return None;
        }
        let at = |k: i64| self.at(side.sign_along_n() as i64 * k);
        let floor = (fall.1..=i).filter_map(at).fold(f64::INFINITY, f64::min);
        let top = (i..=i + 2 + window).filter_map(at).fold(f64::NEG_INFINITY, f64::max);
        (top - floor >= VALLEY_MIN_DEPTH * contrast).then_some(i)
    }

    /// The W2 edge on `side`: where the current bead ends there ([`CrossProfile::own_edge`],
    /// the thresholds shares of the free side's strongest step).
    pub fn w2_edge(&self, side: BeadSide, params: &W2Params) -> Option<ProfileEdge> {
        let free = side.other();
        self.own_edge(side, self.strongest_step(free), params)
    }

    /// [`CrossProfile::w2_edge`]'s `t` (px along `n`, signed) alone.
    pub fn w2_edge_t(&self, side: BeadSide, params: &W2Params) -> Option<f64> {
        self.w2_edge(side, params).map(|e| e.t_px())
    }

    /// Which side, if either, holds an earlier bead (see the module documentation).
    pub fn neighbour_side(&self, params: &W2Params) -> SideEvidence {
        let none = SideEvidence { side: None, left_contrast: 0.0, right_contrast: 0.0 };
        let strongest = self.strongest_step(BeadSide::Left).max(self.strongest_step(BeadSide::Right));
        let (Some(el), Some(er)) =
            (self.own_edge(BeadSide::Left, strongest, params), self.own_edge(BeadSide::Right, strongest, params))
        else {
            return none;
        };
        let (il, ir) = (el.distance_px, er.distance_px);
        let width = (il + ir) as f64;
        // The bead: the middle half between the two edges; the substrate: the lowest level.
        let inner = |lo: i64, hi: i64| -> Vec<f64> { (lo..=hi).filter_map(|t| self.at(t)).collect() };
        let mut middle = inner(-ir / 2, il / 2);
        middle.sort_by(f64::total_cmp);
        if middle.is_empty() {
            return none;
        }
        let bead = crate::base::stats::quantile(&middle, 0.5);
        let substrate = self.values.iter().copied().fold(f64::INFINITY, f64::min);
        let contrast = bead - substrate;
        if contrast.is_nan() || contrast <= 0.0 {
            return none;
        }
        // The plateau: a quarter width, starting 3 px beyond the edge and no nearer than
        // FAR_EDGE_MIN_RATIO times the other side's half-width: an earlier bead reaches that
        // far out (see `weak_step`), while an edge placed inside a falloff that rounds towards
        // the toe leaves the bead's own outer part beyond it. Where the profile ends sooner,
        // the plateau starts sooner.
        let reach = ((width / 4.0).round() as i64).max(3);
        let plateau = |side: BeadSide, i: i64, other: i64| -> f64 {
            let s = side.sign_along_n() as i64;
            let beyond_bead = ((FAR_EDGE_MIN_RATIO * other as f64).round() as i64).min(self.reach(side) - reach);
            let start = (i + 3).max(beyond_bead);
            let v: Vec<f64> = (start..start + reach).filter_map(|k| self.at(s * k)).collect();
            if v.is_empty() {
                0.0
            } else {
                (v.iter().sum::<f64>() / v.len() as f64 - substrate) / contrast
            }
        };
        // The other side's half-width: its strongest step where that lies beyond its own
        // edge (the toe, where the brightness rounds off towards it).
        let half_width = |side: BeadSide, own: i64| self.strongest_distance(side).max(own);
        let (left_contrast, right_contrast) = (
            plateau(BeadSide::Left, il, half_width(BeadSide::Right, ir)),
            plateau(BeadSide::Right, ir, half_width(BeadSide::Left, il)),
        );
        let side = if left_contrast.max(right_contrast) < params.neighbour_contrast {
            None
        } else if left_contrast >= right_contrast {
            Some(BeadSide::Left)
        } else {
            Some(BeadSide::Right)
        };
        SideEvidence { side, left_contrast, right_contrast }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vertical-travel plane (θ_c = 0: n = +x) with a bead of `w` px at levels
    /// substrate 35, bead 140, earlier bead 105 overlapping it on `side` (or none).
    fn scene(w: f64, neighbour: Option<BeadSide>, step_over: f64) -> Plane {
        scene_with(w, neighbour, step_over, 105.0)
    }

    /// [`scene`] with the earlier bead at level `earlier`.
    fn scene_with(w: f64, neighbour: Option<BeadSide>, step_over: f64, earlier: f64) -> Plane {
        let (width, height) = (400usize, 60usize);
        let c = 200.0;
        let blur = |x: f64| 0.5 * (1.0 + crate::base::special::erf(x / (1.2 * std::f64::consts::SQRT_2)));
        let mut p = Plane::new(width, height);
        for y in 0..height {
            for x in 0..width {
                let q = x as f64 - c;
                let mut v = 35.0;
                if let Some(s) = neighbour {
                    let cn = s.sign_along_n() * step_over * w;
                    v += (earlier - 35.0) * blur(w / 2.0 - (q - cn).abs());
                }
                let e = blur(w / 2.0 - q.abs());
                v = v * (1.0 - e) + 140.0 * e;
                p.data[y * width + x] = v as f32;
            }
        }
        p
    }

    #[test]
    fn the_w2_edge_is_the_current_beads_own_not_the_far_edge() {
        let params = W2Params::default();
        for side in [BeadSide::Left, BeadSide::Right] {
            let plane = scene(100.0, Some(side), 0.667);
            let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
            let t = prof.w2_edge_t(side, &params).unwrap();
            assert!((t - side.sign_along_n() * 50.0).abs() <= 1.0, "{side:?}: {t}");
            let ev = prof.neighbour_side(&params);
            assert_eq!(ev.side, Some(side), "{ev:?}");
        }
        let plane = scene(100.0, None, 0.667);
        let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
        assert_eq!(prof.neighbour_side(&params).side, None);
        // On a W1 bead the rule finds the substrate edge.
        assert!((prof.w2_edge_t(BeadSide::Left, &params).unwrap() - 50.0).abs() <= 1.0);
    }

    #[test]
    fn a_weak_step_to_an_earlier_bead_is_the_own_edge_falling_or_rising() {
        let params = W2Params::default();
        // The earlier bead 10 below and 10 above the current bead (a tenth of its contrast):
        // the first strong step outwards is the earlier bead's far edge, 117 px out.
        for (earlier, rising) in [(130.0, false), (150.0, true)] {
            for side in [BeadSide::Left, BeadSide::Right] {
                let plane = scene_with(100.0, Some(side), 0.667, earlier);
                let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
                let free = if side == BeadSide::Left { BeadSide::Right } else { BeadSide::Left };
                let strong = prof.first_step(side, params.w2_min_step * prof.strongest_step(free));
                assert!(strong.is_some_and(|i| i > 100), "{earlier} {side:?}: the far edge at {strong:?}");
                let edge = prof.w2_edge(side, &params).unwrap();
                let t = edge.t_px();
                assert!((t - side.sign_along_n() * 50.0).abs() <= 1.0, "{earlier} {side:?}: {t}");
                assert_eq!((edge.rising, edge.weak), (rising, true), "{earlier} {side:?}");
                let ev = prof.neighbour_side(&params);
                assert_eq!(ev.side, Some(side), "{earlier}: {ev:?}");
            }
        }
        // No step at all between the beads: the own edge cannot be placed as weak.
        let plane = scene_with(100.0, Some(BeadSide::Left), 0.667, 140.0);
        let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
        assert!(prof.w2_edge(BeadSide::Left, &params).is_none_or(|e| !e.weak));
    }

    #[test]
    fn a_w1_bead_has_no_weak_step_and_a_cut_earlier_bead_still_gives_the_edge() {
        let params = W2Params::default();
        let plane = scene(100.0, None, 0.667);
        let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
        for side in [BeadSide::Left, BeadSide::Right] {
            let edge = prof.w2_edge(side, &params).unwrap();
            assert!(!edge.weak && !edge.rising, "{side:?}: {edge:?}");
        }
        // The earlier bead runs out of the plane before its far edge (160 px bead, its
        // neighbour 0.9 w away reaches 424 px on a 400 px plane).
        let plane = scene_with(160.0, Some(BeadSide::Left), 0.9, 130.0);
        let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
        let edge = prof.w2_edge(BeadSide::Left, &params).unwrap();
        assert!((edge.t_px() - 80.0).abs() <= 1.0 && edge.weak, "{edge:?}");
    }

    /// A bead of `w` px at 140 whose dome darkens it by `dome` levels at its toes
    /// (`dome·(2r)⁴`), the earlier bead at level `earlier` overlapping it on `side` at a
    /// step-over of 0.667 w, blurred by 1.2 px.
    fn valley_scene(w: f64, side: BeadSide, dome: f64, earlier: f64) -> Plane {
        let (width, height) = (200usize, 40usize);
        let c = 100.0;
        let cn = side.sign_along_n() * 0.667 * w;
        let sharp = |q: f64| -> f64 {
            if q.abs() <= w / 2.0 {
                140.0 - dome * (2.0 * q / w).powi(4)
            } else if (q - cn).abs() <= w / 2.0 {
                earlier
            } else {
                35.0
            }
        };
        let taps: Vec<(f64, f64)> = (-24..=24)
            .map(|i| {
                let x = f64::from(i) * 0.2;
                (x, (-x * x / (2.0 * 1.2 * 1.2)).exp())
            })
            .collect();
        let norm: f64 = taps.iter().map(|t| t.1).sum();
        let mut p = Plane::new(width, height);
        for y in 0..height {
            for x in 0..width {
                let q = x as f64 - c;
                p.data[y * width + x] = (taps.iter().map(|&(o, wt)| wt * sharp(q + o)).sum::<f64>() / norm) as f32;
            }
        }
        p
    }

    #[test]
    fn a_valley_rises_at_the_boundary_to_a_brighter_earlier_bead() {
        let params = W2Params::default();
        // On a bead 15 px wide (the 0.445 mm/px camera) the dome falls off towards the toe
        // more steeply than the boundary rises to the earlier bead: the fall is the largest
        // gradient, the boundary the rise beyond it.
        for side in [BeadSide::Left, BeadSide::Right] {
            let plane = valley_scene(15.0, side, 16.0, 138.0);
            let prof = cross_profile(&plane, PointPx::new(100.0, 20.0), 0.0, Polarity::Bright, 15.0);
            let edge = prof.w2_edge(side, &params).unwrap();
            assert!((edge.t_px() - side.sign_along_n() * 7.5).abs() <= 1.0, "{side:?}: {edge:?}");
            assert!(edge.rising && edge.weak, "{side:?}: {edge:?}");
            // An earlier bead darker than the toe: the boundary is the fall, no valley.
            let plane = valley_scene(15.0, side, 16.0, 115.0);
            let prof = cross_profile(&plane, PointPx::new(100.0, 20.0), 0.0, Polarity::Bright, 15.0);
            let edge = prof.w2_edge(side, &params).unwrap();
            assert!((edge.t_px() - side.sign_along_n() * 7.5).abs() <= 1.0, "{side:?}: {edge:?}");
            assert!(!edge.rising, "{side:?}: {edge:?}");
        }
    }

    /// Beside an earlier bead the profile offers the boundaries the rule did not take: on the
    /// valley scene the current bead's dome fall inside the chosen rise and the earlier bead's
    /// far edge outside it (`0.667·w + w/2` = 17.5 px); beside the substrate, none.
    #[test]
    fn the_other_boundaries_are_the_rules_alternatives() {
        let params = W2Params::default();
        for side in [BeadSide::Left, BeadSide::Right] {
            let plane = valley_scene(15.0, side, 16.0, 138.0);
            let prof = cross_profile(&plane, PointPx::new(100.0, 20.0), 0.0, Polarity::Bright, 15.0);
            let chosen = prof.w2_edge(side, &params).unwrap();
            let others = prof.w2_other_edges(side, Some(chosen), &params);
            assert!(others.iter().all(|e| e.distance_px != chosen.distance_px && e.side == side), "{others:?}");
            let far = others.iter().any(|e| !e.weak && (e.distance_px as f64 - 17.5).abs() <= 1.5);
            let dome = others.iter().any(|e| e.weak && !e.rising && e.distance_px < chosen.distance_px);
            assert!(far && dome, "{side:?}: chosen {chosen:?}, others {others:?}");
            assert!(others.windows(2).all(|w| w[0].distance_px < w[1].distance_px), "nearest first: {others:?}");
        }
        let plane = scene(100.0, None, 0.667);
        let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
        for side in [BeadSide::Left, BeadSide::Right] {
            assert!(prof.w2_other_edges(side, prof.w2_edge(side, &params), &params).is_empty(), "{side:?}");
        }
    }

    /// A W1 bead of `w` px whose brightness rounds off towards its toes
    /// (`(1 − k) + k·√(1 − r²)` over the substrate, blurred by `sigma` px), with the noise
    /// of a smoothed frame (σ 1 level).
    fn rounded_scene(w: f64, k: f64, sigma: f64, seed: u64) -> Plane {
        let (width, height) = (400usize, 60usize);
        let c = 200.0;
        let shape = |q: f64| -> f64 {
            let r = q.abs() / (w / 2.0);
            if r >= 1.0 {
                0.0
            } else {
                (1.0 - k) + k * (1.0 - r * r).sqrt()
            }
        };
        // The blur: 41 samples over ±4σ.
        let taps: Vec<(f64, f64)> = (-20..=20)
            .map(|i| {
                let x = f64::from(i) * sigma / 5.0;
                (x, (-x * x / (2.0 * sigma * sigma)).exp())
            })
            .collect();
        let norm: f64 = taps.iter().map(|t| t.1).sum();
        let mut rng = crate::base::rng::Rng::new(seed);
        let mut p = Plane::new(width, height);
        for y in 0..height {
            for x in 0..width {
                let q = x as f64 - c;
                let e: f64 = taps.iter().map(|&(o, wt)| wt * shape(q + o)).sum::<f64>() / norm;
                p.data[y * width + x] = (35.0 + 105.0 * e + 1.0 * rng.normal()) as f32;
            }
        }
        p
    }

    #[test]
    fn a_bead_rounded_towards_its_toes_is_no_earlier_bead() {
        let params = W2Params::default();
        for (k, sigma) in [(0.5, 1.5), (0.5, 3.0), (1.0, 0.5), (1.0, 1.5)] {
            for seed in 1..=8 {
                let plane = rounded_scene(120.0, k, sigma, seed);
                let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Bright, 15.0);
                let ev = prof.neighbour_side(&params);
                assert_eq!(ev.side, None, "rounding {k}, blur {sigma}, seed {seed}: {ev:?}");
                for side in [BeadSide::Left, BeadSide::Right] {
                    let edge = prof.w2_edge(side, &params).unwrap();
                    assert!(!edge.weak, "{k} {sigma} {seed}: {edge:?}");
                }
            }
        }
    }

    #[test]
    fn profile_ends_at_the_plane_border_and_takes_dark_polarity() {
        let plane = scene(60.0, None, 0.667);
        let prof = cross_profile(&plane, PointPx::new(200.0, 30.0), 0.0, Polarity::Dark, 15.0);
        assert_eq!(prof.at(-200), Some(-35.0));
        assert_eq!(prof.at(199), Some(-35.0));
        assert_eq!(prof.at(200), None);
        assert_eq!(prof.at(0), Some(-140.0));
    }
}
