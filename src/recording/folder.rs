//! A run's output folder: `width.csv`, `beads.csv`, with placement `placement.csv` and
//! `layer.csv`, and the overlays, written as one set with its manifest `run.json`
//! (`docs/csv.md` has their columns, `docs/reliability.md` the set).

use std::path::{Path, PathBuf};

use crate::config::spec::SpecParams;
use crate::config::Config;
use crate::estimation::wire::WireAngles;
use crate::io::sink::csv::{write_all, AtomicCsvSink};
use crate::io::sink::overlay::OverlayWriter;
use crate::io::sink::set::{RunInfo, Staging};
use crate::io::sink::RowSink;
use crate::io::source::FrameSource;
use crate::io::SinkError;
use crate::kinematics::placement::{PlacementModel, PlacementRow, Polyline};
use crate::recording::defects::{judge_files, SpecFindings};
use crate::recording::rows::read_side_by_side;
use crate::recording::{
    measure_resumable, Ended, MeasureOptions, RunControl, RunError, RunState, RunSummary, StagedBytes, WidthRow,
};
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
    /// Go on with the interrupted run kept in the folder instead of starting anew (it must
    /// have the same inputs, config and options).
    pub resume: bool,
    /// Set from outside (Ctrl-C) to stop the run after the batch in hand, kept to be resumed.
    pub stop: Option<&'a std::sync::atomic::AtomicBool>,
}

/// The saved state of a run being written: what `--resume` goes on from. Written beside the
/// staged files after each batch and when the run is stopped.
#[derive(serde::Serialize, serde::Deserialize)]
struct Checkpoint {
    /// The inputs, config and options of the run: a resume must be given the same.
    inputs: Vec<crate::io::sink::set::InputStamp>,
    config_fnv1a64: Option<String>,
    options: std::collections::BTreeMap<String, String>,
    /// Bytes of `width.csv.partial` (and `placement.csv.partial`) holding the rows of the
    /// frames done; rows after them were written after the state was saved and are redone.
    width_bytes: u64,
    placement_bytes: Option<u64>,
    state: RunState,
}

/// The checkpoint's file name in the staging folder.
pub const CHECKPOINT: &str = "resume.json";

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
    /// The run judged against the config's `[spec]` (`defects.csv`), when it has one.
    pub spec: Option<SpecFindings>,
}

