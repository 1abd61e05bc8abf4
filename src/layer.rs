//! Layers of many beads (sections 6.2, 7.2, Tables 7.2 to 7.5): a recording of a whole layer
//! holds several beads with the arc off between them. Frames are split into beads by the arc's
//! brightness ([`crate::pipeline::FrameAnalysis::raw_level`]): a bead starts at the first
//! frame at or above `arc_on_level` and ends once the arc has stayed below it for
//! `min_off_s`. Arc-off frames are never measured (`reason = arc_off`, `bead = 0` once the
//! bead has ended); each bead starts the measurement filter afresh.
//!
//! `beads.csv` summarises each bead; `steady_mean_mm` leaves out `transient_s` at its start
//! and its end, where the dissertation's tables also leave out the transients.

use serde::{Deserialize, Serialize};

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
}

impl Default for LayerParams {
    fn default() -> Self {
        LayerParams { arc_on_level: 25.0, min_off_s: 0.2, transient_s: 1.0 }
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
}

/// The arc state machine of a recording, in frame order.
#[derive(Clone, Debug)]
pub struct BeadSplitter {
    params: LayerParams,
    count: usize,
    current: usize,
    off_since: Option<f64>,
    beads: Vec<BeadStats>,
}

#[derive(Clone, Debug, Default)]
struct BeadStats {
    start_s: f64,
    end_s: f64,
    frames: usize,
    /// (time, filtered width) of the valid frames.
    widths: Vec<(f64, f64)>,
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
        BeadSplitter { params: params.clone(), count: 0, current: 0, off_since: None, beads: Vec::new() }
    }

    /// The frame at `time_s` with raw brightness `level` (`None`: not decoded).
    pub fn push(&mut self, time_s: f64, level: Option<f64>) -> FrameBead {
        let arc_on = level.is_none_or(|l| l >= self.params.arc_on_level);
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

    /// Records a valid frame's filtered width for the current bead.
    pub fn record(&mut self, time_s: f64, width_filtered_mm: f64) {
        if self.current != 0 {
            if let Some(b) = self.beads.last_mut() {
                b.widths.push((time_s, width_filtered_mm));
            }
        }
    }

    /// The `beads.csv` rows.
    pub fn rows(&self) -> Vec<BeadRow> {
        use crate::evaluate::mean_std;
        self.beads
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let all: Vec<f64> = b.widths.iter().map(|w| w.1).collect();
                let mid = (b.start_s + b.end_s) / 2.0;
                let first: Vec<f64> = b.widths.iter().filter(|w| w.0 < mid).map(|w| w.1).collect();
                let second: Vec<f64> = b.widths.iter().filter(|w| w.0 >= mid).map(|w| w.1).collect();
                let tr = self.params.transient_s;
                let steady: Vec<f64> =
                    b.widths.iter().filter(|w| w.0 >= b.start_s + tr && w.0 <= b.end_s - tr).map(|w| w.1).collect();
                let (mean, std) = mean_std(&all);
                BeadRow {
                    bead: i + 1,
                    start_s: b.start_s,
                    end_s: b.end_s,
                    frames: b.frames,
                    valid_frac: all.len() as f64 / b.frames.max(1) as f64,
                    mean_width_mm: mean,
                    std_width_mm: std,
                    first_half_mm: mean_std(&first).0,
                    second_half_mm: mean_std(&second).0,
                    steady_mean_mm: mean_std(&steady).0,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beads_split_at_long_dark_runs_only() {
        let mut s = BeadSplitter::new(&LayerParams { min_off_s: 0.2, transient_s: 0.5, ..LayerParams::default() });
        let mut beads = Vec::new();
        // 1 s on, 0.05 s dark (a glitch), 1 s on, 0.5 s dark, 1 s on; 100 frames/s.
        let mut t = 0.0;
        for (on, dur) in [(true, 1.0), (false, 0.05), (true, 1.0), (false, 0.5), (true, 1.0)] {
            for _ in 0..(dur * 100.0f64).round() as usize {
                let f = s.push(t, Some(if on { 80.0 } else { 5.0 }));
                if f.arc_on {
                    s.record(t, 6.5);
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
        assert!(s.push(t, None).arc_on, "an undecoded frame is not taken for arc off");
    }
}
