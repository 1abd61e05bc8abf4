//! Step 11: the measurement filter (section 5.1.3, Figure 5.7), with a warm-up, step
//! tracking and weighted readings.
//!
//! State: the queue `Q` of the `n₁` latest stored readings (newest first), SFilter `S`, the
//! record of the `n₂` latest verdicts (1 = valid, 0 = outlier), the readings `R` behind the
//! zeros at the head of `S` (the latest outliers in a row, at most `n₂`) and, before `Q` has
//! its first readings, the warm-up candidates `C` (at most `n₁`). A reading is a width `x`,
//! mm, with an optional standard uncertainty `u`, mm. For each reading:
//! 1. **Warm-up.** While `Q` is empty, `x` joins `C` and the output is held (empty). As soon
//!    as `k = warmup` readings of `C` agree (all within `warmup_tolerance_mm` of each other),
//!    they become `Q` and the rest of `C` is dropped: a first wild reading never becomes the
//!    reference, and the output starts from a consistent set.
//! 2. **Outlier test.** `x` is an outlier when `|x − median(Q)| > outlier_tolerance_mm`.
//! 3. A valid `x` is stored and `S` records 1. An outlier records 0 and is dropped, unless
//!    `mean(S) = 0` (the last `n₂` readings were all outliers): the change is sustained (a
//!    wire-feed step, specimens B, C, D of Table 6.3). With `track_steps`, when the `n₂`
//!    readings of `R` agree among themselves (all within `outlier_tolerance_mm` of their
//!    median), those of them within `warmup_tolerance_mm` of `x` replace `Q` as the new
//!    normal, so the output follows a step within the SFilter window (`n₂` readings) instead
//!    of once `Q`'s median has moved; outliers that do not agree stay dropped. Without `track_steps` (the dissertation's rule) the test is
//!    made on `S` before it records `x`, and `x` alone is stored as the new normal, still
//!    recorded as 0, until `Q`'s median has moved to it.
//! 4. **Output.** `mean(Q)`, or a first-order low-pass `y ← y + α(x − y)` of the stored
//!    readings. When every reading of `Q` carries `u`, the mean is inverse-variance weighted,
//!    `ȳ = Σ xᵢ/uᵢ² / Σ 1/uᵢ²`, with standard uncertainty `u(ȳ) = (Σ 1/uᵢ²)^(−½)`; the
//!    low-pass carries `u(y)² ← (1 − α)² u(y)² + α² u²`. Each `u` is floored at
//!    `min_uncertainty_mm` so one reading cannot dominate the queue. Without `u` the mean is
//!    plain and the output has no uncertainty. Both treat the readings as independent.
//!
//! Frames without a measurement do not touch the filter; the output holds its last value.
//!
//! Two verdicts take earlier readings along: the end of the warm-up (the held readings of the
//! agreeing set join `Q`) and, with `track_steps`, a sustained change (the agreeing outliers
//! of `R` become `Q`). [`MeasurementFilter::revised`] tells which (and, after a sustained
//! change, [`MeasurementFilter::sustained`] which of `R` pass the outlier test against the new
//! `Q`), and
//! [`MeasurementFilter::undecided`] how many of the latest readings a later one may still take
//! so, so that a caller who holds their rows back meanwhile can write them as the filter
//! finally judged them.

use std::collections::VecDeque;

use crate::base::check::{self, Invalid};
use serde::{Deserialize, Serialize};

/// How the filter forms its output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterOutput {
    /// Mean of the queue (inverse-variance weighted when every reading carries `u`).
    Mean,
    /// First-order low-pass of the stored readings.
    LowPass,
}

/// The `[filter]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterParams {
    /// `n₁`: readings kept in the queue.
    pub queue_size: usize,
    /// `n₂`: verdicts kept in SFilter; also the readings a sustained change needs.
    pub sfilter_size: usize,
    /// Largest accepted distance from the queue median, mm.
    pub outlier_tolerance_mm: f64,
    /// `k`: readings that must agree before the output starts (at most `queue_size`).
    pub warmup: usize,
    /// Largest distance between any two of the `warmup` readings that start the queue, mm.
    pub warmup_tolerance_mm: f64,
    /// After a sustained change, the agreeing outliers replace the queue at once.
    pub track_steps: bool,
    /// `mean` or `low_pass`.
    pub output: FilterOutput,
    /// Low-pass gain `α`, 0 to 1.
    pub low_pass_alpha: f64,
    /// Floor of a reading's standard uncertainty in the weighting, mm.
    pub min_uncertainty_mm: f64,
}

impl FilterParams {
    /// Range checks that the types cannot express; keys within the table.
    ///
    /// # Errors
    /// [`Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), Invalid> {
        check::require(self.queue_size > 0, "queue_size", self.queue_size, "must be at least 1")?;
        check::require(self.sfilter_size > 0, "sfilter_size", self.sfilter_size, "must be at least 1")?;
        check::positive("outlier_tolerance_mm", self.outlier_tolerance_mm)?;
        check::require(
            self.warmup >= 1 && self.warmup <= self.queue_size,
            "warmup",
            self.warmup,
            "must be at least 1 and at most queue_size",
        )?;
        check::positive("warmup_tolerance_mm", self.warmup_tolerance_mm)?;
        let a = self.low_pass_alpha;
        check::require(a > 0.0 && a <= 1.0, "low_pass_alpha", a, "must be in (0, 1]")?;
        check::positive("min_uncertainty_mm", self.min_uncertainty_mm)?;
        Ok(())
    }
}

