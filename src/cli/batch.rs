//! `beadscope batch`: every recording under a root, each measured (and placed, compared and
//! reported where its files allow), recordings in parallel, one failing never stopping the
//! others; `--plan` prints the work for another scheduler instead.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use beadscope::io::sink::set::Manifest;
use beadscope::io::source::InputKind;
use beadscope::recording::batch::{self, BatchRow, BatchStatus, Recording};

use super::{CompareArgs, MeasureArgs, ReportArgs, Status};

/// Arguments of `beadscope batch`.
#[derive(clap::Args, Debug)]
pub struct BatchArgs {
    /// The folder holding the recordings: each folder with a beadscope.toml is a recording's
    /// (its frames, or each video or bag in it; joints.csv, path.csv, macro.csv beside).
    #[arg(value_name = "ROOT")]
    pub root: PathBuf,
    /// Recordings measured at once (each uses every core for its frames).
    #[arg(long, short, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub jobs: u16,
    /// Where the outputs go: OUT_ROOT/<recording>/, OUT_ROOT/batch.csv (default ROOT/beadscope-out).
    #[arg(long, short, value_name = "OUT_ROOT")]
    pub out: Option<PathBuf>,
    /// Redo recordings whose outputs are complete and newer than their inputs.
    #[arg(long)]
    pub force: bool,
    /// Measure (and compare) only; no report per recording.
    #[arg(long)]
    pub no_report: bool,
    /// Print one `beadscope measure …` command per recording and do nothing else.
    #[arg(long)]
    pub plan: bool,
    /// JSON: with --plan, one object per recording (its argv); else the batch.csv rows.
    #[arg(long)]
    pub json: bool,
    /// No progress bar and no per-recording lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Runs the batch (or prints its plan).
pub fn run(args: &BatchArgs) -> anyhow::Result<Status> {
    let out_root = args.out.clone().unwrap_or_else(|| args.root.join(batch::DEFAULT_OUT));
    let recordings = batch::discover(&args.root, &out_root)?;
    anyhow::ensure!(
        !recordings.is_empty(),
        "no recordings under {}: a recording's folder holds {} beside its frames, video or bag",
        args.root.display(),
        batch::CONFIG_NAME
    );
    if args.plan {
        print_plan(&recordings, args.json)?;
        return Ok(Status::AllGood);
    }
    let stop = super::interrupt_flag()?;
    let rows = run_all(&recordings, args, &stop);
    std::fs::create_dir_all(&out_root)
        .map_err(|e| super::RunFailed(format!("cannot create {}: {e}", out_root.display())))?;
    let csv = out_root.join("batch.csv");
    beadscope::io::sink::csv::write_all(&csv, &rows).map_err(|e| super::RunFailed(e.to_string()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else if !args.quiet {
        print_table(&rows);
        println!("wrote {}", csv.display());
    }
    if stop.load(Ordering::SeqCst) {
        return Err(super::Interrupted(format!(
            "batch interrupted: {} wrote what was done; run it again to go on",
            csv.display()
        ))
        .into());
    }
    let failed = |r: &&BatchRow| match r.status {
        BatchStatus::Failed | BatchStatus::SomeFailed => true,
        BatchStatus::Skipped => !r.error.is_empty(),
        BatchStatus::Ok => false,
    };
    let bad = rows.iter().filter(failed).count();
    if bad > 0 {
        eprintln!("warning: {bad} of {} recordings failed in part or whole (batch.csv says which)", rows.len());
        return Ok(Status::SomeFailed);
    }
    Ok(Status::AllGood)
}

/// One `beadscope measure` per recording: shell lines, or JSON lines with the argv.
fn print_plan(recordings: &[Recording], json: bool) -> anyhow::Result<()> {
    let exe = std::env::current_exe()
        .ok()
        .and_then(|p| p.to_str().map(str::to_string))
        .unwrap_or_else(|| "beadscope".to_string());
    for rec in recordings {
        let args = batch::measure_args(rec);
        if json {
            let line = serde_json::json!({
                "recording": rec.name,
                "out": rec.out,
                "argv": std::iter::once(exe.clone()).chain(args).collect::<Vec<_>>(),
            });
            println!("{}", serde_json::to_string(&line)?);
        } else {
            let quoted: Vec<String> =
                std::iter::once(exe.as_str()).chain(args.iter().map(String::as_str)).map(batch::shell_quote).collect();
            println!("{}", quoted.join(" "));
        }
    }
    Ok(())
}

/// Every recording through [`one`], `--jobs` at a time; rows in the recordings' order.
fn run_all(recordings: &[Recording], args: &BatchArgs, stop: &AtomicBool) -> Vec<BatchRow> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let rows: Mutex<Vec<Option<BatchRow>>> = Mutex::new(vec![None; recordings.len()]);
    let bar = super::progress_bar(
        recordings.len() as u64,
        args.quiet,
        "{spinner} {pos}/{len} recordings [{bar:40}] eta {eta}",
    );
    let jobs = usize::from(args.jobs).min(recordings.len());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                // After Ctrl-C no recording is started; those running stop and are kept.
                if stop.load(Ordering::SeqCst) {
                    break;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(rec) = recordings.get(i) else { break };
                let started = Instant::now();
                // A panic in one recording is that recording's failure, not the batch's.
                let row =
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| one(rec, args.force, !args.no_report)))
                        .unwrap_or_else(|panic| {
                            let what = panic
                                .downcast_ref::<&str>()
                                .map(|s| s.to_string())
                                .or_else(|| panic.downcast_ref::<String>().cloned())
                                .unwrap_or_default();
                            BatchRow::failed(rec, None, format!("internal error (a bug, please report it): {what}"))
                        });
                let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                if !args.quiet {
                    let line = finished_line(n, recordings.len(), &row, started.elapsed().as_secs_f64());
                    if bar.is_hidden() {
                        println!("{line}");
                    } else {
                        bar.println(line);
                    }
                }
                bar.inc(1);
                if let Ok(mut rows) = rows.lock() {
                    rows[i] = Some(row);
                }
            });
        }
    });
    bar.finish_and_clear();
    let rows = rows.into_inner().unwrap_or_else(|e| e.into_inner());
    rows.into_iter()
        .zip(recordings)
        .map(|(row, rec)| {
            row.unwrap_or_else(|| BatchRow::failed(rec, None, "not run: the batch was interrupted".to_string()))
        })
        .collect()
}

