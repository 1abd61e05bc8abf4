//! The next pass of a layer: the path of bead `K + 1` from bead `K`'s measured centerline and
//! widths, at the optimum step-over of an overlapping model (section 3.2.2), and what it
//! predicts for the layer.
//!
//! Frames and conventions: the robot's base frame, mm; `up` is the substrate's normal
//! (`[substrate] normal`). The reference is bead `K`'s TCP path `T(s)` (arc length `s`, the
//! torch's travel while the bead was deposited), with tangent `t(s)` and left normal
//! `n(s) = up × t(s)` (left looking along travel from the `up` side, the sign of
//! `placement.csv`'s `deviation_mm`). Each placed centerline point `p` of bead `K` is written
//! `p = T(s) + q·n + h·up` (`s` the nearest point's arc length, `q` across, `h` above).
//!
//! 1. The bead's placed points (valid `placement.csv` rows of its frames) in `(s, q, h)`,
//!    sorted by `s`; points whose nearest TCP point is an end of the path lie beyond it and
//!    are left out.
//! 2. On a grid of `s` at most `spacing_mm` apart, from the first point to the last: `q̂(s)`
//!    and `ĥ(s)` by a local linear fit (tricube weights, half-width `smoothing_mm`), `ŵ(s)` the
//!    running median of `width_filtered_mm` over `width_window_mm`.
//! 3. The step-over `d(s) = k·ŵ(s)`, `k = 0.667` (flat overlapping model, Xiong) or `0.738`
//!    (tangent, Ding); the next pass `P(s) = T(s) + (q̂(s) + σ·d(s))·n(s) + ĥ(s)·up`, `σ = +1`
//!    to the left, `−1` to the right: away from the earlier beads (the side the layer grows
//!    to), or as given.
//! 4. The layer: each other bead's median offset `o_b` across bead `K`'s smoothed centerline;
//!    its width `W = max(o_b + w_b/2) − min(o_b − w_b/2)` over beads `1..=K` and with the next
//!    pass at `σ·d̄`; with a deposited area `A` (eq. 3.11) the bead height of the parabola
//!    (eq. 3.5, `h = 3A/(2w)`) and the layer height by mass balance, `A/d̄` (each bead adds
//!    `A` over one step-over; `h` itself at `d̄ = 2w/3`). The flat model's overlap and valley
//!    areas at the planned step-over ([`flat_overlap_mm2`], [`flat_valley_mm2`]).

use std::collections::HashMap;

use nalgebra::{Point3, Unit, Vector3};
use serde::Serialize;

use crate::kinematics::joints::JointLog;
use crate::kinematics::placement::{PlacementRow, Polyline};
use crate::kinematics::robot::{SerialChain, TransformParams};
use crate::layer::bead_geometry::{
    deposited_area_mm2, flat_overlap_mm2, flat_overlap_share, flat_valley_mm2, OverlapModel, Profile,
};
use crate::recording::WidthRow;

use super::PlanError;

/// How the next pass is planned.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanParams {
    /// The overlapping model whose optimum step-over is taken.
    pub model: OverlapModel,
    /// The bead planned from (1-based); `None`: the last bead of the recording.
    pub bead: Option<usize>,
    /// The side of bead `K` the next pass goes to; `None`: away from the earlier beads (or
    /// towards the later ones, for a layer's first bead).
    pub side: Option<PassSide>,
    /// Half-width of the centerline's local linear fit, mm of travel.
    pub smoothing_mm: f64,
    /// Length of the running median of the width, mm of travel.
    pub width_window_mm: f64,
    /// The planned path's points are at most this far apart, mm.
    pub spacing_mm: f64,
    /// The process, for the deposited cross-section (eq. 3.11): gives the heights and areas.
    pub deposition: Option<Deposition>,
    /// The design's bead width (`[spec] width_nominal_mm`), mm: gives the design layer.
    pub width_nominal_mm: Option<f64>,
}

impl Default for PlanParams {
    fn default() -> Self {
        PlanParams {
            model: OverlapModel::Flat,
            bead: None,
            side: None,
            smoothing_mm: 2.0,
            width_window_mm: 4.0,
            spacing_mm: 0.5,
            deposition: None,
            width_nominal_mm: None,
        }
    }
}

/// The process parameters of eq. 3.11.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Deposition {
    /// Wire feed speed, m/min.
    pub wfs_m_min: f64,
    /// Wire diameter, mm.
    pub wire_mm: f64,
    /// Deposition efficiency, 0 to 1.
    pub efficiency: f64,
    /// Travel speed, mm/s; `None`: bead `K`'s mean `travel_speed_mm_s` in `placement.csv`.
    pub travel_speed_mm_s: Option<f64>,
}

