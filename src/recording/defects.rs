//! The out-of-spec segments of each bead (`defects.csv`) and each bead's verdict, found frame
//! by frame as the rows come (so that `watch` raises an alarm the moment a segment counts) by
//! one [`DefectTracker`], which `measure` and `check` feed from the rows written and `watch`
//! from the rows as they are measured. `docs/spec.md` describes the rules.
//!
//! A bead is judged from its first valid frame on (the camera, behind the torch, sees the
//! bead's start only after the torch has moved on): distances along the bead are the TCP's
//! travel since that frame (the origin `compare` uses), and its valid share runs to its last
//! valid frame. Per kind:
//!
//! - `too_narrow`, `too_wide`: the measured width of every frame with a measurement (valid or
//!   rejected by the filter; a `one_edge` frame, whose width is the filter's, aside), through a
//!   running median of [`MEDIAN_WINDOW`] readings, outside the band of `width_nominal_mm ±
//!   width_tolerance_mm`.
//! - `width_rate`: the change of that median width over [`RATE_BASELINE_MM`] of travel, per mm,
//!   beyond `max_width_rate`.
//! - `off_path`: the placed frames' `deviation_mm`, through the same running median, beyond
//!   `max_deviation_mm`.
//! - `unmeasured`: a stretch of frames that are not valid between two valid frames of the bead
//!   (with `min_valid_share`).
//!
//! A violation counts when it lasts `min_length_mm` of travel (where the frames have distances
//! and the spec gives it), else when it spans `min_frames` frames (default
//! [`DEFAULT_MIN_FRAMES`]).

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::base::table::TableError;
use crate::config::spec::SpecParams;
use crate::kinematics::placement::PlacementRow;
use crate::recording::WidthRow;
use crate::vision::Reason;

/// Readings in the running median that the width and deviation are judged through (an odd
/// number: the median of the reading and two on either side).
pub const MEDIAN_WINDOW: usize = 5;
/// The width rate is the change of the median width over this much travel, per mm, mm.
pub const RATE_BASELINE_MM: f64 = 1.0;
/// Frames a violation must span to count when the spec gives neither `min_frames` nor (with
/// distances) `min_length_mm`.
pub const DEFAULT_MIN_FRAMES: usize = 3;

/// What a segment violates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DefectKind {
    /// Width below the band.
    TooNarrow,
    /// Width above the band.
    TooWide,
    /// Width changing faster than `max_width_rate`.
    WidthRate,
    /// Centerline further from the path than `max_deviation_mm`.
    OffPath,
    /// Frames without a valid measurement inside the bead.
    Unmeasured,
}

impl DefectKind {
    /// Every kind, in `defects.csv`'s order of documentation.
    pub const ALL: [DefectKind; 5] = [
        DefectKind::TooNarrow,
        DefectKind::TooWide,
        DefectKind::WidthRate,
        DefectKind::OffPath,
        DefectKind::Unmeasured,
    ];

    /// The name written to `defects.csv`, e.g. `too_narrow`.
    pub fn code(self) -> &'static str {
        match self {
            DefectKind::TooNarrow => "too_narrow",
            DefectKind::TooWide => "too_wide",
            DefectKind::WidthRate => "width_rate",
            DefectKind::OffPath => "off_path",
            DefectKind::Unmeasured => "unmeasured",
        }
    }
}

/// One row of `defects.csv`: an out-of-spec segment of a bead. Column names and order are a
/// contract (`docs/csv.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DefectRow {
    /// Bead number (1-based).
    pub bead: usize,
    /// What it violates.
    pub kind: DefectKind,
    /// Capture time of its first frame, s.
    pub start_s: f64,
    /// Capture time of its last frame, s.
    pub end_s: f64,
    /// Its first frame (0-based, as in `width.csv`).
    pub start_frame: usize,
    /// Its last frame.
    pub end_frame: usize,
    /// Distance along the bead of its first frame, mm (empty without travel distances).
    pub start_mm: Option<f64>,
    /// Distance along the bead of its last frame, mm.
    pub end_mm: Option<f64>,
    /// `end_mm − start_mm`, mm.
    pub length_mm: Option<f64>,
    /// Frames it spans, `end_frame − start_frame + 1`.
    pub frames: usize,
    /// The worst value: the narrowest or widest median width (mm), the largest width rate
    /// (mm/mm), the deviation furthest off (mm, signed); empty for `unmeasured`.
    pub worst: Option<f64>,
    /// The frame of the worst value.
    pub worst_frame: Option<usize>,
    /// Where the worst value lies on the part: the placed centerline point C, base frame, mm
    /// (empty without placement).
    pub worst_x_mm: Option<f64>,
    /// See `worst_x_mm`.
    pub worst_y_mm: Option<f64>,
    /// See `worst_x_mm`.
    pub worst_z_mm: Option<f64>,
    /// The limit it crossed: the band's low or high end (mm), `max_width_rate`,
    /// `max_deviation_mm`; empty for `unmeasured`.
    pub limit: Option<f64>,
    /// For `unmeasured`: the commonest reason of its frames (`obscured`, `no_edge_pair`, …).
    pub reason: Option<String>,
}

