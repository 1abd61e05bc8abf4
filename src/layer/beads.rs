//! Layers of many beads (sections 6.2, 7.2, Tables 7.2 to 7.5): a recording of a whole layer
//! holds several beads with the arc off between them. Frames are split into beads by the arc's
//! brightness ([`crate::vision::FrameAnalysis::raw_level`]): a bead starts at the first
//! frame at or above `arc_on_level` and ends once the arc has stayed below it for
//! `min_off_s`. Arc-off frames are never measured (`reason = arc_off`, `bead = 0` once the
//! bead has ended); each bead starts the measurement filter afresh.
//!
//! `beads.csv` summarises each bead; `steady_mean_mm` leaves out `transient_s` at its start
//! and its end, where the dissertation's tables also leave out the transients.

use serde::{Deserialize, Serialize};

use crate::base::check::{self, Invalid};
use crate::vision::previous_bead::{BeadSide, PreviousBeadSide, W2Params};

/// The `[layer]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LayerParams {
    /// The arc is on when the ROI's raw brightness reaches this, 0–255 of the raw full scale.
    pub arc_on_level: f64,
    /// A bead ends when the arc stays off this long, s.
    pub min_off_s: f64,
    /// Start and end left out of `steady_mean_mm`, s.
    pub transient_s: f64,
    /// Where the earlier bead lies: `auto`, `none`, `left` or `right` ([`PreviousBeadSide`]).
    pub previous_bead_side: PreviousBeadSide,
    /// Auto: a side holds an earlier bead when the brightness just beyond the bead's edge
    /// there stays above the substrate by at least this share of the bead's own contrast.
    pub neighbour_contrast: f64,
    /// W2: the current bead's edge on the earlier bead's side is the first falling step,
    /// outwards from C0, of at least this share of the free edge's step.
    pub w2_min_step: f64,
    /// W2: a weak step (falling or rising) of at least this share of the free edge's step,
    /// inside that first falling step and with the earlier bead's plateau beyond it, is the
    /// bead's own edge (an earlier bead about as bright as the current bead's toe).
    pub w2_weak_step: f64,
    /// With joints: the torch deposits only while the TCP moves at least this fast, mm/s.
    pub min_speed_mm_s: f64,
    /// With joints: ... and within this angle of `measure.travel_direction_deg` in the image
    /// (a return move between beads goes the other way), degrees.
    pub max_heading_off_deg: f64,
}

impl LayerParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        let a = self.arc_on_level;
        check::require(a.is_finite() && a >= 0.0, "arc_on_level", a, "must be 0 or positive")?;
        let ok = self.min_off_s >= 0.0 && self.transient_s >= 0.0;
        check::require(ok, "min_off_s", self.min_off_s, "times must be 0 or positive")?;
        for (key, v) in [
            ("neighbour_contrast", self.neighbour_contrast),
            ("w2_min_step", self.w2_min_step),
            ("w2_weak_step", self.w2_weak_step),
        ] {
            check::require(v > 0.0 && v < 1.0, key, v, "must be between 0 and 1")?;
        }
        Ok(())
    }
}

impl LayerParams {
    /// The thresholds of the W2 stage (step 8b) that this table sets.
    pub fn w2(&self) -> W2Params {
        W2Params {
            neighbour_contrast: self.neighbour_contrast,
            w2_min_step: self.w2_min_step,
            w2_weak_step: self.w2_weak_step,
        }
    }
}

impl Default for LayerParams {
    fn default() -> Self {
        LayerParams {
            arc_on_level: crate::vision::pipeline::DEFAULT_ARC_ON_LEVEL,
            min_off_s: 0.2,
            transient_s: 1.0,
            previous_bead_side: PreviousBeadSide::Auto,
            neighbour_contrast: W2Params::default().neighbour_contrast,
            w2_min_step: W2Params::default().w2_min_step,
            w2_weak_step: W2Params::default().w2_weak_step,
            min_speed_mm_s: 1.0,
            max_heading_off_deg: 60.0,
        }
    }
}

