//! A run's output folder: `width.csv`, `beads.csv`, with placement `placement.csv` and
//! `layer.csv`, and the overlays, each CSV written under a temporary name and renamed into
//! place when complete (`docs/csv.md` has their columns).

use std::path::{Path, PathBuf};

use crate::config::Config;
use crate::estimation::wire::WireAngles;
use crate::io::sink::csv::{write_all, AtomicCsvSink};
use crate::io::sink::overlay::OverlayWriter;
use crate::io::sink::RowSink;
use crate::io::source::FrameSource;
use crate::io::SinkError;
use crate::kinematics::placement::{PlacementModel, PlacementRow, Polyline};
use crate::recording::{measure_recording, MeasureOptions, RunError, RunSummary, WidthRow};
use crate::vision::filter::MeasurementFilter;
use crate::vision::Pipeline;

/// What a run writes besides `width.csv` and `beads.csv`, and what it places the frames with.
#[derive(Default)]
pub struct FolderRun<'a> {
    /// Draw every Nth frame into `overlay/` (N ≥ 1).
    pub overlay_every: Option<usize>,
    /// Place the frames (joints given): writes `placement.csv` and `layer.csv`.
    pub placement: Option<&'a PlacementModel>,
    /// The planned path for `deviation_mm`; without it, the TCP path.
    pub planned_path: Option<&'a Polyline>,
    /// Run the placement EKF (`[ekf]`) over the placed centerline.
    pub ekf: bool,
    /// A wire-angle series: heading measurements for the EKF.
    pub wire_angles: Option<&'a WireAngles>,
}

/// The files a run wrote and its summary.
#[derive(Clone, Debug)]
pub struct FolderOutputs {
    /// What the run did.
    pub summary: RunSummary,
    /// `width.csv`.
    pub width_csv: PathBuf,
    /// `beads.csv`.
    pub beads_csv: PathBuf,
    /// `placement.csv`, with placement.
    pub placement_csv: Option<PathBuf>,
    /// `layer.csv`, with placement.
    pub layer_csv: Option<PathBuf>,
}

/// Measures `source` with `config`'s filter and `[layer]` settings and writes every output
/// of the run into `out_dir` (created if missing). `progress` is called with the number of
/// frames done after each batch.
///
/// # Errors
/// [`RunError`] when the folder, the source or an output fails; bad frames are rows.
pub fn measure_into_folder(
    source: &mut dyn FrameSource,
    pipeline: &Pipeline,
    config: &Config,
    out_dir: &Path,
    run: &FolderRun<'_>,
    progress: &mut dyn FnMut(usize),
) -> Result<FolderOutputs, RunError> {
    std::fs::create_dir_all(out_dir)
        .map_err(|source| SinkError::CreateFolder { path: out_dir.to_path_buf(), source })?;
    let overlay = match run.overlay_every {
        Some(n) => Some(OverlayWriter::new(&out_dir.join("overlay"), n)?),
        None => None,
    };
    let placement_csv = run.placement.map(|_| out_dir.join("placement.csv"));
    let mut placement_sink = match &placement_csv {
        Some(path) => Some(AtomicCsvSink::create(path)?),
        None => None,
    };
    let width_csv = out_dir.join("width.csv");
    let mut width_sink = Box::new(AtomicCsvSink::create(&width_csv)?);
    let mut filter = MeasurementFilter::new(config.filter.clone());
    let options = MeasureOptions {
        batch_size: 0,
        overlay: overlay.as_ref(),
        placement: run.placement,
        planned_path: run.planned_path,
        ekf: run.ekf.then_some(&config.ekf),
        wire_angles: run.wire_angles,
        layer: Some(&config.layer),
    };
    let summary = measure_recording(
        source,
        pipeline,
        &mut filter,
        width_sink.as_mut(),
        &options,
        placement_sink.as_mut().map(|s| s as &mut dyn RowSink<PlacementRow>),
        progress,
    )?;
    RowSink::<WidthRow>::finish(width_sink)?;
    if let Some(sink) = placement_sink {
        RowSink::<PlacementRow>::finish(Box::new(sink))?;
    }
    let (beads_csv, layer_csv) = write_summary_files(out_dir, &summary, run.placement.is_some())?;
    Ok(FolderOutputs { summary, width_csv, beads_csv, placement_csv, layer_csv })
}

/// The files a run writes once it has ended: `beads.csv` and, when the frames were placed,
/// `layer.csv`; their paths.
///
/// # Errors
/// [`SinkError`] when a file cannot be written.
pub(crate) fn write_summary_files(
    out_dir: &Path,
    summary: &RunSummary,
    placed: bool,
) -> Result<(PathBuf, Option<PathBuf>), SinkError> {
    let beads_csv = out_dir.join("beads.csv");
    write_all(&beads_csv, &summary.beads)?;
    let layer_csv = placed.then(|| out_dir.join("layer.csv"));
    if let Some(path) = &layer_csv {
        write_all(path, &summary.layer)?;
    }
    Ok((beads_csv, layer_csv))
}