/// Measures `source` with `config`'s filter and `[layer]` settings and writes every output
/// of the run into `out_dir` (created if missing) as one set with its manifest (`run.json`,
/// [`crate::io::sink::set`]): the earlier set in `out_dir` stays whole until this one is
/// complete, and is then replaced, its files this run does not write removed. `progress` is
/// called with the number of frames done after each batch.
///
/// # Errors
/// [`RunError`] when the folder, the source or an output fails (nothing of this run is left
/// behind then); bad frames are rows.
pub fn measure_into_folder(
    source: &mut dyn FrameSource,
    pipeline: &Pipeline,
    config: &Config,
    out_dir: &Path,
    run: &FolderRun<'_>,
    info: RunInfo,
    progress: &mut dyn FnMut(usize),
) -> Result<FolderOutputs, RunError> {
    let (mut staging, start) = if run.resume {
        let staging = Staging::resume(out_dir).map_err(|_| RunError::Resume {
            out_dir: out_dir.to_path_buf(),
            why: "no interrupted run is kept there".into(),
        })?;
        match read_checkpoint(&staging, &info) {
            Ok(checkpoint) => (staging, Some(checkpoint)),
            Err(e) => {
                // Not this run's: kept for the command that can resume it.
                staging.keep_for_resume();
                return Err(e);
            }
        }
    } else {
        (Staging::begin(out_dir)?, None)
    };
    let overlay = match run.overlay_every {
        Some(n) => Some(OverlayWriter::new(&staging.path("overlay"), n)?),
        None => None,
    };
    if start.is_some() {
        remove_partial_overlays(&staging.path("overlay"))?;
    }
    let (width_path, placement_path) = (staging.path("width.csv"), staging.path("placement.csv"));
    let mut placement_sink = match (run.placement, start.as_ref().map(|c| c.placement_bytes)) {
        (None, _) => None,
        (Some(_), None) => Some(AtomicCsvSink::create(&placement_path)?),
        (Some(_), Some(Some(bytes))) => Some(AtomicCsvSink::resume(&placement_path, bytes)?),
        (Some(_), Some(None)) => {
            return Err(RunError::Resume {
                out_dir: out_dir.to_path_buf(),
                why: "the interrupted run was not placed".into(),
            })
        }
    };
    let mut width_sink = Box::new(match &start {
        None => AtomicCsvSink::create(&width_path)?,
        Some(c) => AtomicCsvSink::resume(&width_path, c.width_bytes)?,
    });
    let mut filter = MeasurementFilter::new(config.filter.clone());
    let options = MeasureOptions {
        batch_size: 0,
        overlay: overlay.as_ref(),
        placement: run.placement,
        planned_path: run.planned_path,
        ekf: run.ekf.then_some(&config.ekf),
        wire_angles: run.wire_angles,
        layer: Some(&config.layer),
        calibration: Some(&config.calibration),
        width_nominal_mm: config.spec.width_nominal_mm,
    };
    let checkpoint_path = staging.path(CHECKPOINT);
    let placed = run.placement.is_some();
    let save = |state: RunState, width_bytes: u64, placement_bytes: Option<u64>| -> Result<(), RunError> {
        let checkpoint = Checkpoint {
            inputs: info.inputs.clone(),
            config_fnv1a64: info.config_fnv1a64.clone(),
            options: info.options.clone(),
            width_bytes,
            placement_bytes: placement_bytes.filter(|_| placed),
            state,
        };
        write_checkpoint(&checkpoint_path, &checkpoint)
    };
    let partial_lens = || -> Result<(u64, Option<u64>), RunError> {
        let width = file_len(&AtomicCsvSink::partial_path(&width_path))?;
        let placement = if placed { Some(file_len(&AtomicCsvSink::partial_path(&placement_path))?) } else { None };
        Ok((width, placement))
    };
    // After every batch, before its rows are flushed: the state is small (nothing per frame),
    // and a kill costs at most the batch whose rows had not all reached the files.
    let mut after_batch = |state: &dyn Fn() -> RunState, staged: StagedBytes| -> Result<(), RunError> {
        match staged.width {
            Some(width) => save(state(), width, staged.placement),
            None => {
                let (width, placement) = partial_lens()?;
                save(state(), width, placement)
            }
        }
    };
    let mut replay = valid_widths(AtomicCsvSink::partial_path(&width_path));
    // A resumed placed run's centerlines so far, from the rows kept (the state does not hold
    // them).
    let start = match start {
        Some(c) if placed => {
            let points = match placed_points(
                &AtomicCsvSink::partial_path(&width_path),
                &AtomicCsvSink::partial_path(&placement_path),
            ) {
                Ok(points) => points,
                Err(e) => {
                    // Kept as it is, to be looked at: its rows cannot be read back.
                    staging.keep_for_resume();
                    return Err(e);
                }
            };
            Some(Checkpoint { state: c.state.with_centerlines(points), ..c })
        }
        other => other,
    };
    let control = RunControl {
        start: start.map(|c| c.state),
        stop: run.stop,
        after_batch: Some(&mut after_batch),
        progress,
        replay: Some(&mut replay),
    };
    let ended = measure_resumable(
        source,
        pipeline,
        &mut filter,
        width_sink.as_mut(),
        &options,
        placement_sink.as_mut().map(|s| s as &mut dyn RowSink<PlacementRow>),
        control,
    )?;
    let summary = match ended {
        Ended::Finished(summary) => *summary,
        Ended::Stopped { frames, state } => {
            // Stopped between batches: every row written is in the files.
            let (width, placement) = partial_lens()?;
            save(*state, width, placement)?;
            staging.keep_for_resume();
            return Err(RunError::Interrupted { frames });
        }
    };
    // From here the rows are final: a kill before the commit leaves nothing to resume.
    for path in [previous_checkpoint(&checkpoint_path), checkpoint_path] {
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(SinkError::Io { path, source: e }.into()),
            _ => {}
        }
    }
    RowSink::<WidthRow>::finish(width_sink)?;
    if let Some(sink) = placement_sink {
        RowSink::<PlacementRow>::finish(Box::new(sink))?;
    }
    write_summary_files(staging.dir(), &summary, placed)?;
    for (name, rows) in csv_files(&summary, placed) {
        staging.add(name, rows)?;
    }
    let spec = write_defects(staging.dir(), &config.spec, placed)?;
    if let Some(findings) = &spec {
        staging.add(DEFECTS_CSV, Some(findings.defects.len() as u64))?;
    }
    if overlay.is_some() {
        staging.add("overlay", None)?;
    }
    let info = RunInfo { summary: summary_json(&summary, spec.as_ref()), ..info };
    staging.commit(info, &[])?;
    Ok(FolderOutputs {
        spec,
        summary,
        width_csv: out_dir.join("width.csv"),
        beads_csv: out_dir.join("beads.csv"),
        placement_csv: run.placement.map(|_| out_dir.join("placement.csv")),
        layer_csv: run.placement.map(|_| out_dir.join("layer.csv")),
    })
}