/// What the tracker needs of one frame: its `width.csv` row and, with placement, its
/// `placement.csv` row.
#[derive(Clone, Debug, PartialEq)]
pub struct DefectSample {
    /// Frame index.
    pub frame: usize,
    /// Capture time, s.
    pub time_s: f64,
    /// Bead number, 0 between beads.
    pub bead: usize,
    /// Whether the width row is valid.
    pub valid: bool,
    /// The width row's reason code, if any.
    pub reason: Option<String>,
    /// The measured width, mm, where the frame has its own measurement (not `one_edge`).
    pub width_mm: Option<f64>,
    /// `deviation_mm` of a placed frame.
    pub deviation_mm: Option<f64>,
    /// The TCP, base frame, mm.
    pub tcp_mm: Option<[f64; 3]>,
    /// The placed centerline point C, base frame, mm.
    pub point_mm: Option<[f64; 3]>,
}

impl DefectSample {
    /// The sample of a frame's rows.
    pub fn of(width: &WidthRow, placement: Option<&PlacementRow>) -> DefectSample {
        let own_width = !matches!(width.reason, Some(Reason::OneEdge));
        let placed = placement.filter(|p| p.valid == 1);
        let xyz = |x: Option<f64>, y: Option<f64>, z: Option<f64>| Some([x?, y?, z?]);
        DefectSample {
            frame: width.frame,
            time_s: width.time_s,
            bead: width.bead,
            valid: width.valid == 1,
            reason: width.reason.as_ref().map(Reason::code),
            width_mm: width.width_mm.filter(|w| own_width && w.is_finite()),
            deviation_mm: placed.and_then(|p| p.deviation_mm).filter(|d| d.is_finite()),
            tcp_mm: placement.and_then(|p| xyz(p.tcp_x_mm, p.tcp_y_mm, p.tcp_z_mm)),
            point_mm: placed.and_then(|p| xyz(p.x_mm, p.y_mm, p.z_mm)).filter(|t| t.iter().all(|v| v.is_finite())),
        }
    }
}

/// What the tracker reports as frames come.
#[derive(Clone, Debug, PartialEq)]
pub enum DefectEvent {
    /// A segment has just lasted long enough to count (it may go on): the alarm.
    Alarm {
        /// Bead.
        bead: usize,
        /// What it violates.
        kind: DefectKind,
        /// Its first frame.
        start_frame: usize,
        /// The frame that made it count.
        frame: usize,
        /// Its time, s.
        time_s: f64,
        /// The worst value so far (see [`DefectRow::worst`]).
        worst: Option<f64>,
    },
    /// A segment that counts has ended: its row.
    Defect(DefectRow),
    /// A bead has ended: its verdict.
    Bead(BeadVerdict),
}

/// A bead's verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeadVerdict {
    /// Bead number.
    pub bead: usize,
    /// Frames from its first valid frame to its last (0 when none is valid).
    pub frames: usize,
    /// Valid frames among them.
    pub valid: usize,
    /// `valid / frames` (empty when no frame is valid).
    pub valid_share: Option<f64>,
    /// Its defects by kind.
    pub defects: BTreeMap<DefectKind, usize>,
    /// Within the spec: no defect, the valid share at least `min_valid_share`, and a valid
    /// frame to judge it by.
    pub in_spec: bool,
}

/// A point of a bead where a segment starts, ends or is worst.
#[derive(Clone, Copy, Debug, PartialEq)]
struct At {
    frame: usize,
    time_s: f64,
    s_mm: Option<f64>,
    point_mm: Option<[f64; 3]>,
}

/// A running median over the last [`MEDIAN_WINDOW`] readings, centred: each reading comes out
/// once the readings after it are in (or the bead ends), with the median around it.
#[derive(Clone, Debug, Default)]
struct CentredMedian {
    buf: VecDeque<(At, f64)>,
    next: usize,
}

impl CentredMedian {
    const HALF: usize = MEDIAN_WINDOW / 2;

    fn push(&mut self, at: At, v: f64) -> Option<(At, f64)> {
        self.buf.push_back((at, v));
        if self.buf.len() > MEDIAN_WINDOW {
            self.buf.pop_front();
            self.next -= 1;
        }
        (self.buf.len() - 1 - self.next >= Self::HALF).then(|| self.emit())
    }