/// What a plan is made from: one run's rows and the TCP path.
#[derive(Clone, Copy, Debug)]
pub struct PlanInputs<'a> {
    /// `width.csv`: each frame's bead and filtered width.
    pub width: &'a [WidthRow],
    /// `placement.csv`: each frame's placed centerline point.
    pub placement: &'a [PlacementRow],
    /// The TCP over the recording with frame times ([`tcp_path`]).
    pub tcp: &'a Polyline,
    /// The substrate's normal, base frame.
    pub up: Unit<Vector3<f64>>,
}

/// A side of a bead, looking along its travel from the substrate's `up` side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PassSide {
    /// Towards `+n` (`deviation_mm` positive).
    Left,
    /// Towards `−n`.
    Right,
}

impl PassSide {
    /// `+1` left, `−1` right.
    pub fn sign(self) -> f64 {
        match self {
            PassSide::Left => 1.0,
            PassSide::Right => -1.0,
        }
    }

    fn of(offset_mm: f64) -> PassSide {
        if offset_mm >= 0.0 {
            PassSide::Left
        } else {
            PassSide::Right
        }
    }

    fn other(self) -> PassSide {
        match self {
            PassSide::Left => PassSide::Right,
            PassSide::Right => PassSide::Left,
        }
    }
}

/// Where the side came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SideSource {
    /// Given ([`PlanParams::side`]).
    Given,
    /// Away from the earlier beads.
    EarlierBeads,
    /// Towards the later beads (planned from a layer's first bead).
    LaterBeads,
}

/// One point of the planned path: a row of `next_path.csv`, which `measure --path` reads.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PathPoint {
    /// Base frame, mm.
    pub x_mm: f64,
    /// See `x_mm`.
    pub y_mm: f64,
    /// See `x_mm`.
    pub z_mm: f64,
    /// Along bead `K`'s travel from its first placed point, mm.
    pub distance_mm: f64,
    /// Bead `K`'s width there (running median of the filtered width), mm.
    pub width_mm: f64,
    /// The step-over there, mm.
    pub step_over_mm: f64,
}

/// Another bead of the recording, seen from bead `K`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BeadOffset {
    /// Its number.
    pub bead: usize,
    /// Median offset of its placed points from bead `K`'s smoothed centerline, across
    /// (+ left), mm.
    pub offset_mm: f64,
    /// Its median filtered width, mm.
    pub width_mm: f64,
    /// Its points beside bead `K` that gave the offset.
    pub points: usize,
}

/// The overlap the flat model predicts between bead `K` and the next pass (parabola beads of
/// bead `K`'s mean width, the planned mean step-over apart).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PredictedOverlap {
    /// Step-over over width.
    pub step_over_ratio: f64,
    /// The overlap as a share of one bead's cross-section (independent of the height).
    pub overlap_share: f64,
    /// Bead height of the parabola with the deposited area, mm.
    pub bead_height_mm: Option<f64>,
    /// Overlap area, mm².
    pub overlap_mm2: Option<f64>,
    /// Valley area between the crests, mm² (equal to the overlap: a flat layer).
    pub valley_mm2: Option<f64>,
}

/// The layer so far and with the next pass.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayerEstimate {
    /// Beads `1..=K` found beside bead `K`.
    pub beads: usize,
    /// Mean distance between adjacent beads among them, mm (`None` for one bead).
    pub step_over_mm: Option<f64>,
    /// Measured width of beads `1..=K`, mm.
    pub width_mm: f64,
    /// Predicted width with the next pass (as wide as bead `K`), mm.
    pub width_after_mm: f64,
    /// Height by mass balance (`A / step-over`; the bead height for one bead), mm.
    pub height_mm: Option<f64>,
    /// The same with the next pass, mm.
    pub height_after_mm: Option<f64>,
    /// The design: the same beads at the nominal width and the model's step-over.
    pub design: Option<LayerDesign>,
}

/// A layer of beads of the nominal width at the model's step-over.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LayerDesign {
    /// `[spec] width_nominal_mm`.
    pub width_nominal_mm: f64,
    /// The design step-over, mm.
    pub step_over_mm: f64,
    /// Design width of `beads` beads, mm.
    pub width_mm: f64,
    /// Design width of `beads + 1` beads, mm.
    pub width_after_mm: f64,
    /// Design height, mm (with the deposited area).
    pub height_mm: Option<f64>,
}