impl Default for FilterParams {
    fn default() -> Self {
        FilterParams {
            queue_size: 10,
            sfilter_size: 5,
            outlier_tolerance_mm: 0.5,
            warmup: 3,
            warmup_tolerance_mm: 0.2,
            track_steps: true,
            output: FilterOutput::Mean,
            low_pass_alpha: 0.3,
            min_uncertainty_mm: 0.01,
        }
    }
}

/// What the filter did with one reading.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Stored as a valid reading.
    Valid,
    /// Stored although an outlier: SFilter showed a sustained change.
    NewNormal,
    /// Rejected.
    Outlier,
    /// Kept as a warm-up candidate: the output is held until `warmup` readings agree.
    Held,
    /// Stored, and with it `warmup` readings agree: the warm-up ends, the queue is the
    /// agreeing set ([`MeasurementFilter::revised`] tells which held readings are in it).
    Started,
}

/// One reading: width and optional standard uncertainty (floored), mm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Reading {
    x_mm: f64,
    u_mm: Option<f64>,
}

/// The running filter of Figure 5.7 (serialisable: a resumed run carries its state on).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MeasurementFilter {
    params: FilterParams,
    /// `Q`, newest first.
    queue: VecDeque<Reading>,
    /// `S`, newest first.
    sfilter: VecDeque<bool>,
    /// `R`: the latest outliers in a row, newest first.
    rejected: VecDeque<Reading>,
    /// `C`: warm-up candidates, newest first.
    candidates: VecDeque<Reading>,
    /// Low-pass state: `y` and `u(y)²` (`None` once a reading without `u` was stored).
    low_pass: Option<(f64, Option<f64>)>,
    /// The ages of the earlier readings the last reading took into the queue.
    #[serde(skip)]
    revised: Vec<usize>,
    /// The ages of the earlier outliers of the sustained change the last reading confirmed.
    #[serde(skip)]
    sustained: Vec<usize>,
}

/// The filter's output: the filtered width and, with weighted readings, its uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilteredWidth {
    /// Filtered width, mm.
    pub width_mm: f64,
    /// Standard uncertainty of `width_mm`, mm; `None` unless every reading it rests on
    /// carried one.
    pub u_mm: Option<f64>,
}

impl MeasurementFilter {
    /// An empty filter.
    pub fn new(params: FilterParams) -> Self {
        MeasurementFilter {
            params,
            queue: VecDeque::new(),
            sfilter: VecDeque::new(),
            rejected: VecDeque::new(),
            candidates: VecDeque::new(),
            low_pass: None,
            revised: Vec::new(),
            sustained: Vec::new(),
        }
    }

    /// Forgets every reading: a new bead starts a new series (and a new warm-up).
    pub fn reset(&mut self) {
        self.queue.clear();
        self.sfilter.clear();
        self.rejected.clear();
        self.candidates.clear();
        self.low_pass = None;
        self.revised.clear();
        self.sustained.clear();
    }

    /// Feeds one reading without an uncertainty, mm; returns the verdict.
    pub fn push(&mut self, x_mm: f64) -> Verdict {
        self.push_weighted(x_mm, None)
    }

    /// Feeds one reading `x_mm` with its standard uncertainty `u_mm` (mm, optional; floored
    /// at `min_uncertainty_mm`, ignored when not finite); returns the verdict. A reading
    /// that is not finite is an outlier and leaves the filter as it was.
    pub fn push_weighted(&mut self, x_mm: f64, u_mm: Option<f64>) -> Verdict {
        self.revised.clear();
        self.sustained.clear();
        if !x_mm.is_finite() {
            return Verdict::Outlier;
        }
        let floor = self.floor();
        let reading = Reading { x_mm, u_mm: u_mm.filter(|u| u.is_finite()).map(|u| u.abs().max(floor)) };
        let n1 = self.params.queue_size.max(1);
        let n2 = self.params.sfilter_size.max(1);
        // 1. Warm-up: hold the output until `k` readings agree.
        if self.queue.is_empty() {
            self.candidates.push_front(reading);
            self.candidates.truncate(n1);
            let k = self.params.warmup.clamp(1, n1);
            return match consistent_set(&self.candidates, k, self.params.warmup_tolerance_mm) {
                Some(ages) => {
                    let set = ages.iter().map(|&i| self.candidates[i]).collect();
                    // Age 0 is this reading; the others were held.
                    self.revised = ages.into_iter().filter(|&i| i > 0).collect();
                    self.candidates.clear();
                    self.replace_queue(set);
                    self.sfilter.push_front(true);
                    self.sfilter.truncate(n2);
                    Verdict::Started
                }
                None => Verdict::Held,
            };
        }
        // 2. Outlier test against the queue's median.
        let valid = self.within_tolerance(x_mm);
        // The dissertation tests SFilter before it records this reading's verdict.
        let all_outliers_before = self.sfilter.len() == n2 && self.sfilter.iter().all(|&v| !v);
        self.sfilter.push_front(valid);
        self.sfilter.truncate(n2);
        if valid {
            self.rejected.clear();
            self.store(reading);
            return Verdict::Valid;
        }
        // 3. An outlier: dropped unless the change is sustained.
        self.rejected.push_front(reading);
        self.rejected.truncate(n2);
        if !self.params.track_steps {
            if !all_outliers_before {
                return Verdict::Outlier;
            }
            self.store(reading);
            return Verdict::NewNormal;
        }
        // With this reading, `mean(S) = 0` and `R` holds the n₂ outliers behind it.
        let sustained = self.sfilter.len() == n2 && self.sfilter.iter().all(|&v| !v) && self.rejected.len() == n2;
        if !sustained || !agree_around_median(&self.rejected, self.params.outlier_tolerance_mm) {
            return Verdict::Outlier;
        }
        // Of a ramp's outliers the latest are the nearest to the new width: only those within
        // `warmup_tolerance_mm` of this reading start the new queue.
        // `R` holds the latest readings in a row, newest first: its index is the age.
        let tolerance = self.params.warmup_tolerance_mm;
        let near = |r: &Reading| (r.x_mm - x_mm).abs() <= tolerance;
        // The queue keeps the newest `n₁` of them, this reading first.
        self.revised = (1..self.rejected.len()).filter(|&i| near(&self.rejected[i])).take(n1 - 1).collect();
        let set: Vec<Reading> = self.rejected.iter().copied().filter(near).collect();
        self.replace_queue(set);
        // The others are judged against the queue they started, as a later reading would be.
        let sustained = (1..self.rejected.len()).filter(|&i| self.within_tolerance(self.rejected[i].x_mm)).collect();
        self.sustained = sustained;
        self.rejected.clear();
        Verdict::NewNormal
    }