/// `batch.csv`'s code of an input kind.
fn kind_code(kind: InputKind) -> &'static str {
    match kind {
        InputKind::Folder => "folder",
        InputKind::Video => "video",
        InputKind::Ros1Bag => "ros1_bag",
        InputKind::Mcap => "mcap",
    }
}

/// One recording: skipped when its set is current, else measured, then compared and reported
/// where its files allow.
fn one(rec: &Recording, force: bool, report: bool) -> BatchRow {
    let kind = InputKind::detect(&rec.input).ok().map(kind_code);
    let measure = MeasureArgs {
        input: rec.input.clone(),
        config: rec.config.clone(),
        out: rec.out.clone(),
        fps: None,
        image_topic: None,
        joint_topic: None,
        overlay: None,
        quiet: true,
        joints: rec.joints.clone(),
        robot: None,
        joint_unit: None,
        path: rec.path.clone(),
        ekf: false,
        wire_angle: None,
        resume: false,
    };
    // A set made from the very inputs the batch gives now is not measured again; what it
    // lacks (a comparison, the report: a plan's jobs only measure) is added.
    let current = if force { None } else { current_set(rec, &measure) };
    if let Some(manifest) = &current {
        if derived_done(rec, manifest, report) {
            let mut row = BatchRow::from_summary(rec, kind, &manifest.summary, BatchStatus::Skipped);
            // What failed when it was measured still counts: a second run exits as the first.
            let unread: u64 = beadscope::recording::UNREAD_REASONS
                .iter()
                .filter_map(|k| manifest.summary.get("reasons")?.get(k)?.as_u64())
                .sum();
            if unread > 0 {
                row.error = format!("{unread} frames could not be read when it was measured (width.csv says which)");
            }
            return row;
        }
    }
    let mut status = BatchStatus::Ok;
    if current.is_none() {
        let summary = match measure_or_resume(measure) {
            Ok(s) => s,
            Err(e) => return BatchRow::failed(rec, kind, super::error_message(&e)),
        };
        if super::measure::status(&summary) == Status::SomeFailed {
            status = BatchStatus::SomeFailed;
        }
    }
    let mut problems = Vec::new();
    if status == BatchStatus::SomeFailed {
        problems.push("some frames could not be read (width.csv says which)".to_string());
    }
    if let Some(macro_csv) = &rec.macro_csv {
        let compare = CompareArgs {
            width: rec.out.join("width.csv"),
            macro_csv: macro_csv.clone(),
            window_mm: 2.0,
            travel_speed_mm_s: None,
            quiet: true,
        };
        match super::compare::run(&compare) {
            Ok(Status::AllGood) => {}
            Ok(Status::SomeFailed) => problems.push("compare: some cuts not matched".to_string()),
            Err(e) => problems.push(format!("compare: {}", super::error_message(&e))),
        }
    }
    let report_args = ReportArgs { out_dir: rec.out.clone(), path: rec.path.clone(), spec: None, quiet: true };
    if report {
        if let Err(e) = super::report::run(&report_args) {
            problems.push(format!("report: {}", super::error_message(&e)));
        }
    }
    if !problems.is_empty() {
        status = BatchStatus::SomeFailed;
    }
    let manifest_summary = Manifest::open(&rec.out).map(|m| m.summary).unwrap_or_default();
    let mut row = BatchRow::from_summary(rec, kind, &manifest_summary, status);
    row.error = problems.join("; ");
    row
}