/// The planned next pass and what it predicts.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NextPass {
    /// The bead planned from.
    pub bead: usize,
    /// The model.
    pub model: OverlapModel,
    /// The side the next pass goes to.
    pub side: PassSide,
    /// Where the side came from.
    pub side_from: SideSource,
    /// The side the layer would have given, where it differs from a given one.
    pub layer_side: Option<PassSide>,
    /// Bead `K`'s placed points used.
    pub points: usize,
    /// Its placed points left out beyond the ends of its TCP path.
    pub points_beyond: usize,
    /// Mean width of bead `K` along the path, mm.
    pub mean_width_mm: f64,
    /// Mean planned step-over, mm.
    pub mean_step_over_mm: f64,
    /// The travel speed of eq. 3.11, mm/s (with a [`Deposition`]).
    pub travel_speed_mm_s: Option<f64>,
    /// The deposited cross-section, eq. 3.11, mm² (with a [`Deposition`]).
    pub deposited_area_mm2: Option<f64>,
    /// The flat model's overlap at that step-over.
    pub overlap: PredictedOverlap,
    /// The other beads' offsets.
    pub other_beads: Vec<BeadOffset>,
    /// The layer.
    pub layer: LayerEstimate,
    /// The path, ordered along travel.
    #[serde(skip)]
    pub path: Vec<PathPoint>,
}

/// The TCP over a joint log, base frame, with frame times: `T_06(q)·T_6T` at every sample,
/// thinned to vertices at least 0.1 mm apart. Samples whose pose cannot be had are skipped.
pub fn tcp_path(chain: &SerialChain, log: &JointLog, tcp: &TransformParams) -> Polyline {
    let tcp_iso = tcp.isometry();
    let points = log.samples().filter_map(|(t, q)| {
        let pose = chain.pose(q).ok()? * tcp_iso;
        Some((log.frame_time(t), Point3::from(pose.translation.vector)))
    });
    Polyline::thinned(points, 0.1)
}

/// A placed point of bead `K` in the TCP path's coordinates.
#[derive(Clone, Copy, Debug)]
struct Sample {
    s_mm: f64,
    q_mm: f64,
    h_mm: f64,
    width_mm: f64,
}

/// A polyline with its arc lengths.
struct Track<'a> {
    line: &'a Polyline,
    cum_mm: Vec<f64>,
    up: Unit<Vector3<f64>>,
}