    fn flush(&mut self) -> Vec<(At, f64)> {
        let mut out = Vec::new();
        while self.next < self.buf.len() {
            out.push(self.emit());
        }
        self.buf.clear();
        self.next = 0;
        out
    }

    fn emit(&mut self) -> (At, f64) {
        let i = self.next;
        let lo = i.saturating_sub(Self::HALF);
        let hi = (i + Self::HALF).min(self.buf.len() - 1);
        let mut values: Vec<f64> = self.buf.range(lo..=hi).map(|(_, v)| *v).collect();
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let median = if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) };
        self.next += 1;
        (self.buf[i].0, median)
    }
}

/// A segment in the making.
#[derive(Clone, Debug)]
struct Run {
    start: At,
    end: At,
    worst: Option<f64>,
    worst_at: At,
    alarmed: bool,
    reasons: BTreeMap<String, usize>,
}

impl Run {
    fn new(at: At, value: Option<f64>) -> Run {
        Run { start: at, end: at, worst: value, worst_at: at, alarmed: false, reasons: BTreeMap::new() }
    }
}

/// How long a violation must last.
#[derive(Clone, Copy, Debug)]
struct MinLength {
    mm: Option<f64>,
    frames: usize,
}

impl MinLength {
    fn counts(&self, run: &Run) -> bool {
        match (self.mm, run.start.s_mm, run.end.s_mm) {
            (Some(min), Some(a), Some(b)) => b - a >= min,
            _ => run.end.frame - run.start.frame + 1 >= self.frames,
        }
    }
}

/// One kind's segments of a bead: a run of violating readings, closed by a reading in spec.
#[derive(Clone, Debug)]
struct KindTracker {
    kind: DefectKind,
    limit: f64,
    run: Option<Run>,
    /// Counts at any length (the width rate, already taken over [`RATE_BASELINE_MM`]).
    any_length: bool,
    /// Whether one value is worse than another: lower for `too_narrow`, higher for
    /// `too_wide`, further from 0 for the rate and the deviation.
    worse: fn(f64, f64) -> bool,
}

impl KindTracker {
    fn new(kind: DefectKind, limit: f64) -> KindTracker {
        let worse: fn(f64, f64) -> bool = match kind {
            DefectKind::TooNarrow => |a, b| a < b,
            DefectKind::TooWide => |a, b| a > b,
            _ => |a: f64, b: f64| a.abs() > b.abs(),
        };
        KindTracker { kind, limit, run: None, any_length: kind == DefectKind::WidthRate, worse }
    }

    fn min(&self, min: MinLength) -> MinLength {
        if self.any_length {
            MinLength { mm: None, frames: 1 }
        } else {
            min
        }
    }

    /// A judged reading, `violating` the spec or not.
    fn reading(
        &mut self,
        bead: usize,
        at: At,
        value: f64,
        violating: bool,
        min: MinLength,
        events: &mut Vec<DefectEvent>,
    ) {
        let worse = self.worse;
        let min = self.min(min);
        if !violating {
            self.close(bead, min, events);
            return;
        }
        let run = self.run.get_or_insert_with(|| Run::new(at, Some(value)));
        run.end = at;
        if run.worst.is_none_or(|w| worse(value, w)) {
            run.worst = Some(value);
            run.worst_at = at;
        }
        if !run.alarmed && min.counts(run) {
            run.alarmed = true;
            events.push(DefectEvent::Alarm {
                bead,
                kind: self.kind,
                start_frame: run.start.frame,
                frame: at.frame,
                time_s: at.time_s,
                worst: run.worst,
            });
        }
    }

    fn close(&mut self, bead: usize, min: MinLength, events: &mut Vec<DefectEvent>) {
        let min = self.min(min);
        if let Some(run) = self.run.take() {
            if min.counts(&run) {
                events.push(DefectEvent::Defect(defect_row(bead, self.kind, Some(self.limit), &run)));
            }
        }
    }
}

fn defect_row(bead: usize, kind: DefectKind, limit: Option<f64>, run: &Run) -> DefectRow {
    let unmeasured = kind == DefectKind::Unmeasured;
    let point = if unmeasured { None } else { run.worst_at.point_mm };
    let reason = run.reasons.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0))).map(|(r, _)| r.clone());
    DefectRow {
        bead,
        kind,
        start_s: run.start.time_s,
        end_s: run.end.time_s,
        start_frame: run.start.frame,
        end_frame: run.end.frame,
        start_mm: run.start.s_mm,
        end_mm: run.end.s_mm,
        length_mm: run.start.s_mm.zip(run.end.s_mm).map(|(a, b)| b - a),
        frames: run.end.frame - run.start.frame + 1,
        worst: if unmeasured { None } else { run.worst },
        worst_frame: (!unmeasured).then_some(run.worst_at.frame),
        worst_x_mm: point.map(|p| p[0]),
        worst_y_mm: point.map(|p| p[1]),
        worst_z_mm: point.map(|p| p[2]),
        limit,
        reason,
    }
}

