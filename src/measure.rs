//! A whole recording through the pipeline: frames are decoded and measured in parallel
//! (rayon), a batch at a time, then filtered (step 11) and written in frame order. Memory
//! holds one batch of results and the frames the workers are decoding, however long the
//! recording.

use serde::{Deserialize, Serialize};

use crate::error::{RunError, SinkError};
use crate::filter::{MeasurementFilter, Verdict};
use crate::pipeline::{FrameAnalysis, Pipeline, Reason};
use crate::sink::overlay::OverlayWriter;
use crate::sink::RowSink;
use crate::source::{FrameRef, FrameSource};

/// One row of `width.csv`. Column names and order are a contract (`docs/csv.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WidthRow {
    /// 0-based index in sorted order.
    pub frame: usize,
    /// Frame file name.
    pub file: String,
    /// Capture time, s.
    pub time_s: f64,
    /// 1 if measured and accepted by the filter, else 0.
    pub valid: u8,
    /// `|P1P2|`, px (empty without a measurement).
    pub width_px: Option<f64>,
    /// Width on the substrate, mm.
    pub width_mm: Option<f64>,
    /// Centerline point C, frame px.
    pub center_u: Option<f64>,
    /// Centerline point C, frame px.
    pub center_v: Option<f64>,
    /// Output of the measurement filter, mm (holds its last value over invalid frames).
    pub width_filtered_mm: Option<f64>,
    /// Why the frame is not valid; empty when it is. `new_normal` marks a reading stored
    /// although an outlier, because the change was sustained.
    pub reason: String,
}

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
    /// Count of each reason code (its part before `:`).
    pub reasons: std::collections::BTreeMap<String, usize>,
}

#[derive(Default, Clone, Copy)]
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

/// Options of [`measure_recording`].
#[derive(Default)]
pub struct MeasureOptions<'a> {
    /// Frames decoded and measured together; 0 picks a size from the thread count.
    pub batch_size: usize,
    /// Writes overlays of some frames.
    pub overlay: Option<&'a OverlayWriter>,
}

/// Measures every frame of `source` and writes one row per frame to `sink`, in order.
/// `progress` is called with the number of frames done after each batch.
///
/// # Errors
/// [`RunError`] when the source or the sink fails; bad frames are rows, not errors.
pub fn measure_recording(
    source: &mut dyn FrameSource,
    pipeline: &Pipeline,
    filter: &mut MeasurementFilter,
    sink: &mut dyn RowSink<WidthRow>,
    options: &MeasureOptions<'_>,
    progress: &mut dyn FnMut(usize),
) -> Result<RunSummary, RunError> {
    use rayon::prelude::*;
    let batch = if options.batch_size > 0 { options.batch_size } else { 16 * rayon::current_num_threads() };
    let total = source.len_hint();
    let mut halves = [Welford::default(); 2];
    let mut summary = RunSummary::default();
    loop {
        let frames = source.next_batch(batch)?;
        if frames.is_empty() {
            break;
        }
        let results: Vec<(FrameRef, Result<FrameAnalysis, SinkError>)> = frames
            .into_par_iter()
            .map(|f| {
                let analysis = analyse(&f, pipeline, options.overlay);
                (f, analysis)
            })
            .collect();
        for (frame, analysis) in results {
            let analysis = analysis?;
            let row = filter_row(&frame, &analysis, filter);
            if row.valid == 1 {
                let half = match total {
                    Some(n) if frame.index >= n / 2 => 1,
                    _ => 0,
                };
                if let Some(v) = row.width_filtered_mm {
                    halves[half].push(v);
                }
                summary.valid += 1;
            } else {
                let code = row.reason.split(':').next().unwrap_or_default().to_string();
                *summary.reasons.entry(code).or_default() += 1;
            }
            summary.frames += 1;
            sink.write_row(&row)?;
        }
        sink.flush()?;
        progress(summary.frames);
    }
    summary.halves = [halves[0].stats(), halves[1].stats()];
    Ok(summary)
}

/// Decode, measure and (maybe) draw one frame.
fn analyse(frame: &FrameRef, pipeline: &Pipeline, overlay: Option<&OverlayWriter>) -> Result<FrameAnalysis, SinkError> {
    let image = match frame.decode() {
        Ok(img) => img,
        Err(msg) => return Ok(FrameAnalysis::failed(Reason::DecodeError(msg))),
    };
    let analysis = pipeline.measure(&image);
    if let Some(ov) = overlay.filter(|o| o.wants(frame.index)) {
        ov.write(frame.index, &image, pipeline, &analysis)?;
    }
    Ok(analysis)
}

/// Step 11 on one frame's outcome, and its row.
pub fn filter_row(frame: &FrameRef, analysis: &FrameAnalysis, filter: &mut MeasurementFilter) -> WidthRow {
    let mut row = WidthRow {
        frame: frame.index,
        file: frame.name.clone(),
        time_s: frame.time_s,
        valid: 0,
        width_px: None,
        width_mm: None,
        center_u: None,
        center_v: None,
        width_filtered_mm: None,
        reason: String::new(),
    };
    match &analysis.outcome {
        Ok(m) => {
            row.width_px = Some(m.width_px);
            row.width_mm = Some(m.width_mm);
            row.center_u = Some(m.center.x);
            row.center_v = Some(m.center.y);
            match filter.push(m.width_mm) {
                Verdict::Valid => row.valid = 1,
                Verdict::NewNormal => {
                    row.valid = 1;
                    row.reason = "new_normal".into();
                }
                Verdict::Outlier => row.reason = Reason::Outlier.code(),
            }
        }
        Err(reason) => row.reason = reason.code(),
    }
    row.width_filtered_mm = filter.output();
    row
}