impl<'a> Track<'a> {
    fn new(line: &'a Polyline, up: Unit<Vector3<f64>>) -> Track<'a> {
        let mut cum_mm = vec![0.0];
        for w in line.points.windows(2) {
            cum_mm.push(cum_mm[cum_mm.len() - 1] + (w[1] - w[0]).norm());
        }
        Track { line, cum_mm, up }
    }

    fn length_mm(&self) -> f64 {
        self.cum_mm.last().copied().unwrap_or(0.0)
    }

    /// `(s, q, h)` of `p`; `None` beyond either end or with no segment.
    fn coords(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let near = self.line.nearest(p, None)?;
        let s = self.cum_mm[near.segment] + (near.point - self.line.points[near.segment]).norm();
        if s <= 1e-9 || s >= self.length_mm() - 1e-9 {
            return None;
        }
        let r = p - near.point;
        let n = self.up.cross(&near.direction.into_inner());
        Some((s, r.dot(&n), r.dot(&self.up)))
    }

    /// The point, tangent and left normal at arc length `s` (clamped to the track).
    fn at(&self, s: f64) -> (Point3<f64>, Vector3<f64>) {
        let last = self.line.points.len() - 2;
        let i = self.cum_mm.partition_point(|&c| c <= s).saturating_sub(1).min(last);
        let (a, b) = (self.line.points[i], self.line.points[i + 1]);
        let len = self.cum_mm[i + 1] - self.cum_mm[i];
        let f = if len > 0.0 { ((s - self.cum_mm[i]) / len).clamp(0.0, 1.0) } else { 0.0 };
        let t = (b - a).normalize();
        (a + (b - a) * f, self.up.cross(&t))
    }
}

/// The planned next pass from bead `K` of a run.
///
/// # Errors
/// [`PlanError`]: no such bead, too few placed points, no TCP path during the bead, or no
/// side to go to (a single bead without [`PlanParams::side`], beads on both sides).
pub fn plan_next(inputs: &PlanInputs<'_>, params: &PlanParams) -> Result<NextPass, PlanError> {
    // 1. The bead, its span and its TCP path.
    let mut beads: Vec<usize> = inputs.width.iter().map(|w| w.bead).filter(|&b| b >= 1).collect();
    beads.sort_unstable();
    beads.dedup();
    let k = match params.bead {
        Some(k) if beads.contains(&k) => k,
        Some(k) => return Err(PlanError::NoSuchBead { bead: k, beads }),
        None => *beads.last().ok_or(PlanError::NoBeads)?,
    };
    let frames: Vec<&WidthRow> = inputs.width.iter().filter(|w| w.bead == k).collect();
    let (t0, t1) = (frames[0].time_s, frames[frames.len() - 1].time_s);
    let sub = sub_path(inputs.tcp, t0, t1);
    if sub.points.len() < 2 {
        return Err(PlanError::NoTcpPath { bead: k, start_s: t0, end_s: t1 });
    }
    let track = Track::new(&sub, inputs.up);
    let by_frame: HashMap<usize, &WidthRow> = inputs.width.iter().map(|w| (w.frame, w)).collect();
    let placed = |b: usize| -> Vec<(Point3<f64>, f64)> {
        inputs
            .placement
            .iter()
            .filter(|p| p.valid == 1)
            .filter_map(|p| {
                let w = by_frame.get(&p.frame).filter(|w| w.bead == b)?;
                Some((Point3::new(p.x_mm?, p.y_mm?, p.z_mm?), w.width_filtered_mm?))
            })
            .collect()
    };
    let own = placed(k);
    let mut samples: Vec<Sample> = own
        .iter()
        .filter_map(|(p, w)| {
            let (s_mm, q_mm, h_mm) = track.coords(p)?;
            Some(Sample { s_mm, q_mm, h_mm, width_mm: *w })
        })
        .collect();
    let points_beyond = own.len() - samples.len();
    if samples.len() < 3 {
        return Err(PlanError::TooFewPoints { bead: k, points: samples.len() });
    }
    samples.sort_by(|a, b| a.s_mm.total_cmp(&b.s_mm));

    // 2. The smoothed centerline and width on a grid along the travel.
    let smooth = Smoothed { samples: &samples, half_mm: params.smoothing_mm, window_mm: params.width_window_mm };
    let (s_first, s_last) = (samples[0].s_mm, samples[samples.len() - 1].s_mm);
    let steps = ((s_last - s_first) / params.spacing_mm).ceil().max(1.0) as usize;
    let grid: Vec<f64> = (0..=steps).map(|i| s_first + (s_last - s_first) * i as f64 / steps as f64).collect();

    // 4 (first half). The other beads across bead K, which set the side.
    let other_beads: Vec<BeadOffset> =
        beads.iter().filter(|&&b| b != k).filter_map(|&b| bead_offset(b, &placed(b), &track, &smooth)).collect();
    let (side, side_from, layer_side) = match (params.side, layer_side(k, &other_beads)) {
        (Some(s), found) => {
            let differs = found.ok().flatten().map(|(l, _)| l).filter(|&l| l != s);
            (s, SideSource::Given, differs)
        }
        (None, Ok(Some((s, from)))) => (s, from, None),
        (None, Ok(None)) => return Err(PlanError::NeedsSide { bead: k }),
        (None, Err(e)) => return Err(e),
    };

    // 3. The next pass.
    let share = params.model.step_over_share();
    let mut path: Vec<PathPoint> = grid
        .iter()
        .map(|&s| {
            let (t, n) = track.at(s);
            let width_mm = smooth.width(s);
            let step_over_mm = share * width_mm;
            let p = t
                + n * (smooth.fit(s, |x| x.q_mm) + side.sign() * step_over_mm)
                + inputs.up.into_inner() * smooth.fit(s, |x| x.h_mm);
            PathPoint { x_mm: p.x, y_mm: p.y, z_mm: p.z, distance_mm: s - s_first, width_mm, step_over_mm }
        })
        .collect();
    path = densified(path, params.spacing_mm);
    let mean_width_mm = path.iter().map(|p| p.width_mm).sum::<f64>() / path.len() as f64;
    let mean_step_over_mm = share * mean_width_mm;

    // 4. The overlap and the layer.
    let travel_speed_mm_s = params.deposition.and_then(|d| {
        d.travel_speed_mm_s.or_else(|| {
            let v: Vec<f64> = inputs
                .placement
                .iter()
                .filter(|p| p.valid == 1 && by_frame.get(&p.frame).is_some_and(|w| w.bead == k))
                .filter_map(|p| p.travel_speed_mm_s)
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        })
    });
    let area = params
        .deposition
        .zip(travel_speed_mm_s)
        .map(|(d, ts)| deposited_area_mm2(d.wfs_m_min, ts, d.wire_mm, d.efficiency));
    let bead_height_mm = area.and_then(|a| Profile::Parabola.height_for_area(mean_width_mm, a));
    let overlap = PredictedOverlap {
        step_over_ratio: share,
        overlap_share: flat_overlap_share(mean_width_mm, mean_step_over_mm),
        bead_height_mm,
        overlap_mm2: bead_height_mm.map(|h| flat_overlap_mm2(mean_width_mm, h, mean_step_over_mm)),
        valley_mm2: bead_height_mm.map(|h| flat_valley_mm2(mean_width_mm, h, mean_step_over_mm)),
    };
    let layer = layer_estimate(k, &other_beads, mean_width_mm, side.sign() * mean_step_over_mm, area, params);
    Ok(NextPass {
        bead: k,
        model: params.model,
        side,
        side_from,
        layer_side,
        points: samples.len(),
        points_beyond,
        mean_width_mm,
        mean_step_over_mm,
        travel_speed_mm_s,
        deposited_area_mm2: area,
        overlap,
        other_beads,
        layer,
        path,
    })
}

/// The part of `path` whose vertex times lie in `[t0, t1]`.
fn sub_path(path: &Polyline, t0: f64, t1: f64) -> Polyline {
    let keep = |i: usize| path.times_s.get(i).is_some_and(|&t| t >= t0 && t <= t1);
    let idx: Vec<usize> = (0..path.points.len()).filter(|&i| keep(i)).collect();
    Polyline {
        points: idx.iter().map(|&i| path.points[i]).collect(),
        times_s: idx.iter().map(|&i| path.times_s[i]).collect(),
    }
}

/// The fits over bead `K`'s samples (sorted by `s`).
struct Smoothed<'a> {
    samples: &'a [Sample],
    half_mm: f64,
    window_mm: f64,
}