/// Each valid placed frame's bead and point (base frame, mm), in frame order, from the rows
/// of an interrupted run: `width.csv`'s beads beside `placement.csv`'s points, frame by frame
/// (the floats read back are the ones written).
fn placed_points(width: &Path, placement: &Path) -> Result<Vec<(usize, [f64; 3])>, RunError> {
    let mut points = Vec::new();
    read_side_by_side(width, Some(placement), &mut |row, place| {
        if let Some(p) = place {
            if let (1, Some(x), Some(y), Some(z), 1..) = (p.valid, p.x_mm, p.y_mm, p.z_mm, row.bead) {
                points.push((row.bead, [x, y, z]));
            }
        }
    })?;
    Ok(points)
}

/// A pass over the valid frames of the `width.csv` at `path` (flushed, not yet final): each
/// one's bead, time and filtered width, in frame order. The floats read back are the ones
/// written (`width.csv` holds each in its shortest exact form).
fn valid_widths(path: PathBuf) -> impl FnMut(&mut dyn FnMut(usize, f64, f64)) -> Result<(), RunError> {
    move |visit| {
        read_side_by_side(&path, None, &mut |row, _| {
            if let (1, Some(w), 1..) = (row.valid, row.width_filtered_mm, row.bead) {
                visit(row.bead, row.time_s, w);
            }
        })?;
        Ok(())
    }
}

/// The CSVs of a run's set with their rows: `width.csv`, `beads.csv` and, when the frames
/// were placed, `placement.csv` and `layer.csv`.
pub(crate) fn csv_files(summary: &RunSummary, placed: bool) -> Vec<(&'static str, Option<u64>)> {
    let frames = Some(summary.frames as u64);
    let mut files = vec![("width.csv", frames), ("beads.csv", Some(summary.beads.len() as u64))];
    if placed {
        files.push(("placement.csv", frames));
        files.push(("layer.csv", Some(summary.layer.len() as u64)));
    }
    files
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

/// With a `[spec]`: the rows written in `dir` (`width.csv`, with placement `placement.csv`)
/// judged against it, and `defects.csv` written beside them (a recorded run's staging folder, a
/// live run's output folder).
pub(crate) fn write_defects(dir: &Path, spec: &SpecParams, placed: bool) -> Result<Option<SpecFindings>, RunError> {
    if spec.is_empty() {
        return Ok(None);
    }
    let placement = placed.then(|| dir.join("placement.csv"));
    let findings = judge_files(&dir.join("width.csv"), placement.as_deref(), *spec)?;
    write_all(&dir.join(DEFECTS_CSV), &findings.defects)?;
    Ok(Some(findings))
}

/// The manifest's summary of a run: its [`RunSummary`] and, judged against a spec, the verdict
/// under `spec`.
pub(crate) fn summary_json(summary: &RunSummary, spec: Option<&SpecFindings>) -> serde_json::Value {
    let mut json = summary.to_json();
    if let (Some(findings), Some(object)) = (spec, json.as_object_mut()) {
        object.insert("spec".into(), findings.to_json());
    }
    json
}

/// The file of a run's out-of-spec segments.
pub const DEFECTS_CSV: &str = "defects.csv";

fn file_len(path: &Path) -> Result<u64, RunError> {
    std::fs::metadata(path).map(|m| m.len()).map_err(|source| SinkError::Io { path: path.to_path_buf(), source }.into())
}

/// Writes the checkpoint under a temporary name and renames it into place, the one before it
/// kept beside it ([`previous_checkpoint`]): it is saved before its batch's rows reach the
/// files, so a kill in between needs the one before.
fn write_checkpoint(path: &Path, checkpoint: &Checkpoint) -> Result<(), RunError> {
    let err = |source| RunError::Sink(SinkError::Io { path: path.to_path_buf(), source });
    let tmp = AtomicCsvSink::partial_path(path);
    // Straight into the file: the state's text is never held whole in memory.
    let mut out = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(err)?);
    serde_json::to_writer(&mut out, checkpoint).map_err(|e| err(std::io::Error::other(e.to_string())))?;
    std::io::Write::flush(&mut out).map_err(err)?;
    drop(out);
    match std::fs::rename(path, previous_checkpoint(path)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(err(e)),
        _ => {}
    }
    std::fs::rename(&tmp, path).map_err(err)
}

