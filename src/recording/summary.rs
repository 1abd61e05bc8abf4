//! What a run did: frames, valid share, the filtered width per half of the recording (as
//! Table 7.1 reports it), the reasons of the frames that are not valid, and the beads.

use crate::layer::beads::{BeadRow, LayerRow, SideDecision};
use crate::recording::WidthRow;
use crate::vision::Reason;

/// Mean and standard deviation of the filtered width over one half of the recording.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HalfStats {
    /// Valid frames in this half.
    pub valid: usize,
    /// Mean of `width_filtered_mm`, mm.
    pub mean_mm: Option<f64>,
    /// Sample standard deviation of `width_filtered_mm`, mm.
    pub std_mm: Option<f64>,
}

/// What a run did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunSummary {
    /// Rows written.
    pub frames: usize,
    /// Rows with `valid = 1`.
    pub valid: usize,
    /// First and second half (by frame index), as Table 7.1 reports.
    pub halves: [HalfStats; 2],
    /// Count of each reason of the frames that are not valid, by [`Reason::kind`].
    pub reasons: std::collections::BTreeMap<String, usize>,
    /// With placement: frames without joints, by the joint reason's kind
    /// (`joints_outside_log`, `joints_gap`, …), the reasons `placement.csv` gives them.
    pub joint_reasons: std::collections::BTreeMap<String, usize>,
    /// Time of the first and of the last frame, s.
    pub time_span_s: Option<(f64, f64)>,
    /// One row per bead (`beads.csv`).
    pub beads: Vec<BeadRow>,
    /// What `[layer] previous_bead_side` decided for each bead.
    pub sides: Vec<SideDecision>,
    /// With placement: the step-over between adjacent beads (`layer.csv`).
    pub layer: Vec<LayerRow>,
}

#[derive(Debug, Default, Clone, Copy, serde::Serialize, serde::Deserialize)]
struct Welford {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Welford {
    fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    fn stats(&self) -> HalfStats {
        HalfStats {
            valid: self.n,
            mean_mm: (self.n > 0).then_some(self.mean),
            std_mm: (self.n > 1).then(|| (self.m2 / (self.n - 1) as f64).sqrt()),
        }
    }
}

/// Adds frame rows up into a [`RunSummary`], in frame order (serialisable: a resumed run
/// carries it on).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct SummaryBuilder {
    frames: usize,
    valid: usize,
    reasons: std::collections::BTreeMap<String, usize>,
    joint_reasons: std::collections::BTreeMap<String, usize>,
    time_span_s: Option<(f64, f64)>,
    halves: [Welford; 2],
    /// Frames in the recording, when the source knows: the halves split there.
    total: Option<usize>,
}

impl SummaryBuilder {
    /// A summary of a recording of `total` frames (`None`: unknown, every frame is in the
    /// first half).
    pub(crate) fn new(total: Option<usize>) -> Self {
        SummaryBuilder { total, ..SummaryBuilder::default() }
    }

    /// Counts one row.
    pub(crate) fn push(&mut self, row: &WidthRow) {
        if row.valid == 1 {
            let half = match self.total {
                Some(n) if row.frame >= n / 2 => 1,
                _ => 0,
            };
            if let Some(v) = row.width_filtered_mm {
                self.halves[half].push(v);
            }
            self.valid += 1;
        } else {
            let kind = row.reason.as_ref().map_or("not_valid", Reason::kind);
            *self.reasons.entry(kind.to_string()).or_default() += 1;
        }
        self.frames += 1;
        let (first, _) = self.time_span_s.unwrap_or((row.time_s, row.time_s));
        self.time_span_s = Some((first, row.time_s));
    }

    /// A placed frame whose joints the log cannot give.
    pub(crate) fn push_joint_reason(&mut self, reason: &crate::kinematics::joints::JointReason) {
        let code = reason.code();
        let kind = code.split(':').next().unwrap_or_default().to_string();
        *self.joint_reasons.entry(kind).or_default() += 1;
    }

    /// Rows counted so far.
    pub(crate) fn frames(&self) -> usize {
        self.frames
    }

    /// The summary of the rows counted, without its beads.
    pub(crate) fn finish(self) -> RunSummary {
        RunSummary {
            frames: self.frames,
            valid: self.valid,
            halves: [self.halves[0].stats(), self.halves[1].stats()],
            reasons: self.reasons,
            joint_reasons: self.joint_reasons,
            time_span_s: self.time_span_s,
            ..RunSummary::default()
        }
    }
}

/// The reasons of frames whose input could not be read (not measurements: the run failed in
/// part).
pub const UNREAD_REASONS: [&str; 2] = ["decode_error", "size_mismatch"];

impl RunSummary {
    /// Frames whose input could not be read (their rows say one of [`UNREAD_REASONS`]).
    pub fn unread_frames(&self) -> usize {
        UNREAD_REASONS.iter().map(|k| self.reasons.get(*k).copied().unwrap_or(0)).sum()
    }

    /// Mean and sample standard deviation of `width_filtered_mm` over all valid frames (the
    /// two halves pooled).
    pub fn filtered_width(&self) -> HalfStats {
        let [a, b] = self.halves;
        let n = a.valid + b.valid;
        let (ma, mb) = (a.mean_mm.unwrap_or(0.0), b.mean_mm.unwrap_or(0.0));
        let mean = (n > 0).then(|| (a.valid as f64 * ma + b.valid as f64 * mb) / n as f64);
        let ss = |h: HalfStats| h.std_mm.map_or(0.0, |s| s * s * (h.valid as f64 - 1.0));
        let std = (n > 1).then(|| {
            let between = a.valid as f64 * b.valid as f64 / n as f64 * (ma - mb).powi(2);
            ((ss(a) + ss(b) + between) / (n - 1) as f64).sqrt()
        });
        HalfStats { valid: n, mean_mm: mean, std_mm: std }
    }

    /// The figures a manifest keeps of the run: frames, valid, the filtered width, the reasons.
    pub fn to_json(&self) -> serde_json::Value {
        let w = self.filtered_width();
        serde_json::json!({
            "frames": self.frames,
            "valid": self.valid,
            "width_filtered_mean_mm": w.mean_mm,
            "width_filtered_std_mm": w.std_mm,
            "reasons": self.reasons,
            "joint_reasons": self.joint_reasons,
            "beads": self.beads.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooled_halves_equal_the_whole() {
        let xs = [6.1, 6.3, 5.9, 6.4, 6.0, 6.2, 6.6];
        let mut h = [Welford::default(); 2];
        for (i, x) in xs.iter().enumerate() {
            h[usize::from(i >= 3)].push(*x);
        }
        let mut all = Welford::default();
        xs.iter().for_each(|x| all.push(*x));
        let s = RunSummary { halves: [h[0].stats(), h[1].stats()], ..RunSummary::default() };
        let (p, w) = (s.filtered_width(), all.stats());
        assert_eq!(p.valid, 7);
        assert!((p.mean_mm.unwrap() - w.mean_mm.unwrap()).abs() < 1e-12);
        assert!((p.std_mm.unwrap() - w.std_mm.unwrap()).abs() < 1e-12);
    }
}
