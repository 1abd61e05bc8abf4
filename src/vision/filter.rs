//! Step 11: the measurement filter (section 5.1.3, Figure 5.7).
//!
//! State: the queue `Q` of the `n₁` latest stored readings (newest first) and SFilter `S`,
//! the record of the `n₂` latest verdicts (1 = valid, 0 = outlier). For each reading `x`:
//! 1. while `Q` holds fewer than `warmup` readings, `x` is stored;
//! 2. otherwise `x` is an outlier when `|x − median(Q)| > outlier_tolerance_mm`;
//! 3. a valid `x` is stored and `S` records 1; an outlier records 0 and is dropped, unless
//!    `mean(S) = 0` (the last `n₂` readings were all outliers): then the change is sustained
//!    (a wire-feed step, specimens B, C, D of Table 6.3) and `x` is stored as the new normal,
//!    still recorded as 0, until `Q`'s median has moved to it;
//! 4. the output is `mean(Q)`, or a first-order low-pass `y ← y + α(x − y)` of the stored readings.
//!
//! Frames without a measurement do not touch the filter; the output holds its last value.

use std::collections::VecDeque;

use crate::base::check::{self, Invalid};
use serde::{Deserialize, Serialize};

/// How the filter forms its output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterOutput {
    /// Mean of the queue.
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
    /// `n₂`: verdicts kept in SFilter.
    pub sfilter_size: usize,
    /// Largest accepted distance from the queue median, mm.
    pub outlier_tolerance_mm: f64,
    /// Readings stored unconditionally at the start.
    pub warmup: usize,
    /// `mean` or `low_pass`.
    pub output: FilterOutput,
    /// Low-pass gain `α`, 0 to 1.
    pub low_pass_alpha: f64,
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
        let a = self.low_pass_alpha;
        check::require(a > 0.0 && a <= 1.0, "low_pass_alpha", a, "must be in (0, 1]")?;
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
            output: FilterOutput::Mean,
            low_pass_alpha: 0.3,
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
}

/// The running filter of Figure 5.7.
#[derive(Clone, Debug)]
pub struct MeasurementFilter {
    params: FilterParams,
    queue: VecDeque<f64>,
    sfilter: VecDeque<bool>,
    low_pass: Option<f64>,
}

impl MeasurementFilter {
    /// An empty filter.
    pub fn new(params: FilterParams) -> Self {
        MeasurementFilter { params, queue: VecDeque::new(), sfilter: VecDeque::new(), low_pass: None }
    }

    /// Forgets every reading: a new bead starts a new series.
    pub fn reset(&mut self) {
        self.queue.clear();
        self.sfilter.clear();
        self.low_pass = None;
    }

    /// Feeds one reading, mm; returns the verdict.
    pub fn push(&mut self, x_mm: f64) -> Verdict {
        let n1 = self.params.queue_size.max(1);
        let n2 = self.params.sfilter_size.max(1);
        let warming_up = self.queue.len() < self.params.warmup.min(n1);
        let verdict = if warming_up || (x_mm - median(&self.queue)).abs() <= self.params.outlier_tolerance_mm {
            Verdict::Valid
        } else if self.sfilter.len() == n2 && self.sfilter.iter().all(|&v| !v) {
            Verdict::NewNormal
        } else {
            Verdict::Outlier
        };
        self.sfilter.push_front(verdict == Verdict::Valid);
        self.sfilter.truncate(n2);
        if verdict != Verdict::Outlier {
            self.queue.push_front(x_mm);
            self.queue.truncate(n1);
            let a = self.params.low_pass_alpha.clamp(0.0, 1.0);
            self.low_pass = Some(match self.low_pass {
                Some(y) => y + a * (x_mm - y),
                None => x_mm,
            });
        }
        verdict
    }

    /// The filtered value, mm; `None` before the first stored reading.
    pub fn output(&self) -> Option<f64> {
        if self.queue.is_empty() {
            return None;
        }
        match self.params.output {
            FilterOutput::Mean => Some(self.queue.iter().sum::<f64>() / self.queue.len() as f64),
            FilterOutput::LowPass => self.low_pass,
        }
    }
}

fn median(values: &VecDeque<f64>) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    crate::base::stats::quantile(&v, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_outliers_are_rejected() {
        let mut f = MeasurementFilter::new(FilterParams::default());
        for _ in 0..10 {
            assert_eq!(f.push(7.0), Verdict::Valid);
        }
        assert_eq!(f.push(12.0), Verdict::Outlier);
        assert_eq!(f.push(7.1), Verdict::Valid);
        assert!((f.output().unwrap() - 7.01).abs() < 1e-9);
    }

    #[test]
    fn a_sustained_step_becomes_the_new_normal() {
        // Specimen D of Table 6.3: 6.2 mm then 8.8 mm.
        let p = FilterParams::default();
        let mut f = MeasurementFilter::new(p.clone());
        for _ in 0..20 {
            f.push(6.2);
        }
        let verdicts: Vec<Verdict> = (0..20).map(|_| f.push(8.8)).collect();
        // n₂ outliers first, then stored as new normal until the median moves, then valid.
        assert!(verdicts[..p.sfilter_size].iter().all(|&v| v == Verdict::Outlier));
        assert_eq!(verdicts[p.sfilter_size], Verdict::NewNormal);
        assert_eq!(*verdicts.last().unwrap(), Verdict::Valid);
        assert!((f.output().unwrap() - 8.8).abs() < 1e-9);
    }

    #[test]
    fn low_pass_output() {
        let mut f = MeasurementFilter::new(FilterParams {
            output: FilterOutput::LowPass,
            low_pass_alpha: 0.5,
            outlier_tolerance_mm: 10.0,
            ..Default::default()
        });
        f.push(4.0);
        f.push(6.0);
        assert!((f.output().unwrap() - 5.0).abs() < 1e-12);
    }
}