/// One row of `beads.csv` (column names are a contract).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BeadRow {
    /// 1-based bead number.
    pub bead: usize,
    /// First frame with the arc on, s.
    pub start_s: f64,
    /// Last frame with the arc on, s.
    pub end_s: f64,
    /// Frames with the arc on.
    pub frames: usize,
    /// Share of them valid.
    pub valid_frac: f64,
    /// Mean filtered width of the valid frames, mm.
    pub mean_width_mm: Option<f64>,
    /// Its sample standard deviation, mm.
    pub std_width_mm: Option<f64>,
    /// Mean over the bead's first half in time, mm.
    pub first_half_mm: Option<f64>,
    /// Mean over its second half, mm.
    pub second_half_mm: Option<f64>,
    /// Mean without `transient_s` at the start and the end, mm.
    pub steady_mean_mm: Option<f64>,
    /// Where the bead's earlier neighbour was taken to lie: `None` (W1, written `none`),
    /// `left` or `right` (W2); for `auto` the side most of its measured frames showed.
    #[serde(with = "side_cell")]
    pub previous_bead_side: Option<BeadSide>,
}

/// `beads.csv`'s `previous_bead_side` cell: [`BeadSide::code_or_none`].
mod side_cell {
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    use crate::vision::previous_bead::BeadSide;

    pub fn serialize<S: Serializer>(side: &Option<BeadSide>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(BeadSide::code_or_none(*side))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<BeadSide>, D::Error> {
        let text = String::deserialize(d)?;
        match text.as_str() {
            "none" => Ok(None),
            "left" => Ok(Some(BeadSide::Left)),
            "right" => Ok(Some(BeadSide::Right)),
            other => Err(D::Error::unknown_variant(other, &["none", "left", "right"])),
        }
    }
}

/// The arc state machine of a recording, in frame order (serialisable: a resumed run carries
/// its state on).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BeadSplitter {
    params: LayerParams,
    count: usize,
    current: usize,
    off_since: Option<f64>,
    beads: Vec<BeadStats>,
    /// Whether the valid frames' widths are kept for [`BeadSplitter::rows`] (else the run
    /// replays them from its rows, [`BeadSplitter::rows_from`]: memory flat in a
    /// recording's length).
    #[serde(default)]
    keep_widths: bool,
}

/// A pass over a run's valid frames in frame order: it calls the visitor with each one's
/// bead (from 1), time (s) and filtered width (mm).
pub type WidthPass<'p, E> = dyn FnMut(&mut dyn FnMut(usize, f64, f64)) -> Result<(), E> + 'p;

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct BeadStats {
    start_s: f64,
    end_s: f64,
    frames: usize,
    /// Valid frames.
    #[serde(default)]
    valid: usize,
    /// (time, filtered width) of the valid frames, kept only by a splitter that cannot be
    /// given them back at the end ([`BeadSplitter::keeping_widths`]).
    widths: Vec<(f64, f64)>,
    /// Frames whose cross profile showed no earlier bead, one on the left, one on the right.
    votes: [usize; 3],
    /// The side in effect for the bead's last frame.
    side: Option<BeadSide>,
}

/// What `auto` decided for one bead, for the run's summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SideDecision {
    /// The side taken (`None`: W1).
    pub side: Option<BeadSide>,
    /// Frames that showed that side (or none).
    pub agreeing: usize,
    /// Frames that voted.
    pub voting: usize,
}

/// What the splitter says of one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameBead {
    /// Bead number, 0 between beads.
    pub bead: usize,
    /// Whether the arc is on (unknown brightness counts as on: the frame is not skipped).
    pub arc_on: bool,
    /// A new bead starts at this frame.
    pub starts: bool,
}

impl BeadSplitter {
    /// A splitter before the first frame.
    pub fn new(params: &LayerParams) -> Self {
        BeadSplitter {
            params: params.clone(),
            count: 0,
            current: 0,
            off_since: None,
            beads: Vec::new(),
            keep_widths: false,
        }
    }

