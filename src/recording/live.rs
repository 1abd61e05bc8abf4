//! A live run (`beadscope watch`): frames measured as a live source hands them out, through
//! the same ordered stage as a recording (beads, W1/W2, the measurement filter, placement),
//! each row written and flushed as soon as it is final: when its frame is done, or for a row
//! the measurement filter may still revise (a bead's first readings, a run of outliers) once
//! its verdict is.
//!
//! Outputs, in one folder: `width.csv` (the columns of a recorded run's, row by row, flushed),
//! `latency.csv` (`frame,file,latency_ms`), with placement `placement.csv` (row by row), and at
//! the end `beads.csv` and, with placement, `layer.csv`, as a recorded run writes them. Each row
//! also goes to a stream (stdout) as a [`LiveRow`]: the width row and its latency.
//!
//! Latency is from the instant the source saw the frame's file complete
//! ([`crate::io::source::FrameRef::ready`]) to its `width.csv` row being written and flushed.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::io::sink::lines::{LineFormat, LineSink};
use crate::io::sink::set::RunInfo;
use crate::io::sink::RowSink;
use crate::io::source::watch::ReadyTimes;
use crate::io::source::FrameSource;
use crate::io::SinkError;
use crate::kinematics::placement::{PlacementModel, PlacementRow};
use crate::recording::defects::{DefectEvent, DefectSample, DefectTracker, SpecFindings};
use crate::recording::folder::{summary_json, write_defects, DEFECTS_CSV};
use crate::recording::{measure_recording, MeasureOptions, RunError, RunSummary, WidthRow};
use crate::vision::filter::MeasurementFilter;
use crate::vision::{Pipeline, Reason};

/// A `width.csv` row with its latency: what a live run prints for each frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiveRow {
    /// 0-based index in the order frames were measured.
    pub frame: usize,
    /// Frame file name.
    pub file: String,
    /// Capture time, s.
    pub time_s: f64,
    /// 1 if measured and accepted by the filter, else 0.
    pub valid: u8,
    /// `|P1P2|`, px.
    pub width_px: Option<f64>,
    /// Width on the substrate, mm.
    pub width_mm: Option<f64>,
    /// Centerline point C, frame px.
    pub center_u: Option<f64>,
    /// Centerline point C, frame px.
    pub center_v: Option<f64>,
    /// Output of the measurement filter, mm.
    pub width_filtered_mm: Option<f64>,
    /// Why the frame is not valid; empty when it is.
    pub reason: Option<Reason>,
    /// Bead number (1-based), 0 with the arc off.
    pub bead: usize,
    /// Standard uncertainty of `width_mm`, mm.
    pub width_u_mm: Option<f64>,
    /// Standard uncertainty of the centre across the bead, px.
    pub center_u_px: Option<f64>,
    /// From the frame's file complete to its row written, ms.
    pub latency_ms: Option<f64>,
    /// With a `[spec]`: the kinds of the segments that began to count at this frame
    /// (`too_narrow`, `unmeasured`, …, `;` between several), empty otherwise.
    #[serde(default)]
    pub alarm: Option<String>,
    /// The signals from the image for a controller: in the JSON lines, not in CSV.
    #[serde(skip)]
    pub signals: LiveSignals,
}

/// What a live row gives a controller besides `width.csv`'s columns, from the image alone:
/// the JSON lines' `width_error_mm` and `correction_mm` (docs/watch.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveSignals {
    /// `width_filtered_mm − [spec] width_nominal_mm`, mm; `None` without a nominal width.
    pub width_error_mm: Option<f64>,
    /// The correction that brings the centre C onto C0 across the configured travel
    /// direction, mm ([`WidthRow::image_correction_mm`]); `None` for a row that is not valid.
    pub correction_mm: Option<f64>,
    /// Standard uncertainty of `correction_mm`, mm: the centre's own across the bead
    /// (`center_u_px` at the row's mm per px).
    pub correction_u_mm: Option<f64>,
}

/// What the live signals are computed against: `[measure]` C0 and travel direction, and
/// `[spec] width_nominal_mm`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignalParams {
    /// C0, frame px.
    pub c0_px: crate::base::grid::PointPx,
    /// The configured travel direction in the image, rad (0 = +u, π/2 = +v).
    pub travel_direction_rad: f64,
    /// Nominal bead width, mm.
    pub width_nominal_mm: Option<f64>,
}