/// Where the checkpoint before the latest is kept.
fn previous_checkpoint(path: &Path) -> PathBuf {
    path.with_extension("previous.json")
}

/// The checkpoint of the interrupted run kept in `staging`, if it was made from the very
/// inputs, config and options of this one.
fn read_checkpoint(staging: &Staging, info: &RunInfo) -> Result<Checkpoint, RunError> {
    let out_dir = staging.out_dir().to_path_buf();
    let refuse = |why: String| RunError::Resume { out_dir: out_dir.clone(), why };
    let latest = staging.path(CHECKPOINT);
    // The latest state, unless its batch's rows did not all reach the files before the kill
    // (then the one before it, whose rows did); a kill between the two renames leaves only
    // the one before.
    let checkpoint = match load_checkpoint(&latest) {
        Ok(c) if rows_kept(staging, &c) => c,
        latest_state => {
            let previous = previous_checkpoint(&latest);
            match load_checkpoint(&previous) {
                Ok(c) => c,
                Err(e) => {
                    let why = match latest_state {
                        Ok(_) => format!(
                            "{} says more rows than the files hold, and {} cannot be read ({e})",
                            latest.display(),
                            previous.display()
                        ),
                        Err(e) => e,
                    };
                    return Err(refuse(why));
                }
            }
        }
    };
    if checkpoint.inputs != info.inputs {
        return Err(refuse("its inputs differ from these (or changed since); run again without --resume".into()));
    }
    if checkpoint.config_fnv1a64 != info.config_fnv1a64 || checkpoint.options != info.options {
        return Err(refuse("its config or options differ from these; run again without --resume".into()));
    }
    Ok(checkpoint)
}

/// A saved checkpoint, or why it cannot be read.
fn load_checkpoint(path: &Path) -> Result<Checkpoint, String> {
    let text = std::fs::read(path).map_err(|e| {
        format!("{} cannot be read ({e}): the run saved no state yet; run it again without --resume", path.display())
    })?;
    serde_json::from_slice(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Whether the staged rows hold at least the bytes `checkpoint` says they do.
fn rows_kept(staging: &Staging, checkpoint: &Checkpoint) -> bool {
    let holds = |name: &str, bytes: u64| {
        std::fs::metadata(AtomicCsvSink::partial_path(&staging.path(name))).is_ok_and(|m| m.len() >= bytes)
    };
    holds("width.csv", checkpoint.width_bytes) && checkpoint.placement_bytes.is_none_or(|b| holds("placement.csv", b))
}

/// Removes the overlays a killed run left half written (`*.partial`): their frames are
/// drawn again.
fn remove_partial_overlays(dir: &Path) -> Result<(), RunError> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().is_some_and(|e| e == "partial") {
            std::fs::remove_file(&path).map_err(|source| SinkError::Io { path: path.clone(), source })?;
        }
    }
    Ok(())
}