    /// A splitter that keeps every valid frame's width for [`BeadSplitter::rows`] (16 bytes a
    /// frame), for runs whose rows cannot be read back.
    pub fn keeping_widths(params: &LayerParams) -> Self {
        BeadSplitter { keep_widths: true, ..BeadSplitter::new(params) }
    }

    /// The frame at `time_s` with raw brightness `level` (`None`: not decoded) and, with
    /// joints, whether the TCP moves as it does while depositing (`moving`, see
    /// [`LayerParams::min_speed_mm_s`]; `None`: unknown). Both must say on.
    pub fn push(&mut self, time_s: f64, level: Option<f64>, moving: Option<bool>) -> FrameBead {
        let arc_on = level.is_none_or(|l| l >= self.params.arc_on_level) && moving.unwrap_or(true);
        let mut starts = false;
        if arc_on {
            self.off_since = None;
            if self.current == 0 {
                self.count += 1;
                self.current = self.count;
                starts = true;
                self.beads.push(BeadStats { start_s: time_s, end_s: time_s, ..BeadStats::default() });
            }
            if let Some(b) = self.beads.last_mut() {
                b.end_s = time_s;
                b.frames += 1;
            }
        } else if self.current != 0 {
            let since = *self.off_since.get_or_insert(time_s);
            if time_s - since >= self.params.min_off_s {
                self.current = 0;
            }
        }
        FrameBead { bead: self.current, arc_on, starts }
    }

    /// The settings.
    pub fn params(&self) -> &LayerParams {
        &self.params
    }

    /// The earlier bead's side for the current frame, under `[layer] previous_bead_side`:
    /// explicit sides hold for every bead; `auto` keeps frames between beads W1 and, on every
    /// bead (the first of a recording included: a bead recorded on its own can lie beside an
    /// earlier one), takes the side most of the bead's frames so far showed, this frame's
    /// `evidence` included (`Some(None)`: the profile showed no earlier bead; `None`:
    /// the frame was not measured and does not vote).
    pub fn previous_side(&mut self, evidence: Option<Option<BeadSide>>) -> Option<BeadSide> {
        let side = match self.params.previous_bead_side {
            PreviousBeadSide::None => None,
            PreviousBeadSide::Left => Some(BeadSide::Left),
            PreviousBeadSide::Right => Some(BeadSide::Right),
            PreviousBeadSide::Auto => {
                let (current, Some(b)) = (self.current, self.beads.last_mut()) else {
                    return None;
                };
                if current == 0 {
                    return None;
                }
                if let Some(e) = evidence {
                    b.votes[slot(e)] += 1;
                }
                let best = (0..3).max_by_key(|&i| (b.votes[i], evidence.is_some_and(|e| slot(e) == i))).unwrap_or(0);
                let side = [None, Some(BeadSide::Left), Some(BeadSide::Right)][best];
                b.side = side;
                return side;
            }
        };
        if let Some(b) = self.beads.last_mut().filter(|_| self.current != 0) {
            b.side = side;
        }
        side
    }

    /// What `auto` decided for each bead so far (explicit settings: the side, no votes).
    pub fn side_decisions(&self) -> Vec<SideDecision> {
        self.beads
            .iter()
            .map(|b| SideDecision { side: b.side, agreeing: b.votes[slot(b.side)], voting: b.votes.iter().sum() })
            .collect()
    }

    /// Records a valid frame's filtered width for its bead (`bead` as [`BeadSplitter::push`]
    /// gave it, from 1; 0, between beads, and a bead not yet started record nothing). A row
    /// written late (the filter held it back) may record for a bead the splitter has left.
    pub fn record(&mut self, bead: usize, time_s: f64, width_filtered_mm: f64) {
        let Some(b) = bead.checked_sub(1).and_then(|i| self.beads.get_mut(i)) else {
            return;
        };
        b.valid += 1;
        if self.keep_widths {
            b.widths.push((time_s, width_filtered_mm));
        }
    }