/// The state of the bead being judged.
#[derive(Clone, Debug)]
struct BeadState {
    bead: usize,
    /// TCP travel since the bead's first frame, mm, and the last TCP seen.
    travel_mm: f64,
    last_tcp: Option<[f64; 3]>,
    /// Travel at the first valid frame: the origin of distances along the bead.
    origin_mm: Option<f64>,
    started: bool,
    frames: usize,
    frames_at_last_valid: usize,
    valid: usize,
    width: CentredMedian,
    deviation: CentredMedian,
    rate_history: VecDeque<(f64, f64)>,
    narrow: Option<KindTracker>,
    wide: Option<KindTracker>,
    rate: Option<KindTracker>,
    off_path: Option<KindTracker>,
    gap: Option<Run>,
    defects: BTreeMap<DefectKind, usize>,
}

/// Finds the out-of-spec segments of each bead, frame by frame ([`DefectTracker::push`]).
#[derive(Clone, Debug)]
pub struct DefectTracker {
    spec: SpecParams,
    min: MinLength,
    bead: Option<BeadState>,
    saw_distances: bool,
    saw_placement: bool,
}

impl DefectTracker {
    /// A tracker judging by `spec`.
    pub fn new(spec: SpecParams) -> DefectTracker {
        let min = MinLength { mm: spec.min_length_mm, frames: spec.min_frames.unwrap_or(DEFAULT_MIN_FRAMES).max(1) };
        DefectTracker { spec, min, bead: None, saw_distances: false, saw_placement: false }
    }

    /// The spec it judges by.
    pub fn spec(&self) -> &SpecParams {
        &self.spec
    }

    /// The next frame (frames in order); what it ends, starts to count or closes.
    pub fn push(&mut self, sample: &DefectSample) -> Vec<DefectEvent> {
        let mut events = Vec::new();
        if self.bead.as_ref().is_some_and(|b| b.bead != sample.bead) {
            self.end_bead(&mut events);
        }
        if sample.bead == 0 {
            return events;
        }
        // Only what this frame brings counts for this bead (not the ended bead's rows).
        let ended = events.len();
        let spec = self.spec;
        let state = self.bead.get_or_insert_with(|| new_bead(sample.bead, &spec));
        // Distances: the TCP's travel, from the first valid frame (a TCP that is no number is
        // none).
        let tcp_mm = sample.tcp_mm.filter(|t| t.iter().all(|v| v.is_finite()));
        if let Some(tcp) = tcp_mm {
            if let Some(last) = state.last_tcp {
                state.travel_mm +=
                    ((tcp[0] - last[0]).powi(2) + (tcp[1] - last[1]).powi(2) + (tcp[2] - last[2]).powi(2)).sqrt();
            }
            state.last_tcp = Some(tcp);
        }
        if !state.started && !sample.valid {
            return events;
        }
        if !state.started {
            state.started = true;
            state.origin_mm = tcp_mm.map(|_| state.travel_mm);
        }
        let s_mm = match (tcp_mm, state.origin_mm) {
            (Some(_), Some(origin)) => Some(state.travel_mm - origin),
            _ => None,
        };
        self.saw_distances |= s_mm.is_some();
        self.saw_placement |= tcp_mm.is_some();
        let at = At { frame: sample.frame, time_s: sample.time_s, s_mm, point_mm: sample.point_mm };
        let min = self.min;
        let bead = sample.bead;
        state.frames += 1;
        if sample.valid {
            state.valid += 1;
            state.frames_at_last_valid = state.frames;
        }
        if sample.valid || sample.width_mm.is_some() {
            // A reading of its own ends a gap (a frame the filter rejected was measured); the
            // gap counts only now, when it is known not to be the bead's tail.
            if let Some(gap) = state.gap.take() {
                if min.counts(&gap) {
                    *state.defects.entry(DefectKind::Unmeasured).or_default() += 1;
                    events.push(DefectEvent::Alarm {
                        bead,
                        kind: DefectKind::Unmeasured,
                        start_frame: gap.start.frame,
                        frame: at.frame,
                        time_s: at.time_s,
                        worst: None,
                    });
                    events.push(DefectEvent::Defect(defect_row(bead, DefectKind::Unmeasured, None, &gap)));
                }
            }
        } else if spec.min_valid_share.is_some() {
            let gap = state.gap.get_or_insert_with(|| Run::new(at, None));
            gap.end = at;
            *gap.reasons.entry(sample.reason.clone().unwrap_or_default()).or_default() += 1;
        }
        if let Some(w) = sample.width_mm {
            if let Some((at, w)) = state.width.push(at, w) {
                judge_width(state, at, w, min, &mut events);
            }
        }
        if let Some(d) = sample.deviation_mm {
            if let Some((at, d)) = state.deviation.push(at, d) {
                judge_deviation(state, at, d, min, &mut events);
            }
        }
        count_defects(state, &events[ended..]);
        events
    }