impl SignalParams {
    /// The params of `config`.
    pub fn of(config: &Config) -> SignalParams {
        let [u, v] = config.measure.c0_px;
        SignalParams {
            c0_px: crate::base::grid::PointPx::new(u, v),
            travel_direction_rad: config.measure.travel_direction_deg.to_radians(),
            width_nominal_mm: config.spec.width_nominal_mm,
        }
    }

    /// The signals of `row`.
    pub fn signals(&self, row: &WidthRow) -> LiveSignals {
        LiveSignals {
            width_error_mm: row.width_error_mm(self.width_nominal_mm),
            correction_mm: row.image_correction_mm(self.c0_px, self.travel_direction_rad),
            correction_u_mm: row
                .image_correction_mm(self.c0_px, self.travel_direction_rad)
                .and(row.center_u_px.zip(row.mm_per_px()).map(|(u, scale)| u * scale)),
        }
    }
}

/// The stream a live run prints its rows to: CSV (`width.csv`'s columns and `latency_ms`) or
/// JSON lines (those and the [`LiveSignals`]), each row flushed as it is written.
pub struct LiveStream<W: std::io::Write> {
    sink: LineSink<W>,
    format: LineFormat,
}

impl<W: std::io::Write> LiveStream<W> {
    /// Rows to `writer` in `format`; `name` says where they go in messages.
    pub fn new(writer: W, format: LineFormat, name: &Path) -> Self {
        LiveStream { sink: LineSink::new(writer, format, name), format }
    }
}

/// A JSON line: the row's columns, then its signals.
#[derive(Serialize)]
struct LiveJsonRow<'a> {
    #[serde(flatten)]
    row: &'a LiveRow,
    #[serde(flatten)]
    signals: &'a LiveSignals,
}

impl<W: std::io::Write> RowSink<LiveRow> for LiveStream<W> {
    fn write_row(&mut self, row: &LiveRow) -> Result<(), SinkError> {
        match self.format {
            LineFormat::Csv => self.sink.write_row(row),
            LineFormat::JsonLines => self.sink.write_row(&LiveJsonRow { row, signals: &row.signals }),
        }
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        RowSink::<LiveRow>::flush(&mut self.sink)
    }

    fn finish(mut self: Box<Self>) -> Result<(), SinkError> {
        RowSink::<LiveRow>::flush(&mut self.sink)
    }
}

impl LiveRow {
    /// The width row with its latency (no signals: [`LiveRow::with_signals`] adds them).
    pub fn new(row: &WidthRow, latency_ms: Option<f64>) -> LiveRow {
        LiveRow {
            frame: row.frame,
            file: row.file.clone(),
            time_s: row.time_s,
            valid: row.valid,
            width_px: row.width_px,
            width_mm: row.width_mm,
            center_u: row.center_u,
            center_v: row.center_v,
            width_filtered_mm: row.width_filtered_mm,
            reason: row.reason.clone(),
            bead: row.bead,
            width_u_mm: row.width_u_mm,
            center_u_px: row.center_u_px,
            latency_ms,
            alarm: None,
            signals: LiveSignals::default(),
        }
    }

    /// The row with its signals.
    pub fn with_signals(self, signals: LiveSignals) -> LiveRow {
        LiveRow { signals, ..self }
    }
}

/// One row of `latency.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatencyRow {
    /// 0-based index, as in `width.csv`.
    pub frame: usize,
    /// Frame file name.
    pub file: String,
    /// From the frame's file complete to its row written, ms.
    pub latency_ms: Option<f64>,
}

/// The latencies of a live run.
#[derive(Clone, Debug, PartialEq)]
pub struct LatencySummary {
    /// Frames with a latency.
    pub frames: usize,
    /// Median, ms (none without frames).
    pub median_ms: Option<f64>,
    /// 99th percentile (linear between ranks), ms.
    pub p99_ms: Option<f64>,
    /// Largest, ms.
    pub max_ms: Option<f64>,
}

impl LatencySummary {
    /// The summary of `latencies_ms` (any order).
    pub fn of(latencies_ms: &[f64]) -> LatencySummary {
        let mut sorted: Vec<f64> = latencies_ms.iter().copied().filter(|v| v.is_finite()).collect();
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| (!sorted.is_empty()).then(|| crate::base::stats::quantile(&sorted, p));
        LatencySummary { frames: sorted.len(), median_ms: q(0.5), p99_ms: q(0.99), max_ms: sorted.last().copied() }
    }
}