impl Smoothed<'_> {
    /// The samples within `half` of `s`, widened to the three nearest where fewer.
    fn around(&self, s: f64, half: f64) -> (&[Sample], f64) {
        let lo = self.samples.partition_point(|x| x.s_mm < s - half);
        let hi = self.samples.partition_point(|x| x.s_mm <= s + half);
        if hi - lo >= 3 || self.samples.len() < 3 {
            return (&self.samples[lo..hi], half);
        }
        let mut d: Vec<f64> = self.samples.iter().map(|x| (x.s_mm - s).abs()).collect();
        d.sort_by(f64::total_cmp);
        let wider = d[2] * 1.01 + 1e-9;
        let lo = self.samples.partition_point(|x| x.s_mm < s - wider);
        let hi = self.samples.partition_point(|x| x.s_mm <= s + wider);
        (&self.samples[lo..hi], wider)
    }

    /// Local linear fit of `value` at `s` (tricube weights).
    fn fit(&self, s: f64, value: impl Fn(&Sample) -> f64) -> f64 {
        let (near, half) = self.around(s, self.half_mm);
        let (mut s0, mut s1, mut s2, mut t0, mut t1) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for x in near {
            let u = ((x.s_mm - s) / half).abs().min(1.0);
            let w = (1.0 - u.powi(3)).powi(3).max(1e-6);
            let (dx, y) = (x.s_mm - s, value(x));
            s0 += w;
            s1 += w * dx;
            s2 += w * dx * dx;
            t0 += w * y;
            t1 += w * dx * y;
        }
        let det = s0 * s2 - s1 * s1;
        if det.abs() <= 1e-12 * s0 * s2.max(1e-12) {
            return t0 / s0;
        }
        (s2 * t0 - s1 * t1) / det
    }

    /// Running median of the width over `window_mm` around `s`.
    fn width(&self, s: f64) -> f64 {
        let (near, _) = self.around(s, self.window_mm / 2.0);
        let mut w: Vec<f64> = near.iter().map(|x| x.width_mm).collect();
        w.sort_by(f64::total_cmp);
        crate::base::stats::quantile(&w, 0.5)
    }
}