    /// The `beads.csv` rows from the widths kept ([`BeadSplitter::keeping_widths`]; a
    /// splitter that kept none gives rows without widths).
    pub fn rows(&self) -> Vec<BeadRow> {
        let mut kept = |visit: &mut dyn FnMut(usize, f64, f64)| -> Result<(), std::convert::Infallible> {
            for (i, b) in self.beads.iter().enumerate() {
                for &(t, w) in &b.widths {
                    visit(i + 1, t, w);
                }
            }
            Ok(())
        };
        match self.rows_from(&mut kept) {
            Ok(rows) => rows,
            Err(never) => match never {},
        }
    }

    /// The `beads.csv` rows from two passes over the run's valid frames (`pass`, e.g. reading
    /// back the `width.csv` written): the means in the first, the spread about them in the
    /// second, in frame order, as [`crate::base::stats::mean_std`] sums them. Nothing is kept
    /// per frame.
    ///
    /// # Errors
    /// Whatever `pass` returns.
    pub fn rows_from<E>(&self, pass: &mut WidthPass<'_, E>) -> Result<Vec<BeadRow>, E> {
        let tr = self.params.transient_s;
        let mut sums = vec![BeadSums::default(); self.beads.len()];
        pass(&mut |bead, t, w| {
            let i = bead.wrapping_sub(1);
            if let (Some(b), Some(s)) = (self.beads.get(i), sums.get_mut(i)) {
                let mid = (b.start_s + b.end_s) / 2.0;
                s.all.add(w);
                if t < mid {
                    s.first.add(w);
                } else {
                    s.second.add(w);
                }
                if t >= b.start_s + tr && t <= b.end_s - tr {
                    s.steady.add(w);
                }
            }
        })?;
        let means: Vec<Option<f64>> = sums.iter().map(|s| s.all.mean()).collect();
        pass(&mut |bead, _, w| {
            let i = bead.wrapping_sub(1);
            if let (Some(s), Some(Some(m))) = (sums.get_mut(i), means.get(i)) {
                s.squares += (w - m).powi(2);
            }
        })?;
        Ok(self
            .beads
            .iter()
            .zip(&sums)
            .enumerate()
            .map(|(i, (b, s))| BeadRow {
                bead: i + 1,
                start_s: b.start_s,
                end_s: b.end_s,
                frames: b.frames,
                valid_frac: b.valid as f64 / b.frames.max(1) as f64,
                mean_width_mm: s.all.mean(),
                std_width_mm: (s.all.n > 1).then(|| (s.squares / (s.all.n - 1) as f64).sqrt()),
                first_half_mm: s.first.mean(),
                second_half_mm: s.second.mean(),
                steady_mean_mm: s.steady.mean(),
                previous_bead_side: b.side,
            })
            .collect())
    }
}

/// A bead's sums over its valid frames: all of them, each half of its time, its steady part.
#[derive(Clone, Default)]
struct BeadSums {
    all: Sum,
    first: Sum,
    second: Sum,
    steady: Sum,
    /// Σ (w − mean)², the second pass's.
    squares: f64,
}

/// A running sum and count, summed in order as `Iterator::sum` does.
#[derive(Clone, Copy, Default)]
struct Sum {
    total: f64,
    n: usize,
}

impl Sum {
    fn add(&mut self, w: f64) {
        self.total += w;
        self.n += 1;
    }

    fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.total / self.n as f64)
    }
}