/// What a live run places its frames with.
#[derive(Default)]
pub struct LiveRun<'a> {
    /// Place the frames (joints given): writes `placement.csv` and `layer.csv`.
    pub placement: Option<&'a PlacementModel>,
    /// At most this many frames measured together when the source has a backlog; 0: eight
    /// per thread.
    pub batch_size: usize,
}

/// The files a live run wrote, its summary and its latencies.
#[derive(Clone, Debug)]
pub struct LiveOutputs {
    /// What the run did.
    pub summary: RunSummary,
    /// Every frame's latency, ms, in row order (none for a frame without a ready instant).
    pub latencies_ms: Vec<Option<f64>>,
    /// `width.csv`.
    pub width_csv: PathBuf,
    /// `latency.csv`.
    pub latency_csv: PathBuf,
    /// `beads.csv`.
    pub beads_csv: PathBuf,
    /// `placement.csv`, with placement.
    pub placement_csv: Option<PathBuf>,
    /// `layer.csv`, with placement.
    pub layer_csv: Option<PathBuf>,
    /// The run judged against the config's `[spec]` (`defects.csv`), when it has one.
    pub spec: Option<SpecFindings>,
}

impl LiveOutputs {
    /// The summary of the latencies.
    pub fn latency(&self) -> LatencySummary {
        let known: Vec<f64> = self.latencies_ms.iter().flatten().copied().collect();
        LatencySummary::of(&known)
    }
}

/// `width.csv`, `latency.csv` and the stream, row by row.
struct LiveWidthSink<'s> {
    width: LineSink<BufWriter<File>>,
    latency: LineSink<BufWriter<File>>,
    stream: &'s mut dyn RowSink<LiveRow>,
    ready: ReadyTimes,
    latencies_ms: Vec<Option<f64>>,
    /// The spec's segments found as the rows come (with a `[spec]`).
    spec: Option<DefectTracker>,
    /// The frame's placement row, written just before its width row (with placement).
    placed: LastPlacement,
    signals: SignalParams,
}

impl RowSink<WidthRow> for LiveWidthSink<'_> {
    fn write_row(&mut self, row: &WidthRow) -> Result<(), SinkError> {
        // 1. The row on disk (LineSink flushes each row); that is when its latency ends.
        self.width.write_row(row)?;
        let written = Instant::now();
        // In whole microseconds: the clock's resolution is finer, the pipeline's jitter is not.
        let latency_ms =
            self.ready.take(row.frame).map(|r| (written.duration_since(r).as_secs_f64() * 1e6).round() / 1e3);
        self.latencies_ms.push(latency_ms);
        // 2. The spec's alarms, the stream (with the signals) and the latency log.
        let mut live = LiveRow::new(row, latency_ms).with_signals(self.signals.signals(row));
        if let Some(tracker) = &mut self.spec {
            let placed = self.placed.borrow();
            let placement = placed.as_ref().filter(|p| p.frame == row.frame);
            live.alarm = alarms(tracker.push(&DefectSample::of(row, placement)));
        }
        self.stream.write_row(&live)?;
        self.latency.write_row(&LatencyRow { frame: row.frame, file: row.file.clone(), latency_ms })
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        RowSink::<WidthRow>::flush(&mut self.width)?;
        RowSink::<LatencyRow>::flush(&mut self.latency)?;
        self.stream.flush()
    }

    fn finish(mut self: Box<Self>) -> Result<(), SinkError> {
        self.flush()
    }
}

/// The last placement row written, shared by the placement sink and the width sink.
type LastPlacement = std::rc::Rc<std::cell::RefCell<Option<PlacementRow>>>;

/// `placement.csv` row by row, each row also kept for the width sink's spec tracker.
struct PlacementTap {
    sink: LineSink<BufWriter<File>>,
    last: LastPlacement,
}

impl RowSink<PlacementRow> for PlacementTap {
    fn write_row(&mut self, row: &PlacementRow) -> Result<(), SinkError> {
        self.sink.write_row(row)?;
        *self.last.borrow_mut() = Some(row.clone());
        Ok(())
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        RowSink::<PlacementRow>::flush(&mut self.sink)
    }