/// Measures the recording, going on with an interrupted run of it where one was kept (same
/// inputs, config and options), else from its first frame.
fn measure_or_resume(mut measure: MeasureArgs) -> anyhow::Result<beadscope::recording::RunSummary> {
    let kept = measure.out.join(beadscope::io::sink::set::STAGING).join(beadscope::recording::folder::CHECKPOINT);
    if kept.is_file() {
        measure.resume = true;
        match super::measure::run(&measure) {
            Err(e) if matches!(e.downcast_ref(), Some(beadscope::recording::RunError::Resume { .. })) => {}
            other => return other,
        }
        measure.resume = false;
    }
    super::measure::run(&measure)
}

/// The recording's committed set, when it is complete and was measured from the very inputs
/// the batch would give it now (same files, unchanged since, same config and options).
fn current_set(rec: &Recording, measure: &MeasureArgs) -> Option<Manifest> {
    let manifest = Manifest::open(&rec.out).ok()?;
    let wanted = super::measure::run_info(measure).ok()?;
    let same_inputs = manifest.command == "measure"
        && manifest.inputs == wanted.inputs
        && manifest.config_fnv1a64 == wanted.config_fnv1a64
        && manifest.options == wanted.options;
    (same_inputs && manifest.is_current(&rec.out)).then_some(manifest)
}

/// Whether the set holds what the batch adds after measuring: the comparison with the
/// macrograph beside the recording, and (with `report`) the report.
fn derived_done(rec: &Recording, manifest: &Manifest, report: bool) -> bool {
    let compared = match &rec.macro_csv {
        None => true,
        // Committed after the macrograph was last changed.
        Some(m) => {
            let changed_s = std::fs::metadata(m)
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(f64::INFINITY, |d| d.as_secs_f64());
            manifest.entry("comparison.csv").is_some() && changed_s <= manifest.committed_unix_s
        }
    };
    compared && (!report || manifest.entry("report.html").is_some())
}

fn finished_line(n: usize, total: usize, row: &BatchRow, seconds: f64) -> String {
    let status = match row.status {
        BatchStatus::Ok => "ok",
        BatchStatus::SomeFailed => "some failed",
        BatchStatus::Failed => "FAILED",
        BatchStatus::Skipped => "skipped",
    };
    let what = match (row.frames, row.valid_share, row.width_filtered_mean_mm) {
        (Some(f), Some(v), Some(w)) => format!("{f} frames, {:.1} % valid, width {w:.3} mm", 100.0 * v),
        (Some(f), _, _) => format!("{f} frames"),
        _ => String::new(),
    };
    let error = if row.error.is_empty() { String::new() } else { format!(" — {}", row.error) };
    format!("[{n}/{total}] {status:<11} {} {what} ({seconds:.1} s){error}", row.recording)
}

fn print_table(rows: &[BatchRow]) {
    let width = rows.iter().map(|r| r.recording.len()).max().unwrap_or(9).max(9);
    println!("{:<width$}  {:<8}  {:>7}  {:>7}  {:>14}  status", "recording", "input", "frames", "valid", "width mm");
    for r in rows {
        let f = |v: Option<String>| v.unwrap_or_else(|| "-".to_string());
        let w = match (r.width_filtered_mean_mm, r.width_filtered_std_mm) {
            (Some(m), Some(s)) => Some(format!("{m:.3} ± {s:.3}")),
            (Some(m), None) => Some(format!("{m:.3}")),
            _ => None,
        };
        let status = match r.status {
            BatchStatus::Ok => "ok".to_string(),
            BatchStatus::Skipped => "skipped".to_string(),
            BatchStatus::SomeFailed => format!("some failed: {}", r.error),
            BatchStatus::Failed => format!("failed: {}", r.error),
        };
        println!(
            "{:<width$}  {:<8}  {:>7}  {:>7}  {:>14}  {status}",
            r.recording,
            r.input_kind.unwrap_or("-"),
            f(r.frames.map(|n| n.to_string())),
            f(r.valid_share.map(|v| format!("{:.1} %", 100.0 * v))),
            f(w),
        );
    }
}