/// Bead `b`'s median offset across bead `K`'s smoothed centerline, over its points beside it.
fn bead_offset(
    b: usize,
    points: &[(Point3<f64>, f64)],
    track: &Track<'_>,
    smooth: &Smoothed<'_>,
) -> Option<BeadOffset> {
    let (s_first, s_last) = (smooth.samples[0].s_mm, smooth.samples[smooth.samples.len() - 1].s_mm);
    let mut offsets = Vec::new();
    let mut widths = Vec::new();
    for (p, w) in points {
        let Some((s, q, _)) = track.coords(p) else { continue };
        if (s_first..=s_last).contains(&s) {
            offsets.push(q - smooth.fit(s, |x| x.q_mm));
            widths.push(*w);
        }
    }
    if offsets.is_empty() {
        return None;
    }
    offsets.sort_by(f64::total_cmp);
    widths.sort_by(f64::total_cmp);
    Some(BeadOffset {
        bead: b,
        offset_mm: crate::base::stats::quantile(&offsets, 0.5),
        width_mm: crate::base::stats::quantile(&widths, 0.5),
        points: offsets.len(),
    })
}

/// The side the layer grows to from bead `k`: away from the earlier beads, else towards the
/// next later one; `None` for a bead alone.
///
/// # Errors
/// [`PlanError::BeadsOnBothSides`] when the earlier beads lie on both sides.
fn layer_side(k: usize, others: &[BeadOffset]) -> Result<Option<(PassSide, SideSource)>, PlanError> {
    let earlier: Vec<&BeadOffset> = others.iter().filter(|o| o.bead < k).collect();
    if !earlier.is_empty() {
        let left = earlier.iter().filter(|o| o.offset_mm > 0.0).count();
        if left != 0 && left != earlier.len() {
            return Err(PlanError::BeadsOnBothSides { bead: k });
        }
        return Ok(Some((PassSide::of(earlier[0].offset_mm).other(), SideSource::EarlierBeads)));
    }
    Ok(others.iter().find(|o| o.bead > k).map(|o| (PassSide::of(o.offset_mm), SideSource::LaterBeads)))
}

/// The layer of beads `1..=k` and with the next pass at `next_offset_mm`.
fn layer_estimate(
    k: usize,
    others: &[BeadOffset],
    width_k_mm: f64,
    next_offset_mm: f64,
    area: Option<f64>,
    params: &PlanParams,
) -> LayerEstimate {
    let mut layer: Vec<(f64, f64)> = others.iter().filter(|o| o.bead < k).map(|o| (o.offset_mm, o.width_mm)).collect();
    layer.push((0.0, width_k_mm));
    let extent = |beads: &[(f64, f64)]| {
        let hi = beads.iter().map(|(o, w)| o + w / 2.0).fold(f64::NEG_INFINITY, f64::max);
        let lo = beads.iter().map(|(o, w)| o - w / 2.0).fold(f64::INFINITY, f64::min);
        hi - lo
    };
    let mean_step = |beads: &[(f64, f64)]| {
        let mut o: Vec<f64> = beads.iter().map(|b| b.0).collect();
        o.sort_by(f64::total_cmp);
        (o.len() >= 2).then(|| (o[o.len() - 1] - o[0]) / (o.len() - 1) as f64)
    };
    let width_mm = extent(&layer);
    let step_over_mm = mean_step(&layer);
    let mut after = layer.clone();
    after.push((next_offset_mm, width_k_mm));
    // Mass balance: each bead adds its area over one step-over.
    let height = |step: Option<f64>, w: f64| match step {
        Some(d) if d > 0.0 => area.map(|a| a / d),
        _ => area.and_then(|a| Profile::Parabola.height_for_area(w, a)),
    };
    let design = params.width_nominal_mm.map(|w_n| {
        let d_n = params.model.step_over_share() * w_n;
        let n = layer.len() as f64;
        LayerDesign {
            width_nominal_mm: w_n,
            step_over_mm: d_n,
            width_mm: w_n + (n - 1.0) * d_n,
            width_after_mm: w_n + n * d_n,
            height_mm: area.map(|a| a / d_n),
        }
    });
    LayerEstimate {
        beads: layer.len(),
        step_over_mm,
        width_mm,
        width_after_mm: extent(&after),
        height_mm: height(step_over_mm, width_k_mm),
        height_after_mm: height(mean_step(&after), width_k_mm),
        design,
    }
}