    /// The earlier readings the last reading took into the queue with it, by age (1 = the
    /// reading before it, 2 = the one before that, …, counting every finite reading of the
    /// bead), ascending: after [`Verdict::Started`] the held readings of the agreeing set, after
    /// a [`Verdict::NewNormal`] of `track_steps` the agreeing outliers; empty otherwise.
    pub fn revised(&self) -> &[usize] {
        &self.revised
    }

    /// After a [`Verdict::NewNormal`] of `track_steps`, the earlier outliers of the sustained
    /// change that pass the outlier test against the queue it started, by age as
    /// [`revised`](Self::revised) counts it (1 to `sfilter_size − 1`): of a ramp only the
    /// latest start the queue, but its first read the new width as well as a later reading the
    /// queue would store; empty otherwise. (A revised reading is in the queue whether or not it
    /// is here: with `warmup_tolerance_mm` over half `outlier_tolerance_mm` it need not be.)
    pub fn sustained(&self) -> &[usize] {
        &self.sustained
    }

    /// Whether `x_mm` passes the outlier test (step 2) against the queue as it stands, without
    /// feeding it; `None` before the warm-up has ended. A reading the warm-up weighed but left
    /// out of its agreeing set is judged by it once the queue has started.
    pub fn passes(&self, x_mm: f64) -> Option<bool> {
        self.distance_mm(x_mm).map(|d| d <= self.params.outlier_tolerance_mm)
    }

    /// How far `x_mm` lies from the queue's median, mm (step 2 stores a reading within
    /// `outlier_tolerance_mm` of it as valid); `None` before the warm-up has ended.
    pub fn distance_mm(&self, x_mm: f64) -> Option<f64> {
        (!self.queue.is_empty()).then(|| (x_mm - median(self.queue.iter().map(|r| r.x_mm))).abs())
    }

    /// Step 2's test: `x_mm` within `outlier_tolerance_mm` of the queue's median.
    fn within_tolerance(&self, x_mm: f64) -> bool {
        self.distance_mm(x_mm).is_some_and(|d| d <= self.params.outlier_tolerance_mm)
    }

    /// The parameters the filter runs with.
    pub fn params(&self) -> &FilterParams {
        &self.params
    }

    /// How many of the latest readings a later reading may still take into the queue: the
    /// warm-up's held readings, or with `track_steps` the outliers in a row since the last
    /// stored reading (at most `sfilter_size`); 0 when every verdict is final.
    pub fn undecided(&self) -> usize {
        if self.queue.is_empty() {
            self.candidates.len()
        } else if self.params.track_steps {
            self.rejected.len()
        } else {
            0
        }
    }

    /// The filtered value, mm; `None` before the warm-up has ended.
    pub fn output(&self) -> Option<f64> {
        self.filtered().map(|f| f.width_mm)
    }

    /// The filtered value and its standard uncertainty; `None` before the warm-up has ended.
    pub fn filtered(&self) -> Option<FilteredWidth> {
        if self.queue.is_empty() {
            return None;
        }
        match self.params.output {
            FilterOutput::Mean => Some(queue_mean(&self.queue)),
            FilterOutput::LowPass => {
                self.low_pass.map(|(y, var)| FilteredWidth { width_mm: y, u_mm: var.map(|v| v.max(0.0).sqrt()) })
            }
        }
    }

    fn floor(&self) -> f64 {
        let f = self.params.min_uncertainty_mm;
        if f.is_finite() && f > 0.0 {
            f
        } else {
            FilterParams::default().min_uncertainty_mm
        }
    }