/// One row of `layer.csv`: the measured step-over between a bead and the one before it,
/// against the overlapping models' optima (section 3.2.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayerRow {
    /// The bead (1-based).
    pub bead: usize,
    /// The bead before it.
    pub previous_bead: usize,
    /// Mean distance of the bead's placed centerline points from the previous bead's
    /// centerline, mm (points beyond either end of it left out).
    pub step_over_mm: Option<f64>,
    /// Their sample standard deviation, mm.
    pub step_over_std_mm: Option<f64>,
    /// Points that counted.
    pub n_frames: usize,
    /// Mean width of the two beads (steady means where there are), mm.
    pub width_mm: Option<f64>,
    /// `step_over_mm / width_mm`.
    pub step_over_ratio: Option<f64>,
    /// Flat overlapping model's optimum `0.667 w` (Xiong), mm.
    pub flat_optimum_mm: Option<f64>,
    /// Tangent overlapping model's optimum `0.738 w` (Ding), mm.
    pub tangent_optimum_mm: Option<f64>,
    /// `step_over_mm − flat_optimum_mm`.
    pub flat_error_mm: Option<f64>,
    /// `step_over_mm − tangent_optimum_mm`.
    pub tangent_error_mm: Option<f64>,
}

/// `layer.csv` from the beads and each bead's placed centerline points (base frame, mm, in
/// frame order; `centerlines[i]` is bead `i + 1`'s).
pub fn step_overs(beads: &[BeadRow], centerlines: &[Vec<nalgebra::Point3<f64>>]) -> Vec<LayerRow> {
    use crate::base::stats::mean_std;
    use crate::layer::bead_geometry::{FLAT_STEP_OVER, TANGENT_STEP_OVER};
    let width = |b: &BeadRow| b.steady_mean_mm.or(b.mean_width_mm);
    // A bead without placed points still gets its row (no step-over, 0 frames).
    let points = |i: usize| centerlines.get(i).map_or(&[][..], Vec::as_slice);
    (1..beads.len())
        .map(|i| {
            let previous =
                crate::kinematics::placement::Polyline { points: points(i - 1).to_vec(), times_s: Vec::new() };
            let distances: Vec<f64> = points(i)
                .iter()
                .filter_map(|p| {
                    let near = previous.nearest(p, None)?;
                    // A foot on either end vertex is beyond the previous bead: not beside it.
                    let last = previous.points.len() - 1;
                    let at_end = (near.point - previous.points[0]).norm() < 1e-9
                        || (near.point - previous.points[last]).norm() < 1e-9;
                    (!at_end).then_some(near.distance_mm)
                })
                .collect();
            let (step, std) = mean_std(&distances);
            let w = match (width(&beads[i - 1]), width(&beads[i])) {
                (Some(a), Some(b)) => Some((a + b) / 2.0),
                (a, b) => a.or(b),
            };
            let flat = w.map(|w| FLAT_STEP_OVER * w);
            let tangent = w.map(|w| TANGENT_STEP_OVER * w);
            let minus = |a: Option<f64>, b: Option<f64>| Some(a? - b?);
            LayerRow {
                bead: beads[i].bead,
                previous_bead: beads[i - 1].bead,
                step_over_mm: step,
                step_over_std_mm: std,
                n_frames: distances.len(),
                width_mm: w,
                step_over_ratio: step.zip(w).map(|(s, w)| s / w),
                flat_optimum_mm: flat,
                tangent_optimum_mm: tangent,
                flat_error_mm: minus(step, flat),
                tangent_error_mm: minus(step, tangent),
            }
        })
        .collect()
}