    /// The end of the recording: the bead in hand ends.
    pub fn finish(&mut self) -> Vec<DefectEvent> {
        let mut events = Vec::new();
        self.end_bead(&mut events);
        events
    }

    /// The keys of the spec that the frames so far could not check: `max_width_rate` without
    /// travel distances, `max_deviation_mm` without placement.
    pub fn unchecked(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        if self.spec.max_width_rate.is_some() && !self.saw_distances {
            out.push("max_width_rate");
        }
        if self.spec.max_deviation_mm.is_some() && !self.saw_placement {
            out.push("max_deviation_mm");
        }
        out
    }

    fn end_bead(&mut self, events: &mut Vec<DefectEvent>) {
        let Some(mut state) = self.bead.take() else { return };
        let min = self.min;
        let first = events.len();
        for (at, w) in state.width.flush() {
            judge_width(&mut state, at, w, min, events);
        }
        for (at, d) in state.deviation.flush() {
            judge_deviation(&mut state, at, d, min, events);
        }
        let bead = state.bead;
        for tracker in [&mut state.narrow, &mut state.wide, &mut state.rate, &mut state.off_path].into_iter().flatten()
        {
            tracker.close(bead, min, events);
        }
        // A stretch after the last valid frame is the bead's tail, not a gap in it.
        state.gap = None;
        count_defects(&mut state, &events[first..]);
        let frames = state.frames_at_last_valid;
        let valid_share = (frames > 0).then(|| state.valid as f64 / frames as f64);
        let share_ok = match (self.spec.min_valid_share, valid_share) {
            (Some(min_share), Some(share)) => share >= min_share,
            _ => true,
        };
        let judged = valid_share.is_some() || self.spec.is_empty();
        events.push(DefectEvent::Bead(BeadVerdict {
            bead,
            frames,
            valid: state.valid,
            valid_share,
            in_spec: judged && share_ok && state.defects.is_empty(),
            defects: state.defects,
        }));
    }
}

fn new_bead(bead: usize, spec: &SpecParams) -> BeadState {
    let band = spec.width_band_mm();
    BeadState {
        bead,
        travel_mm: 0.0,
        last_tcp: None,
        origin_mm: None,
        started: false,
        frames: 0,
        frames_at_last_valid: 0,
        valid: 0,
        width: CentredMedian::default(),
        deviation: CentredMedian::default(),
        rate_history: VecDeque::new(),
        narrow: band.map(|(low, _)| KindTracker::new(DefectKind::TooNarrow, low)),
        wide: band.map(|(_, high)| KindTracker::new(DefectKind::TooWide, high)),
        rate: spec.max_width_rate.map(|r| KindTracker::new(DefectKind::WidthRate, r)),
        off_path: spec.max_deviation_mm.map(|d| KindTracker::new(DefectKind::OffPath, d)),
        gap: None,
        defects: BTreeMap::new(),
    }
}

/// Counts the bead's defects among `events` (each `Defect` row once).
fn count_defects(state: &mut BeadState, events: &[DefectEvent]) {
    for e in events {
        if let DefectEvent::Defect(row) = e {
            if row.kind != DefectKind::Unmeasured {
                *state.defects.entry(row.kind).or_default() += 1;
            }
        }
    }
}

/// The median width at `at`: against the band, and its rate over the last
/// [`RATE_BASELINE_MM`].
fn judge_width(state: &mut BeadState, at: At, w: f64, min: MinLength, events: &mut Vec<DefectEvent>) {
    let bead = state.bead;
    if let Some(t) = &mut state.narrow {
        let low = t.limit;
        t.reading(bead, at, w, w < low, min, events);
    }
    if let Some(t) = &mut state.wide {
        let high = t.limit;
        t.reading(bead, at, w, w > high, min, events);
    }
    let (Some(t), Some(s)) = (&mut state.rate, at.s_mm) else { return };
    state.rate_history.push_back((s, w));
    while state.rate_history.len() > 2 && s - state.rate_history[1].0 >= RATE_BASELINE_MM {
        state.rate_history.pop_front();
    }
    let (s0, w0) = state.rate_history[0];
    if s - s0 >= RATE_BASELINE_MM {
        let rate = (w - w0) / (s - s0);
        let limit = t.limit;
        t.reading(bead, at, rate, rate.abs() > limit, min, events);
    }
}