    /// Stores one reading in `Q` and the low-pass.
    fn store(&mut self, r: Reading) {
        self.queue.push_front(r);
        self.queue.truncate(self.params.queue_size.max(1));
        let a = self.params.low_pass_alpha.clamp(0.0, 1.0);
        self.low_pass = match self.low_pass {
            Some((y, var)) => {
                let var = match (var, r.u_mm) {
                    (Some(v), Some(u)) => Some((1.0 - a) * (1.0 - a) * v + a * a * u * u),
                    _ => None,
                };
                Some((y + a * (r.x_mm - y), var))
            }
            None => Some((r.x_mm, r.u_mm.map(|u| u * u))),
        };
    }

    /// `Q` ← `set` (newest first); the low-pass restarts from the set's mean.
    fn replace_queue(&mut self, set: Vec<Reading>) {
        self.queue = set.into_iter().collect();
        self.queue.truncate(self.params.queue_size.max(1));
        let m = queue_mean(&self.queue);
        self.low_pass = Some((m.width_mm, m.u_mm.map(|u| u * u)));
    }
}

/// The mean of `readings`: inverse-variance weighted with its uncertainty when every reading
/// carries `u`, else plain without one.
fn queue_mean(readings: &VecDeque<Reading>) -> FilteredWidth {
    let n = readings.len().max(1) as f64;
    let weights: Option<Vec<f64>> = readings.iter().map(|r| r.u_mm.map(|u| 1.0 / (u * u))).collect();
    match weights {
        Some(w) if !w.is_empty() => {
            let sw: f64 = w.iter().sum();
            let sx: f64 = readings.iter().zip(&w).map(|(r, w)| r.x_mm * w).sum();
            FilteredWidth { width_mm: sx / sw, u_mm: Some(sw.sqrt().recip()) }
        }
        _ => FilteredWidth { width_mm: readings.iter().map(|r| r.x_mm).sum::<f64>() / n, u_mm: None },
    }
}

/// The largest set of `candidates` (newest first) that lie within `tolerance_mm` of each other
/// and include the newest, when it has at least `k` readings, as their indices in
/// `candidates` (ascending: newest first); of equal sets the one with the lowest readings.
/// `None` when fewer than `k` agree.
fn consistent_set(candidates: &VecDeque<Reading>, k: usize, tolerance_mm: f64) -> Option<Vec<usize>> {
    let newest = candidates.front()?.x_mm;
    // Readings within `tolerance_mm` of each other that include the newest lie in a window
    // [lo, lo + tolerance] with lo a reading in [newest − tolerance, newest].
    let mut best: Option<(f64, Vec<usize>)> = None;
    for lo in candidates.iter().map(|r| r.x_mm).filter(|&lo| lo <= newest && newest - lo <= tolerance_mm) {
        let set: Vec<usize> = (0..candidates.len())
            .filter(|&i| candidates[i].x_mm >= lo && candidates[i].x_mm - lo <= tolerance_mm)
            .collect();
        let better = match &best {
            None => true,
            Some((b_lo, b)) => set.len() > b.len() || (set.len() == b.len() && lo < *b_lo),
        };
        if better {
            best = Some((lo, set));
        }
    }
    best.filter(|(_, set)| set.len() >= k.max(1)).map(|(_, set)| set)
}

/// Whether every reading lies within `tolerance_mm` of their median.
fn agree_around_median(readings: &VecDeque<Reading>, tolerance_mm: f64) -> bool {
    agree(readings.iter().map(|r| r.x_mm), tolerance_mm)
}

/// Whether `values` (mm) agree as a sustained change's outliers must: each within
/// `tolerance_mm` of their median (true when empty).
pub fn agree(values: impl Iterator<Item = f64> + Clone, tolerance_mm: f64) -> bool {
    let m = median(values.clone());
    values.into_iter().all(|x| (x - m).abs() <= tolerance_mm)
}

fn median(values: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    crate::base::stats::quantile(&v, 0.5)
}