    fn finish(mut self: Box<Self>) -> Result<(), SinkError> {
        RowSink::<PlacementRow>::flush(&mut self.sink)
    }
}

/// The alarms among `events`: each on stderr the moment it comes, their kinds for the row.
fn alarms(events: Vec<DefectEvent>) -> Option<String> {
    let mut kinds = Vec::new();
    for e in events {
        if let DefectEvent::Alarm { bead, kind, start_frame, frame, time_s, worst } = e {
            let worst = worst.map_or(String::new(), |w| format!(", worst {w:.3}"));
            eprintln!(
                "ALARM frame {frame} ({time_s:.3} s): bead {bead} {} since frame {start_frame}{worst}",
                kind.code()
            );
            kinds.push(kind.code());
        }
    }
    (!kinds.is_empty()).then(|| kinds.join(";"))
}

/// Measures `source` as it hands out frames, with `config`'s filter and `[layer]` settings,
/// writing each row into `out_dir` (created if missing) and to `stream` as soon as it is
/// final (its frame done, and the filter's verdict on it final); `ready` gives each frame's
/// completion instant. At the end `beads.csv` (and with
/// placement `layer.csv`) are written as a recorded run writes them.
///
/// # Errors
/// [`RunError`] when the folder, the source or an output fails; bad frames are rows.
pub fn measure_live(
    source: &mut dyn FrameSource,
    ready: &ReadyTimes,
    pipeline: &Pipeline,
    config: &Config,
    out_dir: &Path,
    run: &LiveRun<'_>,
    stream: &mut dyn RowSink<LiveRow>,
) -> Result<LiveOutputs, RunError> {
    let _lock = crate::io::sink::set::begin_in_place(out_dir)?;
    let width_csv = out_dir.join("width.csv");
    let latency_csv = out_dir.join("latency.csv");
    let placed = LastPlacement::default();
    let mut sink = Box::new(LiveWidthSink {
        width: LineSink::create(&width_csv, LineFormat::Csv)?,
        latency: LineSink::create(&latency_csv, LineFormat::Csv)?,
        stream,
        ready: ready.clone(),
        latencies_ms: Vec::new(),
        spec: (!config.spec.is_empty()).then(|| DefectTracker::new(config.spec)),
        placed: placed.clone(),
        signals: SignalParams::of(config),
    });
    let placement_csv = run.placement.map(|_| out_dir.join("placement.csv"));
    let mut placement_sink = match &placement_csv {
        Some(path) => Some(PlacementTap { sink: LineSink::create(path, LineFormat::Csv)?, last: placed }),
        None => None,
    };
    let mut filter = MeasurementFilter::new(config.filter.clone());
    // A source with no backlog hands out one frame at a time; with one, bigger batches keep
    // every thread busy.
    let batch_size = if run.batch_size > 0 { run.batch_size } else { 8 * rayon::current_num_threads() };
    let options = MeasureOptions {
        batch_size,
        placement: run.placement,
        layer: Some(&config.layer),
        calibration: Some(&config.calibration),
        width_nominal_mm: config.spec.width_nominal_mm,
        ..MeasureOptions::default()
    };
    let summary = measure_recording(
        source,
        pipeline,
        &mut filter,
        sink.as_mut(),
        &options,
        placement_sink.as_mut().map(|s| s as &mut dyn RowSink<PlacementRow>),
        &mut |_| {},
    )?;
    let latencies_ms = std::mem::take(&mut sink.latencies_ms);
    // A segment still open at the last frame: its alarm now (its row is in defects.csv).
    if let Some(tracker) = &mut sink.spec {
        alarms(tracker.finish());
    }
    RowSink::<WidthRow>::finish(sink)?;
    if let Some(sink) = placement_sink {
        RowSink::<PlacementRow>::finish(Box::new(sink))?;
    }
    let (beads_csv, layer_csv) =
        crate::recording::folder::write_summary_files(out_dir, &summary, run.placement.is_some())?;
    let mut files = crate::recording::folder::csv_files(&summary, run.placement.is_some());
    files.push(("latency.csv", Some(summary.frames as u64)));
    // The whole rows judged once more, with placement where there is one: as `measure`.
    let spec = write_defects(out_dir, &config.spec, run.placement.is_some())?;
    if let Some(findings) = &spec {
        files.push((DEFECTS_CSV, Some(findings.defects.len() as u64)));
    }
    let options = config.spec.to_options().into_iter().collect();
    let summary_json = summary_json(&summary, spec.as_ref());
    let info = RunInfo { command: "watch".to_string(), summary: summary_json, options, ..RunInfo::default() };
    crate::io::sink::set::commit_in_place(out_dir, &files, info)?;
    Ok(LiveOutputs { summary, latencies_ms, width_csv, latency_csv, beads_csv, placement_csv, layer_csv, spec })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_summary() {
        let s = LatencySummary::of(&[3.0, 1.0, 2.0, f64::NAN]);
        assert_eq!((s.frames, s.median_ms, s.max_ms), (3, Some(2.0), Some(3.0)));
        assert!((s.p99_ms.unwrap() - 2.98).abs() < 1e-12);
        assert_eq!(LatencySummary::of(&[]).median_ms, None);
    }

    #[test]
    fn live_row_has_the_width_columns_then_latency_and_alarm() {
        let mut out = Vec::new();
        let row = WidthRow {
            frame: 0,
            file: "a.png".into(),
            time_s: 0.0,
            valid: 0,
            width_px: None,
            width_mm: None,
            center_u: None,
            center_v: None,
            width_filtered_mm: None,
            reason: Some(Reason::DecodeError("x".into())),
            bead: 0,
            width_u_mm: None,
            center_u_px: None,
        };
        {
            let mut sink = LineSink::new(&mut out, LineFormat::Csv, Path::new("stdout"));
            sink.write_row(&LiveRow::new(&row, Some(1.5))).unwrap();
        }
        let mut width = Vec::new();
        {
            let mut sink = LineSink::new(&mut width, LineFormat::Csv, Path::new("width"));
            sink.write_row(&row).unwrap();
        }
        let (live, width) = (String::from_utf8(out).unwrap(), String::from_utf8(width).unwrap());
        let (live_head, width_head) = (live.lines().next().unwrap(), width.lines().next().unwrap());
        assert_eq!(live_head, format!("{width_head},latency_ms,alarm"));
        assert!(live.ends_with("decode_error: x,0,,,1.5,\n"), "{live}");
    }

    #[test]
    fn json_lines_carry_the_signals_and_csv_does_not() {
        // Travel +v (90°): n = (1, 0), the bead's left is +u. C 4 px right of C0 in u at
        // 0.05 mm/px: 0.2 mm to the left, so the correction is −0.2 mm.
        let row = WidthRow {
            frame: 3,
            file: "f.png".into(),
            time_s: 0.1,
            valid: 1,
            width_px: Some(130.0),
            width_mm: Some(6.5),
            center_u: Some(644.0),
            center_v: Some(300.0),
            width_filtered_mm: Some(6.6),
            reason: None,
            bead: 1,
            width_u_mm: Some(0.01),
            center_u_px: Some(0.1),
        };
        let params = SignalParams {
            c0_px: crate::base::grid::PointPx::new(640.0, 310.0),
            travel_direction_rad: std::f64::consts::FRAC_PI_2,
            width_nominal_mm: Some(6.5),
        };
        let signals = params.signals(&row);
        assert!((signals.correction_mm.unwrap() + 0.2).abs() < 1e-12, "{signals:?}");
        assert!((signals.width_error_mm.unwrap() - 0.1).abs() < 1e-12);
        let invalid = WidthRow { valid: 0, ..row.clone() };
        assert_eq!(params.signals(&invalid).correction_mm, None);
        let live = LiveRow::new(&row, Some(2.0)).with_signals(signals);
        let write = |format| {
            let mut out = Vec::new();
            {
                let mut sink = LiveStream::new(&mut out, format, Path::new("stdout"));
                sink.write_row(&live).unwrap();
            }
            String::from_utf8(out).unwrap()
        };
        let json: serde_json::Value = serde_json::from_str(write(LineFormat::JsonLines).trim()).unwrap();
        assert_eq!(json["latency_ms"], 2.0);
        assert!((json["correction_mm"].as_f64().unwrap() + 0.2).abs() < 1e-12, "{json}");
        assert!(json["width_error_mm"].is_number() && json.as_object().unwrap().len() == 18, "{json}");
        let csv = write(LineFormat::Csv);
        assert!(csv.lines().next().unwrap().ends_with(",center_u_px,latency_ms,alarm"), "{csv}");
    }
}