/// The vote slot of a side: none, left, right.
fn slot(side: Option<BeadSide>) -> usize {
    match side {
        None => 0,
        Some(BeadSide::Left) => 1,
        Some(BeadSide::Right) => 2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_late_width_counts_for_its_own_bead() {
        let mut s = BeadSplitter::keeping_widths(&LayerParams::default());
        let lit = Some(80.0);
        let b1 = s.push(0.0, lit, None).bead;
        for k in 1..50 {
            s.push(k as f64 * 0.01, Some(5.0), None);
        }
        let b2 = s.push(1.0, lit, None).bead;
        assert_eq!((b1, b2), (1, 2));
        // Bead 1's row written once the splitter is on bead 2; bead 0 and unknown beads record nothing.
        s.record(b1, 0.0, 6.5);
        s.record(0, 0.5, 6.5);
        s.record(7, 1.0, 6.5);
        let valid: Vec<f64> = s.rows().iter().map(|b| b.valid_frac * b.frames as f64).collect();
        assert_eq!(valid, vec![1.0, 0.0]);
    }

    #[test]
    fn step_over_of_two_parallel_centerlines() {
        use nalgebra::Point3;
        let bead = |n: usize, w: f64| BeadRow {
            bead: n,
            start_s: 0.0,
            end_s: 1.0,
            frames: 10,
            valid_frac: 1.0,
            mean_width_mm: Some(w),
            std_width_mm: None,
            first_half_mm: None,
            second_half_mm: None,
            steady_mean_mm: None,
            previous_bead_side: None,
        };
        // Bead 2 runs 4.5 mm beside bead 1 and 10 mm past its end (those points do not count).
        let one: Vec<Point3<f64>> = (0..=40).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        let two: Vec<Point3<f64>> = (0..=50).map(|i| Point3::new(i as f64 + 0.5, 4.5, 0.0)).collect();
        let rows = step_overs(&[bead(1, 6.6), bead(2, 6.8)], &[one, two]);
        assert_eq!(rows.len(), 1);
        let r = &rows[0];
        assert!((r.step_over_mm.unwrap() - 4.5).abs() < 1e-12 && r.step_over_std_mm.unwrap() < 1e-12);
        assert_eq!(r.n_frames, 40, "points beyond the previous bead's end are left out");
        assert!((r.width_mm.unwrap() - 6.7).abs() < 1e-12);
        assert!((r.flat_optimum_mm.unwrap() - 0.667 * 6.7).abs() < 1e-12);
        assert!((r.tangent_error_mm.unwrap() - (4.5 - 0.738 * 6.7)).abs() < 1e-12);
        assert!((r.step_over_ratio.unwrap() - 4.5 / 6.7).abs() < 1e-12);
        // A third bead that was never placed keeps its row, empty.
        let rows = step_overs(&[bead(1, 6.6), bead(2, 6.8), bead(3, 6.7)], &[vec![], vec![Point3::origin()]]);
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[1].bead, rows[1].n_frames, rows[1].step_over_mm), (3, 0, None));
        assert_eq!((rows[0].n_frames, rows[0].step_over_mm), (0, None), "a previous bead of no points");
    }

    #[test]
    fn the_side_cell_is_none_left_or_right() {
        let row = |side| BeadRow {
            bead: 1,
            start_s: 0.0,
            end_s: 1.0,
            frames: 10,
            valid_frac: 1.0,
            mean_width_mm: None,
            std_width_mm: None,
            first_half_mm: None,
            second_half_mm: None,
            steady_mean_mm: None,
            previous_bead_side: side,
        };
        let rows = [row(None), row(Some(BeadSide::Left)), row(Some(BeadSide::Right))];
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            w.serialize(r).unwrap();
        }
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        let cells: Vec<&str> = text.lines().skip(1).map(|l| l.rsplit(',').next().unwrap()).collect();
        assert_eq!(cells, ["none", "left", "right"]);
        let back: Vec<BeadRow> = csv::Reader::from_reader(text.as_bytes()).deserialize().map(|r| r.unwrap()).collect();
        assert_eq!(back, rows);
        let bad = text.replace("right", "up");
        assert!(csv::Reader::from_reader(bad.as_bytes()).deserialize::<BeadRow>().any(|r| r.is_err()));
    }

    #[test]
    fn auto_decides_the_side_of_every_bead_the_first_included() {
        let mut s = BeadSplitter::new(&LayerParams::default());
        let mut sides = Vec::new();
        // Bead 1 beside an earlier bead on the right (one frame voting otherwise, one not
        // measured), then a gap, then bead 2 with no earlier bead.
        let votes = [Some(Some(BeadSide::Right)), Some(None), None, Some(Some(BeadSide::Right))];
        for (k, vote) in votes.iter().enumerate() {
            s.push(k as f64 * 0.01, Some(80.0), None);
            sides.push(s.previous_side(*vote));
        }
        assert_eq!(sides[0], Some(BeadSide::Right), "the first bead's first frame decides");
        assert_eq!(sides[3], Some(BeadSide::Right));
        for k in 0..30 {
            s.push(0.1 + k as f64 * 0.01, Some(5.0), None);
        }
        s.push(0.5, Some(80.0), None);
        assert_eq!(s.previous_side(Some(None)), None);
        let d = s.side_decisions();
        assert_eq!(d[0], SideDecision { side: Some(BeadSide::Right), agreeing: 2, voting: 3 });
        assert_eq!(d[1], SideDecision { side: None, agreeing: 1, voting: 1 });
        assert_eq!(s.rows()[0].previous_bead_side, Some(BeadSide::Right));
    }

    #[test]
    fn beads_split_at_long_dark_runs_only() {
        let mut s =
            BeadSplitter::keeping_widths(&LayerParams { min_off_s: 0.2, transient_s: 0.5, ..LayerParams::default() });
        let mut beads = Vec::new();
        // 1 s on, 0.05 s dark (a glitch), 1 s on, 0.5 s dark, 1 s on; 100 frames/s.
        let mut t = 0.0;
        for (on, dur) in [(true, 1.0), (false, 0.05), (true, 1.0), (false, 0.5), (true, 1.0)] {
            for _ in 0..(dur * 100.0f64).round() as usize {
                let f = s.push(t, Some(if on { 80.0 } else { 5.0 }), None);
                if f.arc_on {
                    s.record(f.bead, t, 6.5);
                }
                beads.push(f.bead);
                t += 0.01;
            }
        }
        let rows = s.rows();
        assert_eq!(rows.len(), 2, "{rows:?}");
        assert_eq!(rows[0].frames, 200);
        // The glitch stays in bead 1; the long dark run keeps bead 1 for 0.2 s, then 0.
        assert!(beads[..224].iter().all(|&b| b == 1));
        assert!(beads[226..255].iter().all(|&b| b == 0) && beads[255..].iter().all(|&b| b == 2));
        assert!((rows[0].steady_mean_mm.unwrap() - 6.5).abs() < 1e-12);
        assert!((rows[1].valid_frac - 1.0).abs() < 1e-12);
        assert!(s.push(t, None, None).arc_on, "an undecoded frame is not taken for arc off");
    }

    /// The rows from two passes over the frames (nothing kept) are bit for bit the rows from
    /// the widths kept, on beads of uneven widths, gaps and several beads.
    #[test]
    fn rows_from_a_pass_equal_the_rows_from_kept_widths() {
        let params = LayerParams { min_off_s: 0.1, transient_s: 0.3, ..LayerParams::default() };
        let (mut kept, mut streamed) = (BeadSplitter::keeping_widths(&params), BeadSplitter::new(&params));
        let mut frames: Vec<(usize, f64, f64)> = Vec::new();
        let mut state = 7u64;
        for k in 0..900 {
            let t = k as f64 / 97.0;
            let on = (k / 200) % 2 == 0 || k % 200 < 50;
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let w = 5.0 + 3.0 * ((state >> 11) as f64 / (1u64 << 53) as f64);
            for (keeps, s) in [(true, &mut kept), (false, &mut streamed)] {
                let f = s.push(t, Some(if on { 80.0 } else { 5.0 }), None);
                if f.arc_on && k % 7 != 3 {
                    s.record(f.bead, t, w);
                    if !keeps {
                        frames.push((f.bead, t, w));
                    }
                }
            }
        }
        let mut pass = |visit: &mut dyn FnMut(usize, f64, f64)| -> Result<(), ()> {
            frames.iter().for_each(|&(b, t, w)| visit(b, t, w));
            Ok(())
        };
        let from_pass = streamed.rows_from(&mut pass).unwrap();
        let from_kept = kept.rows();
        assert!(from_kept.len() >= 2, "{from_kept:?}");
        assert_eq!(format!("{from_pass:?}"), format!("{from_kept:?}"));
        // Without widths kept or a pass, the rows have no widths.
        assert!(streamed.rows().iter().all(|r| r.mean_width_mm.is_none()));
    }
}