/// A filter with the default parameters after ten readings of `width_mm` (its warm-up over):
/// the tests' starting point here and in the recording's.
#[cfg(test)]
pub(crate) fn settled_at(width_mm: f64) -> MeasurementFilter {
    let mut f = MeasurementFilter::new(FilterParams::default());
    for _ in 0..10 {
        f.push(width_mm);
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `passes` runs the outlier test against the queue without feeding it; before the
    /// warm-up ends there is no queue to judge by.
    #[test]
    fn passes_judges_against_the_queue_without_feeding_it() {
        let mut f = MeasurementFilter::new(FilterParams::default());
        assert_eq!(f.passes(6.5), None);
        for x in [6.5, 6.52, 6.48] {
            f.push(x);
        }
        let before = f.output();
        assert_eq!(f.passes(6.9), Some(true));
        assert_eq!(f.passes(7.1), Some(false));
        assert_eq!(f.output(), before);
    }

    #[test]
    fn single_outliers_are_rejected() {
        let mut f = MeasurementFilter::new(FilterParams::default());
        for _ in 0..10 {
            assert_ne!(f.push(7.0), Verdict::Outlier);
        }
        assert_eq!(f.push(12.0), Verdict::Outlier);
        assert_eq!(f.push(7.1), Verdict::Valid);
        assert!((f.output().unwrap() - 7.01).abs() < 1e-9);
    }

    #[test]
    fn a_sustained_step_becomes_the_new_normal_with_the_dissertations_rule() {
        // Specimen D of Table 6.3: 6.2 mm then 8.8 mm.
        let p = FilterParams { track_steps: false, ..Default::default() };
        let mut f = MeasurementFilter::new(p.clone());
        for _ in 0..20 {
            f.push(6.2);
        }
        let verdicts: Vec<Verdict> = (0..20).map(|_| f.push(8.8)).collect();
        // n₂ outliers first, then stored as new normal until the median moves, then valid.
        assert!(verdicts[..p.sfilter_size].iter().all(|&v| v == Verdict::Outlier));
        assert_eq!(verdicts[p.sfilter_size], Verdict::NewNormal);
        assert_eq!(verdicts[p.sfilter_size + 5], Verdict::NewNormal, "the median moves after 6 of 10");
        assert_eq!(*verdicts.last().unwrap(), Verdict::Valid);
        assert!((f.output().unwrap() - 8.8).abs() < 1e-9);
    }

    #[test]
    fn a_tracked_step_is_followed_within_the_sfilter_window() {
        let p = FilterParams::default();
        let mut f = MeasurementFilter::new(p.clone());
        for _ in 0..20 {
            f.push(6.2);
        }
        let mut outputs = Vec::new();
        let verdicts: Vec<Verdict> = (0..20)
            .map(|_| {
                let v = f.push(8.8);
                outputs.push(f.output().unwrap());
                v
            })
            .collect();
        let n2 = p.sfilter_size;
        // n₂ − 1 outliers; the n₂-th confirms the change and the queue becomes the n₂ readings.
        assert!(verdicts[..n2 - 1].iter().all(|&v| v == Verdict::Outlier), "{verdicts:?}");
        assert_eq!(verdicts[n2 - 1], Verdict::NewNormal);
        assert!(verdicts[n2..].iter().all(|&v| v == Verdict::Valid), "{verdicts:?}");
        assert!(outputs[..n2 - 1].iter().all(|&y| (y - 6.2).abs() < 1e-9), "held at the old normal");
        assert!(outputs[n2 - 1..].iter().all(|&y| (y - 8.8).abs() < 1e-9), "{outputs:?}");
    }

    /// A change's first outlier that lies beyond the outlier tolerance of the queue the change
    /// started stays an outlier, though it agreed with the change's other outliers.
    #[test]
    fn a_changes_outliers_are_judged_against_the_queue_it_started() {
        let mut f = settled_at(6.2);
        let verdicts: Vec<Verdict> = [6.9, 7.2, 7.4, 7.45, 7.5].iter().map(|&x| f.push(x)).collect();
        assert_eq!(verdicts[4], Verdict::NewNormal, "{verdicts:?}");
        assert_eq!(f.revised(), &[1, 2], "7.45 and 7.4 start the queue with 7.5");
        assert_eq!(f.sustained(), &[1, 2, 3], "7.2 lies within 0.5 mm of its median 7.45, 6.9 does not");
    }

    #[test]
    fn a_tracked_step_takes_its_agreeing_outliers_along() {
        let mut f = settled_at(6.2);
        // A ramp's first outlier (8.3) lies further than 0.2 mm from the new width.
        let verdicts: Vec<Verdict> = [8.3, 8.7, 8.8, 8.75, 8.8].iter().map(|&x| f.push(x)).collect();
        assert_eq!(verdicts[4], Verdict::NewNormal, "{verdicts:?}");
        assert_eq!(f.revised(), &[1, 2, 3], "8.75, 8.8 and 8.7 joined, 8.3 did not");
        assert_eq!(f.sustained(), &[1, 2, 3, 4], "8.3 read the new width too");
        assert_eq!(f.undecided(), 0);
        assert!(f.push(8.8) == Verdict::Valid && f.revised().is_empty() && f.sustained().is_empty());
        // Outliers in a row stay undecided until a stored reading ends the run.
        f.push(12.0);
        f.push(3.0);
        assert_eq!(f.undecided(), 2);
        f.push(8.8);
        assert_eq!(f.undecided(), 0);
        // The dissertation's rule takes no earlier reading along.
        let mut d = MeasurementFilter::new(FilterParams { track_steps: false, warmup: 1, ..Default::default() });
        d.push(6.2);
        d.push(9.0);
        assert_eq!(d.undecided(), 0);
    }

    #[test]
    fn scattered_outliers_are_not_a_step() {
        let mut f = MeasurementFilter::new(FilterParams::default());
        for _ in 0..12 {
            f.push(6.5);
        }
        // Five outliers in a row, far from each other: no new level, nothing stored.
        for x in [8.0, 10.0, 4.0, 12.0, 2.0, 9.0] {
            assert_eq!(f.push(x), Verdict::Outlier, "{x}");
        }
        assert!((f.output().unwrap() - 6.5).abs() < 1e-12);
        assert_eq!(f.push(6.52), Verdict::Valid);
    }

    #[test]
    fn a_wild_first_reading_does_not_become_the_reference() {
        let mut f = MeasurementFilter::new(FilterParams::default());
        assert_eq!(f.push(6.88), Verdict::Held);
        assert_eq!(f.output(), None);
        assert_eq!(f.push(6.5), Verdict::Held);
        assert_eq!(f.push(6.52), Verdict::Held);
        assert_eq!(f.output(), None, "two agree, three are needed");
        assert_eq!(f.push(6.48), Verdict::Started);
        assert_eq!(f.revised(), &[1, 2], "6.52 and 6.5 joined it, 6.88 did not");
        assert!((f.output().unwrap() - 6.5).abs() < 1e-12, "{:?}", f.output());
        // 6.88 left with the warm-up: later readings are tested against 6.5.
        for _ in 0..20 {
            f.push(6.5);
        }
        assert!((f.output().unwrap() - 6.5).abs() < 1e-12);
    }

    #[test]
    fn the_warm_up_keeps_waiting_while_readings_scatter_and_restarts_per_bead() {
        let p = FilterParams { queue_size: 4, ..Default::default() };
        let mut f = MeasurementFilter::new(p);
        for x in [5.0, 6.0, 7.0, 8.0, 9.0, 10.0] {
            assert_eq!(f.push(x), Verdict::Held);
        }
        assert_eq!(f.output(), None);
        assert_eq!(f.push(10.1), Verdict::Held);
        assert_eq!(f.push(9.95), Verdict::Started);
        assert_eq!(f.revised(), &[1, 2]);
        assert_eq!(f.undecided(), 0);
        assert!((f.output().unwrap() - (10.0 + 10.1 + 9.95) / 3.0).abs() < 1e-12);
        f.reset();
        assert_eq!(f.output(), None);
        assert_eq!(f.push(6.0), Verdict::Held);
    }

    #[test]
    fn warmup_of_one_starts_at_the_first_reading() {
        let mut f = MeasurementFilter::new(FilterParams { warmup: 1, ..Default::default() });
        assert_eq!(f.push(6.88), Verdict::Started);
        assert!(f.revised().is_empty());
        assert_eq!(f.output(), Some(6.88));
    }

    #[test]
    fn low_pass_output() {
        let mut f = MeasurementFilter::new(FilterParams {
            output: FilterOutput::LowPass,
            low_pass_alpha: 0.5,
            warmup: 1,
            outlier_tolerance_mm: 10.0,
            ..Default::default()
        });
        f.push(4.0);
        f.push(6.0);
        assert!((f.output().unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(f.filtered().unwrap().u_mm, None);
    }

    #[test]
    fn low_pass_uncertainty_follows_the_recursion() {
        let a = 0.3;
        let mut f = MeasurementFilter::new(FilterParams {
            output: FilterOutput::LowPass,
            low_pass_alpha: a,
            warmup: 1,
            ..Default::default()
        });
        f.push_weighted(6.5, Some(0.05));
        f.push_weighted(6.6, Some(0.02));
        let out = f.filtered().unwrap();
        let var = (1.0 - a) * (1.0 - a) * 0.05 * 0.05 + a * a * 0.02 * 0.02;
        assert!((out.u_mm.unwrap() - var.sqrt()).abs() < 1e-12);
        assert!((out.width_mm - (6.5 + a * 0.1)).abs() < 1e-12);
    }

    #[test]
    fn a_reading_below_the_floor_does_not_dominate() {
        let p = FilterParams { warmup: 1, ..Default::default() };
        let mut f = MeasurementFilter::new(p.clone());
        f.push_weighted(6.5, Some(0.05));
        f.push_weighted(6.6, Some(1e-9));
        let w_small = 1.0 / (0.05f64 * 0.05);
        let w_floor = 1.0 / (p.min_uncertainty_mm * p.min_uncertainty_mm);
        let expected = (6.5 * w_small + 6.6 * w_floor) / (w_small + w_floor);
        let out = f.filtered().unwrap();
        assert!((out.width_mm - expected).abs() < 1e-12);
        assert!((out.u_mm.unwrap() - (w_small + w_floor).sqrt().recip()).abs() < 1e-12);
    }

    #[test]
    fn readings_without_u_give_the_plain_mean() {
        let mut f = MeasurementFilter::new(FilterParams { warmup: 1, ..Default::default() });
        f.push_weighted(6.5, Some(0.05));
        f.push_weighted(6.6, None);
        let out = f.filtered().unwrap();
        assert!((out.width_mm - 6.55).abs() < 1e-12);
        assert_eq!(out.u_mm, None);
    }

    #[test]
    fn readings_that_are_not_finite_leave_the_filter_alone() {
        let mut f = MeasurementFilter::new(FilterParams { warmup: 1, ..Default::default() });
        f.push(6.5);
        assert_eq!(f.push(f64::NAN), Verdict::Outlier);
        assert_eq!(f.push(f64::INFINITY), Verdict::Outlier);
        assert_eq!(f.push_weighted(6.6, Some(f64::NAN)), Verdict::Valid);
        assert!((f.output().unwrap() - 6.55).abs() < 1e-12);
        assert_eq!(f.filtered().unwrap().u_mm, None);
    }

    #[test]
    fn validation_names_the_key() {
        let bad = [
            (FilterParams { warmup: 0, ..Default::default() }, "warmup"),
            (FilterParams { warmup: 11, ..Default::default() }, "warmup"),
            (FilterParams { warmup_tolerance_mm: f64::NAN, ..Default::default() }, "warmup_tolerance_mm"),
            (FilterParams { warmup_tolerance_mm: 0.0, ..Default::default() }, "warmup_tolerance_mm"),
            (FilterParams { min_uncertainty_mm: f64::INFINITY, ..Default::default() }, "min_uncertainty_mm"),
            (FilterParams { min_uncertainty_mm: 0.0, ..Default::default() }, "min_uncertainty_mm"),
            (FilterParams { outlier_tolerance_mm: f64::NAN, ..Default::default() }, "outlier_tolerance_mm"),
            (FilterParams { queue_size: 0, ..Default::default() }, "queue_size"),
        ];
        for (p, key) in bad {
            assert_eq!(p.validate().unwrap_err().key, key);
        }
        assert!(FilterParams::default().validate().is_ok());
    }

    mod properties {
        use super::super::*;
        use proptest::prelude::*;

        /// A deliberately plain reference: the filter's rules written out on vectors, every
        /// quantity recomputed from scratch for each reading.
        struct Naive {
            p: FilterParams,
            queue: Vec<(f64, Option<f64>)>,
            verdicts: Vec<bool>,
            outliers: Vec<(f64, Option<f64>)>,
            candidates: Vec<(f64, Option<f64>)>,
            revised: Vec<usize>,
            sustained: Vec<usize>,
        }

        impl Naive {
            fn push(&mut self, x: f64, u: Option<f64>) -> Verdict {
                self.revised.clear();
                self.sustained.clear();
                let u = u.map(|u| u.abs().max(self.p.min_uncertainty_mm));
                let (n1, n2) = (self.p.queue_size, self.p.sfilter_size);
                if self.queue.is_empty() {
                    self.candidates.push((x, u));
                    if self.candidates.len() > n1 {
                        self.candidates.remove(0);
                    }
                    // Largest group containing x with max − min ≤ tolerance (lowest on a
                    // tie), by brute force over every reading as the group's lowest.
                    // Positions in `candidates` (oldest first).
                    let mut best: Vec<usize> = Vec::new();
                    let mut best_lo = f64::MAX;
                    for &(lo, _) in &self.candidates {
                        if lo > x || x - lo > self.p.warmup_tolerance_mm {
                            continue;
                        }
                        let g: Vec<usize> = (0..self.candidates.len())
                            .filter(|&i| {
                                let c = self.candidates[i].0;
                                c >= lo && c - lo <= self.p.warmup_tolerance_mm
                            })
                            .collect();
                        if g.len() > best.len() || (g.len() == best.len() && lo < best_lo) {
                            best = g;
                            best_lo = lo;
                        }
                    }
                    if best.len() >= self.p.warmup {
                        let newest = self.candidates.len() - 1;
                        self.revised = best.iter().rev().map(|&i| newest - i).filter(|&a| a > 0).collect();
                        // The queue newest last, as the reference keeps it.
                        self.queue = best.iter().map(|&i| self.candidates[i]).collect();
                        self.candidates.clear();
                        self.verdicts.push(true);
                        return Verdict::Started;
                    }
                    return Verdict::Held;
                }
                let mut xs: Vec<f64> = self.queue.iter().map(|r| r.0).collect();
                xs.sort_by(f64::total_cmp);
                let med = crate::base::stats::quantile(&xs, 0.5);
                let valid = (x - med).abs() <= self.p.outlier_tolerance_mm;
                let before = &self.verdicts[self.verdicts.len().saturating_sub(n2)..];
                let all_outliers_before = before.len() == n2 && before.iter().all(|v| !v);
                self.verdicts.push(valid);
                if valid || (!self.p.track_steps && all_outliers_before) {
                    self.outliers.clear();
                    self.queue.push((x, u));
                    if self.queue.len() > n1 {
                        self.queue.remove(0);
                    }
                    return if valid { Verdict::Valid } else { Verdict::NewNormal };
                }
                if !self.p.track_steps {
                    return Verdict::Outlier;
                }
                self.outliers.push((x, u));
                if self.outliers.len() > n2 {
                    self.outliers.remove(0);
                }
                let last = &self.verdicts[self.verdicts.len().saturating_sub(n2)..];
                if last.len() == n2 && last.iter().all(|v| !v) && self.outliers.len() == n2 {
                    let mut os: Vec<f64> = self.outliers.iter().map(|r| r.0).collect();
                    os.sort_by(f64::total_cmp);
                    let m = crate::base::stats::quantile(&os, 0.5);
                    if self.outliers.iter().all(|r| (r.0 - m).abs() <= self.p.outlier_tolerance_mm) {
                        let tol = self.p.warmup_tolerance_mm;
                        // Positions (oldest first) of the agreeing outliers, the newest n₁ kept.
                        let mut kept: Vec<usize> =
                            (0..self.outliers.len()).filter(|&j| (self.outliers[j].0 - x).abs() <= tol).collect();
                        kept.drain(..kept.len().saturating_sub(n1));
                        let newest = self.outliers.len() - 1;
                        self.revised = kept.iter().rev().map(|&j| newest - j).filter(|&a| a > 0).collect();
                        self.queue = kept.iter().map(|&j| self.outliers[j]).collect();
                        let mut qs: Vec<f64> = self.queue.iter().map(|r| r.0).collect();
                        qs.sort_by(f64::total_cmp);
                        let qm = crate::base::stats::quantile(&qs, 0.5);
                        self.sustained = (1..=newest)
                            .filter(|&a| (self.outliers[newest - a].0 - qm).abs() <= self.p.outlier_tolerance_mm)
                            .collect();
                        self.outliers.clear();
                        return Verdict::NewNormal;
                    }
                }
                Verdict::Outlier
            }

            fn output(&self) -> Option<(f64, Option<f64>)> {
                if self.queue.is_empty() {
                    return None;
                }
                if self.queue.iter().all(|r| r.1.is_some()) {
                    let mut sw = 0.0;
                    let mut sx = 0.0;
                    for &(x, u) in &self.queue {
                        let w = 1.0 / u.unwrap().powi(2);
                        sw += w;
                        sx += w * x;
                    }
                    Some((sx / sw, Some(1.0 / sw.sqrt())))
                } else {
                    Some((self.queue.iter().map(|r| r.0).sum::<f64>() / self.queue.len() as f64, None))
                }
            }
        }

        fn params() -> impl Strategy<Value = FilterParams> {
            (1usize..12, 1usize..7, 0.05f64..1.0, 0.02f64..0.5, 0.001f64..0.05, any::<bool>()).prop_flat_map(
                |(n1, n2, tol, wtol, floor, track_steps)| {
                    (1usize..=n1).prop_map(move |k| FilterParams {
                        queue_size: n1,
                        sfilter_size: n2,
                        outlier_tolerance_mm: tol,
                        warmup: k,
                        warmup_tolerance_mm: wtol,
                        track_steps,
                        min_uncertainty_mm: floor,
                        ..Default::default()
                    })
                },
            )
        }

        /// Widths around a level that jumps now and then, with outliers and mixed `u`.
        fn readings() -> impl Strategy<Value = Vec<(f64, Option<f64>)>> {
            proptest::collection::vec((0u8..20, -0.3f64..0.3, proptest::option::weighted(0.8, 0.0f64..0.2)), 1..120)
                .prop_map(|v| {
                    let mut level = 6.5;
                    v.into_iter()
                        .map(|(kind, d, u)| {
                            match kind {
                                0 => level += 1.0,
                                1 => level -= 0.8,
                                _ => {}
                            }
                            let x = if kind == 2 { level + 3.0 * d.signum() + d } else { level + d };
                            (x, u)
                        })
                        .collect()
                })
        }

        proptest! {
            #[test]
            fn the_filter_matches_the_naive_reference(p in params(), rs in readings()) {
                let mut f = MeasurementFilter::new(p.clone());
                let mut n = Naive {
                    p,
                    queue: vec![],
                    verdicts: vec![],
                    outliers: vec![],
                    candidates: vec![],
                    revised: vec![],
                    sustained: vec![],
                };
                for (i, &(x, u)) in rs.iter().enumerate() {
                    prop_assert_eq!(f.push_weighted(x, u), n.push(x, u), "reading {}", i);
                    prop_assert_eq!(f.revised(), &n.revised[..], "reading {}", i);
                    prop_assert_eq!(f.sustained(), &n.sustained[..], "reading {}", i);
                    let undecided = match (n.queue.is_empty(), n.p.track_steps) {
                        (true, _) => n.candidates.len(),
                        (false, true) => n.outliers.len(),
                        (false, false) => 0,
                    };
                    prop_assert_eq!(f.undecided(), undecided, "reading {}", i);
                    let (a, b) = (f.filtered(), n.output());
                    prop_assert_eq!(a.is_some(), b.is_some(), "reading {}", i);
                    if let (Some(a), Some((w, uw))) = (a, b) {
                        prop_assert!((a.width_mm - w).abs() < 1e-9, "reading {}: {} vs {}", i, a.width_mm, w);
                        prop_assert_eq!(a.u_mm.is_some(), uw.is_some());
                        if let (Some(x), Some(y)) = (a.u_mm, uw) {
                            prop_assert!((x - y).abs() < 1e-9 * y.max(1e-3));
                        }
                    }
                }
            }

            #[test]
            fn without_u_the_weighted_entry_is_the_plain_one(p in params(), rs in readings()) {
                let mut a = MeasurementFilter::new(p.clone());
                let mut b = MeasurementFilter::new(p);
                for &(x, _) in &rs {
                    prop_assert_eq!(a.push(x), b.push_weighted(x, None));
                    prop_assert_eq!(a.output(), b.output());
                    prop_assert!(b.filtered().is_none_or(|f| f.u_mm.is_none()));
                }
            }

            #[test]
            fn equal_u_gives_the_plain_mean(p in params(), rs in readings(), u in 0.0f64..0.3) {
                let mut a = MeasurementFilter::new(p.clone());
                let mut b = MeasurementFilter::new(p);
                for &(x, _) in &rs {
                    prop_assert_eq!(a.push(x), b.push_weighted(x, Some(u)));
                    match (a.output(), b.output()) {
                        (Some(x), Some(y)) => prop_assert!((x - y).abs() < 1e-9),
                        (x, y) => prop_assert_eq!(x, y),
                    }
                }
            }

            #[test]
            fn the_output_lies_within_the_stored_readings(p in params(), rs in readings()) {
                let mut f = MeasurementFilter::new(p);
                let (lo, hi) = rs.iter().fold((f64::MAX, f64::MIN), |(l, h), r| (l.min(r.0), h.max(r.0)));
                for &(x, u) in &rs {
                    f.push_weighted(x, u);
                    if let Some(y) = f.output() {
                        prop_assert!(y >= lo - 1e-9 && y <= hi + 1e-9);
                    }
                }
            }
        }
    }
}
