//! `beadscope watch`: follows a folder the camera writes into and measures each frame once
//! its file is complete.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use beadscope::config::Config;
use beadscope::io::sink::lines::LineFormat;
use beadscope::io::source::watch::{WatchOptions, WatchSource, MAX_DURATION};
use beadscope::io::source::FrameSource;
use beadscope::kinematics::joints::JointLog;
use beadscope::kinematics::placement::PlacementModel;
use beadscope::recording::live::{measure_live, LiveOutputs, LiveRun, LiveStream};
use beadscope::vision::Pipeline;

use super::JointUnitArg;

/// `--format`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    /// CSV: a header, then one line per frame.
    Csv,
    /// JSON lines: one object per frame with every column.
    Jsonl,
}

/// Arguments of `beadscope watch`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Frame times: with --fps, frame i is at i/fps; without, a frame's time is its file's \
modification time relative to the first frame's (a wall clock; timestamps.csv is not read live).\n\
Each row is printed with latency_ms (file complete to row written); width.csv has the columns of \
`measure`'s, latency.csv the latencies. Stop with Ctrl-C (SIGINT or SIGTERM) or --idle-timeout: \
beads.csv (and placement.csv, layer.csv with --joints) are then complete.")]
pub struct WatchArgs {
    /// The folder the camera software writes .png/.tif/.tiff frames into; frames already
    /// there are measured first, in name order.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Config file (TOML).
    #[arg(long, short)]
    pub config: PathBuf,
    /// Output folder: width.csv and latency.csv grow here row by row (replacing earlier ones);
    /// beads.csv is written when the watch stops.
    #[arg(long, short)]
    pub out: PathBuf,
    /// What is printed on stdout for each frame: CSV or JSON lines, both with latency_ms.
    #[arg(long, value_enum, default_value_t = FormatArg::Csv)]
    pub format: FormatArg,
    /// Frame rate, frames/s: frame i is at i/fps. Without it, times are the files'
    /// modification times relative to the first frame's (wall clock).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Stop when no frame has appeared, grown or completed for this long, s (at most 1e9).
    #[arg(long, value_name = "S")]
    pub idle_timeout: Option<f64>,
    /// How long a complete frame waits for a smaller-named file still being written, ms.
    #[arg(long, value_name = "MS", default_value_t = 250)]
    pub reorder_window_ms: u64,
    /// How long a file's size and modification time must stay unchanged to be taken as
    /// complete when found by listing (polling, files there at the start, files written again
    /// after their close), ms, at least 1.
    #[arg(long, value_name = "MS", default_value_t = 200)]
    pub settle_ms: u64,
    /// Poll the folder instead of using inotify (e.g. on a network filesystem).
    #[arg(long)]
    pub poll: bool,
    /// Polling: how often the folder is listed, ms.
    #[arg(long, value_name = "MS", default_value_t = 10)]
    pub poll_interval_ms: u64,
    /// Joint log (plain `time_s,j1..` or `rostopic echo -p /joint_states`) on the frames'
    /// clock: places every frame, writes OUT/placement.csv and, at the end, layer.csv.
    #[arg(long, value_name = "J.csv")]
    pub joints: Option<PathBuf>,
    /// The arm: kr90_r2700, kr90_r2900, hp20d, or a .urdf file (default: the config's [robot]).
    #[arg(long, value_name = "NAME|FILE.urdf", requires = "joints")]
    pub robot: Option<String>,
    /// Unit of a plain joint log (overrides [joints] unit).
    #[arg(long, value_enum, requires = "joints")]
    pub joint_unit: Option<JointUnitArg>,
}