/// `path` with points put in between where two are further apart than `spacing_mm`.
fn densified(path: Vec<PathPoint>, spacing_mm: f64) -> Vec<PathPoint> {
    let mut out: Vec<PathPoint> = Vec::with_capacity(path.len());
    for p in path {
        if let Some(q) = out.last().cloned() {
            let gap = ((p.x_mm - q.x_mm).powi(2) + (p.y_mm - q.y_mm).powi(2) + (p.z_mm - q.z_mm).powi(2)).sqrt();
            let parts = (gap / spacing_mm).ceil() as usize;
            for j in 1..parts {
                let f = j as f64 / parts as f64;
                let mix = |a: f64, b: f64| a + (b - a) * f;
                out.push(PathPoint {
                    x_mm: mix(q.x_mm, p.x_mm),
                    y_mm: mix(q.y_mm, p.y_mm),
                    z_mm: mix(q.z_mm, p.z_mm),
                    distance_mm: mix(q.distance_mm, p.distance_mm),
                    width_mm: mix(q.width_mm, p.width_mm),
                    step_over_mm: mix(q.step_over_mm, p.step_over_mm),
                });
            }
        }
        out.push(p);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADING_RAD: f64 = 0.5;
    const SPEED_MM_S: f64 = 10.0;
    const FPS: f64 = 12.0;

    /// Bead 1 along a straight TCP path from (100, 50, 20) at 10 mm/s for 5 s, filmed 20 mm
    /// behind the torch: its centerline wanders `0.5·sin(2πξ/50)` off the path, its width is
    /// `6.5 + 0.3·sin(2πξ/40)`; bead 2 (frames after it) lies 4.3 mm to its left.
    fn layer() -> (Vec<WidthRow>, Vec<PlacementRow>, Polyline) {
        let (t, n) = (
            Vector3::new(HEADING_RAD.cos(), HEADING_RAD.sin(), 0.0),
            Vector3::new(-HEADING_RAD.sin(), HEADING_RAD.cos(), 0.0),
        );
        let origin = Point3::new(100.0, 50.0, 20.0);
        // Pass 1 for 5 s, then pass 2 4.3 mm to its left.
        let tcp_at = |i: usize| {
            let (k, j) = (i / 250, (i % 250) as f64);
            (i as f64 * 0.02, origin + n * (4.3 * k as f64) + t * (j * 0.2))
        };
        let tcp = Polyline::thinned((0..500).map(tcp_at), 0.1);
        let (mut width, mut placement) = (Vec::new(), Vec::new());
        for frame in 0..120 {
            let time_s = frame as f64 / FPS;
            let (bead, local_s, left_mm) = if frame < 60 { (1, time_s, 0.0) } else { (2, time_s - 5.0, 4.3) };
            let xi = SPEED_MM_S * local_s - 20.0;
            let valid = (5.0..30.0).contains(&xi);
            let w_mm = width_at(xi);
            let p = center_at(xi) + n * left_mm;
            width.push(WidthRow {
                frame,
                file: format!("f{frame}.png"),
                time_s,
                valid: u8::from(valid),
                width_px: None,
                width_mm: Some(w_mm),
                center_u: None,
                center_v: None,
                width_filtered_mm: Some(w_mm),
                reason: None,
                bead,
                width_u_mm: None,
                center_u_px: None,
            });
            placement.push(PlacementRow {
                frame,
                time_s,
                valid: u8::from(valid),
                x_mm: valid.then_some(p.x),
                y_mm: valid.then_some(p.y),
                z_mm: valid.then_some(p.z),
                tcp_x_mm: None,
                tcp_y_mm: None,
                tcp_z_mm: None,
                travel_speed_mm_s: Some(SPEED_MM_S),
                manipulability: None,
                reason: None,
                deviation_mm: None,
                travel_direction_deg: None,
                est_x_mm: None,
                est_y_mm: None,
                center_u_mm: None,
                correction_mm: None,
                correction_u_mm: None,
                width_error_mm: None,
                correction_tool_x_mm: None,
                correction_tool_y_mm: None,
            });
        }
        (width, placement, tcp)
    }

    fn width_at(xi: f64) -> f64 {
        6.5 + 0.3 * (2.0 * std::f64::consts::PI * xi / 40.0).sin()
    }

    fn center_at(xi: f64) -> Point3<f64> {
        let (t, n) = (
            Vector3::new(HEADING_RAD.cos(), HEADING_RAD.sin(), 0.0),
            Vector3::new(-HEADING_RAD.sin(), HEADING_RAD.cos(), 0.0),
        );
        Point3::new(100.0, 50.0, 20.0) + t * xi + n * (0.5 * (2.0 * std::f64::consts::PI * xi / 50.0).sin())
    }

    #[test]
    fn the_plan_follows_the_wandering_centerline_at_the_local_step_over() {
        let (width, placement, tcp) = layer();
        let inputs = PlanInputs { width: &width, placement: &placement, tcp: &tcp, up: Vector3::z_axis() };
        let params = PlanParams { bead: Some(1), ..PlanParams::default() };
        let plan = plan_next(&inputs, &params).unwrap();
        assert_eq!((plan.side, plan.side_from), (PassSide::Left, SideSource::LaterBeads));
        let n = Vector3::new(-HEADING_RAD.sin(), HEADING_RAD.cos(), 0.0);
        let length = plan.path.last().unwrap().distance_mm;
        let mut worst = 0.0f64;
        for p in plan.path.iter().filter(|p| p.distance_mm > 2.0 && p.distance_mm < length - 2.0) {
            // The optimum at the point's own ξ (distance from the first point, at ξ = 5 mm).
            let xi = 5.0 + p.distance_mm;
            let optimum = center_at(xi) + n * (FLAT_STEP_OVER_FOR_TEST * width_at(xi));
            worst = worst.max((Point3::new(p.x_mm, p.y_mm, p.z_mm) - optimum).norm());
        }
        assert!(worst < 0.02, "{worst}");
        assert!(plan.path.windows(2).all(|w| w[1].distance_mm > w[0].distance_mm));
        assert_eq!(plan.other_beads.len(), 1);
        assert!((plan.other_beads[0].offset_mm - 4.3).abs() < 0.01, "{:?}", plan.other_beads);
        // From bead 2: away from bead 1, the layer two beads wide.
        let plan2 = plan_next(&inputs, &PlanParams { width_nominal_mm: Some(6.5), ..PlanParams::default() });
        let plan2 = plan2.unwrap();
        assert_eq!((plan2.bead, plan2.side, plan2.side_from), (2, PassSide::Left, SideSource::EarlierBeads));
        let design = plan2.layer.design.as_ref().unwrap();
        assert!((design.width_mm - 6.5 * 1.667).abs() < 1e-9);
        assert!((plan2.layer.step_over_mm.unwrap() - 4.3).abs() < 0.01);
    }

    /// `0.667`, written out: the test's optimum does not lean on the constant it checks.
    const FLAT_STEP_OVER_FOR_TEST: f64 = 0.667;

    #[test]
    fn heights_from_the_deposited_area_and_the_refusals() {
        let (width, placement, tcp) = layer();
        let inputs = PlanInputs { width: &width, placement: &placement, tcp: &tcp, up: Vector3::z_axis() };
        let deposition = Deposition { wfs_m_min: 6.0, wire_mm: 1.2, efficiency: 1.0, travel_speed_mm_s: None };
        let plan = plan_next(&inputs, &PlanParams { deposition: Some(deposition), ..PlanParams::default() }).unwrap();
        let area = deposited_area_mm2(6.0, SPEED_MM_S, 1.2, 1.0);
        assert_eq!(plan.travel_speed_mm_s, Some(SPEED_MM_S));
        assert!((plan.deposited_area_mm2.unwrap() - area).abs() < 1e-12);
        // At the flat optimum (0.667, 2/3 rounded) the overlap fills the valley to 0.4 %; the layer's height is A
        // over its step-over.
        let o = &plan.overlap;
        assert!((o.overlap_mm2.unwrap() - o.valley_mm2.unwrap()).abs() < 5e-3 * o.overlap_mm2.unwrap());
        assert!((plan.layer.height_mm.unwrap() - area / plan.layer.step_over_mm.unwrap()).abs() < 1e-12);
        // A bead that is not there; a bead alone with no side.
        let err = plan_next(&inputs, &PlanParams { bead: Some(3), ..PlanParams::default() }).unwrap_err();
        assert_eq!(err, PlanError::NoSuchBead { bead: 3, beads: vec![1, 2] });
        let alone: Vec<WidthRow> = width.iter().filter(|w| w.bead == 1).cloned().collect();
        let inputs = PlanInputs { width: &alone, ..inputs };
        assert_eq!(plan_next(&inputs, &PlanParams::default()).unwrap_err(), PlanError::NeedsSide { bead: 1 });
        let right = plan_next(&inputs, &PlanParams { side: Some(PassSide::Right), ..PlanParams::default() }).unwrap();
        assert_eq!((right.side, right.side_from), (PassSide::Right, SideSource::Given));
    }
}