/// The median deviation at `at` against `max_deviation_mm`.
fn judge_deviation(state: &mut BeadState, at: At, d: f64, min: MinLength, events: &mut Vec<DefectEvent>) {
    let bead = state.bead;
    if let Some(t) = &mut state.off_path {
        let limit = t.limit;
        t.reading(bead, at, d, d.abs() > limit, min, events);
    }
}

/// The verdict of a whole recording ([`SpecFindings::verdict`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Every bead within the spec, every key checked.
    InSpec,
    /// Some bead out of spec.
    OutOfSpec,
    /// No bead out of spec, but some key could not be checked.
    NotJudged,
}

/// Every segment and verdict of a whole recording's rows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpecFindings {
    /// The out-of-spec segments, by bead and start frame.
    pub defects: Vec<DefectRow>,
    /// Each bead's verdict, in bead order.
    pub beads: Vec<BeadVerdict>,
    /// Keys the rows could not check ([`DefectTracker::unchecked`]).
    pub unchecked: Vec<&'static str>,
}

impl SpecFindings {
    /// The verdict as JSON (`run.json` `summary.spec`, `check --json`): `in_spec`, the defects
    /// by kind, each bead's verdict and the keys left unchecked.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "in_spec": self.in_spec(),
            "defects": self.defects.len(),
            "defects_by_kind": self.by_kind(),
            "beads": self.beads,
            "unchecked": self.unchecked,
        })
    }

    /// How many defects of each kind, by their codes.
    pub fn by_kind(&self) -> BTreeMap<&'static str, usize> {
        let mut by_kind = BTreeMap::new();
        for d in &self.defects {
            *by_kind.entry(d.kind.code()).or_insert(0) += 1;
        }
        by_kind
    }

    /// The verdict of the whole: in spec, out of spec (a bead is out), or not judged (nothing
    /// is out, but a key could not be checked).
    pub fn verdict(&self) -> Verdict {
        if self.in_spec() {
            Verdict::InSpec
        } else if self.defects.is_empty() && self.beads.iter().all(|b| b.in_spec) {
            Verdict::NotJudged
        } else {
            Verdict::OutOfSpec
        }
    }

    /// Whether every bead is within the spec and every key was checked.
    pub fn in_spec(&self) -> bool {
        self.defects.is_empty() && self.beads.iter().all(|b| b.in_spec) && self.unchecked.is_empty()
    }
}

impl SpecFindings {
    /// Keeps the rows and verdicts of `events`.
    pub fn take(&mut self, events: Vec<DefectEvent>) {
        for e in events {
            match e {
                DefectEvent::Defect(row) => self.defects.push(row),
                DefectEvent::Bead(v) => self.beads.push(v),
                DefectEvent::Alarm { .. } => {}
            }
        }
    }

    /// After the last frame: the rows in bead and start order, the keys left unchecked.
    pub fn close(&mut self, tracker: &DefectTracker) {
        self.defects.sort_by_key(|d| (d.bead, d.start_frame, d.kind));
        self.unchecked = tracker.unchecked();
    }
}

/// Runs `tracker` over `samples` to the end: every segment and verdict.
pub fn judge(mut tracker: DefectTracker, samples: impl IntoIterator<Item = DefectSample>) -> SpecFindings {
    let mut findings = SpecFindings::default();
    for s in samples {
        findings.take(tracker.push(&s));
    }
    findings.take(tracker.finish());
    findings.close(&tracker);
    findings
}