/// Follows the folder until it is idle or interrupted; exit 1 when some frames could not be
/// read, as for `measure`.
pub fn run(args: &WatchArgs) -> anyhow::Result<super::Status> {
    let mut options = watch_options(args)?;
    let config = Config::load(&args.config)?;
    options.stop = super::interrupt_flag()?;
    eprintln!("watching {} ... (Ctrl-C to stop)", args.dir.display());
    let mut source = WatchSource::open(&args.dir, options)?;
    eprintln!("completion by {}", source.detection());
    let (w, h) = source.frame_size();
    let pipeline = Pipeline::new(&config.pipeline_params(), w, h).with_context(|| {
        format!("config {} does not fit the frames in {}", args.config.display(), args.dir.display())
    })?;
    let placement = match &args.joints {
        Some(path) => Some(placement_model(args, path, &config, &pipeline)?),
        None => None,
    };
    let format = match args.format {
        FormatArg::Csv => LineFormat::Csv,
        FormatArg::Jsonl => LineFormat::JsonLines,
    };
    let mut stream = LiveStream::new(std::io::stdout().lock(), format, std::path::Path::new("stdout"));
    let run = LiveRun { placement: placement.as_ref(), batch_size: 0 };
    let ready = source.ready_times();
    let outputs = measure_live(&mut source, &ready, &pipeline, &config, &args.out, &run, &mut stream)?;
    if let Some(report) = source.report() {
        eprintln!("stopped: {}", report.end);
        if !report.late.is_empty() {
            eprintln!(
                "  {} frame(s) completed after a later-named one beyond the reorder window, measured after it: {}",
                report.late.len(),
                report.late.join(", ")
            );
        }
    }
    print_outputs(&outputs);
    let status = super::measure::status(&outputs.summary);
    if status == super::Status::SomeFailed {
        eprintln!("warning: some frames could not be read (their rows in width.csv say why)");
    }
    Ok(status)
}

/// The library's options from the flags, each checked with a message naming it.
fn watch_options(args: &WatchArgs) -> anyhow::Result<WatchOptions> {
    let max_s = MAX_DURATION.as_secs();
    if let Some(fps) = args.fps {
        anyhow::ensure!(fps > 0.0 && fps.is_finite(), "--fps {fps}: must be a positive number of frames per second");
    }
    let idle_timeout = match args.idle_timeout {
        Some(s) if s > 0.0 && s <= max_s as f64 => {
            Some(Duration::try_from_secs_f64(s).with_context(|| format!("--idle-timeout {s}"))?)
        }
        Some(s) => anyhow::bail!("--idle-timeout {s}: must be a positive number of seconds, at most {max_s}"),
        None => None,
    };
    let millis = |flag: &str, ms: u64| -> anyhow::Result<Duration> {
        let d = Duration::from_millis(ms);
        anyhow::ensure!(d <= MAX_DURATION, "{flag} {ms}: at most {} ms", max_s * 1000);
        Ok(d)
    };
    anyhow::ensure!(args.settle_ms > 0, "--settle-ms must be at least 1");
    anyhow::ensure!(args.poll_interval_ms > 0, "--poll-interval-ms must be at least 1");
    Ok(WatchOptions {
        fps: args.fps,
        idle_timeout,
        reorder_window: millis("--reorder-window-ms", args.reorder_window_ms)?,
        settle: millis("--settle-ms", args.settle_ms)?,
        poll_interval: millis("--poll-interval-ms", args.poll_interval_ms)?,
        force_polling: args.poll,
        stop: Arc::new(AtomicBool::new(false)),
    })
}

/// The robot, joint log and camera mounting for `--joints`.
fn placement_model(
    args: &WatchArgs,
    joints: &std::path::Path,
    config: &Config,
    pipeline: &Pipeline,
) -> anyhow::Result<PlacementModel> {
    let (chain, joint_params) =
        super::measure::arm_and_joint_params(&args.config, args.robot.as_deref(), args.joint_unit, config)?;
    let log = JointLog::read(joints, &joint_params, chain.dof())?;
    super::measure::placement_from(chain, log, config, pipeline)
}

/// The run's summary and latencies, on stderr (stdout holds only the rows).
fn print_outputs(outputs: &LiveOutputs) {
    let s = &outputs.summary;
    let share = 100.0 * s.valid as f64 / s.frames.max(1) as f64;
    eprintln!("{} frames, {} valid ({share:.1} %)", s.frames, s.valid);
    if !s.reasons.is_empty() {
        let list: Vec<String> = s.reasons.iter().map(|(k, v)| format!("{k} {v}")).collect();
        eprintln!("  not valid: {}", list.join(", "));
    }
    let l = outputs.latency();
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2} ms"));
    eprintln!(
        "latency (file complete to row written) over {} frames: median {}, p99 {}, max {}",
        l.frames,
        ms(l.median_ms),
        ms(l.p99_ms),
        ms(l.max_ms)
    );
    for path in [Some(&outputs.width_csv), Some(&outputs.latency_csv), outputs.placement_csv.as_ref()]
        .into_iter()
        .flatten()
        .chain([&outputs.beads_csv])
        .chain(outputs.layer_csv.as_ref())
    {
        eprintln!("wrote {}", path.display());
    }
    if let Some(findings) = &outputs.spec {
        eprintln!("{}", super::check::verdict_line(findings));
        eprintln!("wrote {}", outputs.width_csv.with_file_name("defects.csv").display());
    }
}