/// [`judge`] over a run's `width.csv` and, when there, its `placement.csv` (row by row, the
/// two read side by side: memory does not grow with the recording).
///
/// # Errors
/// [`TableError`] naming the file and the row that cannot be read, or the `placement.csv`
/// row whose frame differs from `width.csv`'s.
pub fn judge_files(
    width_csv: &Path,
    placement_csv: Option<&Path>,
    spec: SpecParams,
) -> Result<SpecFindings, TableError> {
    let mut tracker = DefectTracker::new(spec);
    let mut findings = SpecFindings::default();
    crate::recording::rows::read_side_by_side(width_csv, placement_csv, &mut |row, place| {
        findings.take(tracker.push(&DefectSample::of(row, place)));
    })?;
    findings.take(tracker.finish());
    findings.close(&tracker);
    Ok(findings)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames of one bead 0.5 mm apart along x, widths `w(i)`, deviations `d(i)`.
    fn samples(n: usize, w: impl Fn(usize) -> Option<f64>, d: impl Fn(usize) -> Option<f64>) -> Vec<DefectSample> {
        (0..n)
            .map(|i| {
                let width_mm = w(i);
                DefectSample {
                    frame: i,
                    time_s: i as f64 * 0.05,
                    bead: 1,
                    valid: width_mm.is_some(),
                    reason: width_mm.is_none().then(|| "obscured".to_string()),
                    width_mm,
                    deviation_mm: d(i),
                    tcp_mm: Some([i as f64 * 0.5, 0.0, 0.0]),
                    point_mm: Some([i as f64 * 0.5 - 20.0, d(i).unwrap_or(0.0), 0.0]),
                }
            })
            .collect()
    }

    fn spec() -> SpecParams {
        SpecParams {
            width_nominal_mm: Some(6.5),
            width_tolerance_mm: Some(0.3),
            max_width_rate: Some(0.5),
            max_deviation_mm: Some(0.4),
            min_valid_share: Some(0.8),
            min_length_mm: Some(1.0),
            min_frames: None,
        }
    }

    /// A small deterministic wobble, ±0.02.
    fn wobble(i: usize) -> f64 {
        0.02 * ((i * 7919 % 13) as f64 / 6.0 - 1.0)
    }

    #[test]
    fn a_clean_bead_has_no_defect_and_is_in_spec() {
        let rows = samples(200, |i| Some(6.5 + wobble(i)), |i| Some(0.1 * wobble(i)));
        let f = judge(DefectTracker::new(spec()), rows);
        assert!(f.defects.is_empty(), "{:?}", f.defects);
        assert_eq!(f.beads.len(), 1);
        assert!(f.in_spec());
        assert_eq!(f.beads[0].valid_share, Some(1.0));
    }

    #[test]
    fn a_narrow_stretch_gives_one_row_where_it_lies() {
        // Frames 60..=99 (30 to 49.5 mm) 1 mm narrow; one spurious narrow reading elsewhere.
        let rows =
            samples(200, |i| Some(if (60..100).contains(&i) || i == 150 { 5.5 } else { 6.5 } + wobble(i)), |_| None);
        let spec = SpecParams { max_width_rate: None, max_deviation_mm: None, ..spec() };
        let f = judge(DefectTracker::new(spec), rows);
        assert_eq!(f.defects.len(), 1, "{:?}", f.defects);
        let d = &f.defects[0];
        assert_eq!((d.kind, d.start_frame, d.end_frame), (DefectKind::TooNarrow, 60, 99));
        assert_eq!((d.start_mm, d.end_mm, d.frames), (Some(30.0), Some(49.5), 40));
        assert!((d.worst.unwrap() - 5.48).abs() < 0.03 && d.limit == Some(6.2));
        assert_eq!(d.worst_y_mm, Some(0.0));
        assert!(!f.in_spec());
    }

    #[test]
    fn a_step_in_width_is_a_rate_defect_and_a_wide_bulge_is_too_wide() {
        let rows = samples(200, |i| Some(if (80..120).contains(&i) { 7.5 } else { 6.5 }), |_| None);
        let f = judge(DefectTracker::new(SpecParams { max_deviation_mm: None, ..spec() }), rows);
        let kinds: Vec<DefectKind> = f.defects.iter().map(|d| d.kind).collect();
        assert_eq!(kinds, [DefectKind::TooWide, DefectKind::WidthRate, DefectKind::WidthRate], "{:?}", f.defects);
        assert_eq!((f.defects[0].start_frame, f.defects[0].end_frame), (80, 119));
        // The rate is the step over the 1 mm baseline: 1 mm of width per mm, at any length.
        assert_eq!((f.defects[1].start_frame, f.defects[1].end_frame), (80, 81));
        assert!((f.defects[1].worst.unwrap() - 1.0).abs() < 1e-9);
        assert!((f.defects[2].worst.unwrap() + 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_wandering_centerline_is_off_path_and_a_gap_unmeasured() {
        let rows = samples(
            200,
            |i| (!(120..140).contains(&i)).then_some(6.5),
            |i| (!(120..140).contains(&i)).then(|| if (40..70).contains(&i) { -0.8 } else { 0.0 }),
        );
        let f = judge(DefectTracker::new(spec()), rows);
        let kinds: Vec<(DefectKind, usize, usize)> =
            f.defects.iter().map(|d| (d.kind, d.start_frame, d.end_frame)).collect();
        assert_eq!(kinds, [(DefectKind::OffPath, 40, 69), (DefectKind::Unmeasured, 120, 139)]);
        assert_eq!(f.defects[0].worst, Some(-0.8));
        assert_eq!(f.defects[1].reason.as_deref(), Some("obscured"));
        assert_eq!(f.defects[1].worst, None);
        assert_eq!(f.beads[0].valid, 180);
    }

    #[test]
    fn a_frame_the_filter_rejected_is_measured_not_a_gap_and_a_nan_tcp_is_no_distance() {
        // Frames 50..=59 rejected by the filter (their own readings, not valid): no gap. Frames
        // 100..=109 unread, with frame 104 measured: two gaps of 2 mm and 2.5 mm.
        let mut rows = samples(160, |i| (!(100..110).contains(&i) || i == 104).then_some(6.5), |_| None);
        for r in &mut rows[50..60] {
            r.valid = false;
            r.reason = Some("outlier".into());
        }
        rows[104].valid = false;
        rows[104].reason = Some("outlier".into());
        rows[120].tcp_mm = Some([f64::NAN, 0.0, 0.0]);
        let spec = SpecParams { min_length_mm: Some(1.5), ..spec() };
        let f = judge(DefectTracker::new(spec), rows);
        let gaps: Vec<(usize, usize)> = f.defects.iter().map(|d| (d.start_frame, d.end_frame)).collect();
        assert_eq!(gaps, [(100, 103), (105, 109)], "{:?}", f.defects);
        assert!(f.defects.iter().all(|d| d.kind == DefectKind::Unmeasured && d.length_mm.is_some()));
    }

    #[test]
    fn short_violations_do_not_count_and_the_tail_is_no_gap() {
        // Two narrow readings (the median drops them), a 1-frame gap, an unmeasured tail.
        let rows = samples(
            100,
            |i| if i >= 90 || i == 50 { None } else { Some(if i == 20 || i == 21 { 5.0 } else { 6.5 }) },
            |_| None,
        );
        let f = judge(DefectTracker::new(spec()), rows);
        assert!(f.defects.is_empty(), "{:?}", f.defects);
        assert_eq!(f.beads[0].frames, 90);
        assert!(f.in_spec());
    }

    #[test]
    fn an_alarm_comes_the_moment_a_segment_counts() {
        let rows = samples(100, |i| Some(if i >= 40 { 5.5 } else { 6.5 }), |_| None);
        let mut t = DefectTracker::new(SpecParams { min_length_mm: None, min_frames: Some(4), ..spec() });
        let mut alarm_at = None;
        for s in &rows {
            for e in t.push(s) {
                if let DefectEvent::Alarm { kind: DefectKind::TooNarrow, start_frame, frame, .. } = e {
                    alarm_at = Some((start_frame, frame, s.frame));
                }
            }
        }
        // The median lags by two readings: frame 43 (the 4th narrow one) is judged when frame 45
        // comes.
        assert_eq!(alarm_at, Some((40, 43, 45)));
        let end = t.finish();
        assert!(end
            .iter()
            .any(|e| matches!(e, DefectEvent::Defect(d) if d.kind == DefectKind::TooNarrow && d.end_frame == 99)));
    }

    #[test]
    fn without_distances_frames_count_and_unchecked_keys_are_named() {
        let mut rows = samples(60, |i| Some(if (20..24).contains(&i) { 5.5 } else { 6.5 }), |_| None);
        for r in &mut rows {
            r.tcp_mm = None;
            r.point_mm = None;
        }
        let f = judge(DefectTracker::new(SpecParams { min_frames: Some(4), ..spec() }), rows);
        assert_eq!(f.defects.len(), 1);
        assert_eq!(f.defects[0].start_mm, None);
        assert_eq!(f.unchecked, ["max_width_rate", "max_deviation_mm"]);
        assert!(!f.in_spec());
    }

    #[test]
    fn beads_are_judged_apart() {
        let mut rows = samples(60, |_| Some(6.5), |_| None);
        let mut second = samples(60, |i| Some(if i > 30 { 5.0 } else { 6.5 }), |_| None);
        for r in &mut second {
            r.bead = 2;
            r.frame += 70;
        }
        rows.extend(second.clone());
        let spec = SpecParams { max_width_rate: None, max_deviation_mm: None, ..spec() };
        let f = judge(DefectTracker::new(spec), rows);
        assert_eq!(f.beads.iter().map(|b| b.in_spec).collect::<Vec<_>>(), [true, false]);
        assert_eq!(f.defects.len(), 1);
        assert_eq!((f.defects[0].bead, f.defects[0].start_frame, f.defects[0].end_frame), (2, 101, 129));
        // A bad bead right before a clean one (no arc-off row between): its rows stay its own.
        let mut first: Vec<DefectSample> = second.into_iter().map(|r| DefectSample { bead: 1, ..r }).collect();
        first.extend(samples(60, |_| Some(6.5), |_| None).into_iter().map(|r| DefectSample {
            bead: 2,
            frame: r.frame + 200,
            ..r
        }));
        let f = judge(DefectTracker::new(spec), first);
        assert_eq!(f.beads.iter().map(|b| b.in_spec).collect::<Vec<_>>(), [false, true], "{:?}", f.beads);
        assert_eq!(f.beads[1].defects.len(), 0);
        assert_eq!(f.defects.len(), 1);
        assert_eq!((f.defects[0].bead, f.defects[0].start_frame, f.defects[0].end_frame), (1, 101, 129));
    }
}
