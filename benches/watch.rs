//! Latency of a live run (`beadscope watch`), through the library: a writer thread copies
//! synthetic frames into a watched folder at the camera's rate, under new names, while a
//! [`WatchSource`] and `measure_live` measure them; every row's latency is from its file's
//! completion (as the source saw it) to its `width.csv` row written.
//!
//! - `xiris_55fps`: 1280×1024 8-bit PNG at 55 frames/s for 60 s (targets: median < 5 ms,
//!   99th percentile < 20 ms, no frame skipped);
//! - `xiris_55fps_tiff`: the same frames as uncompressed 8-bit TIFF (what machine-vision
//!   camera software writes when it must keep up: no deflate on either side);
//! - `nit_2000fps`: 128×128 16-bit PNG at 2,000 frames/s for 10 s (targets: no frame skipped,
//!   latency not growing over the run: the last tenth's median within 2 ms of the first's).
//!
//! `cargo bench --bench watch` runs both; `BEADSCOPE_WATCH_BENCH_SHORT=1` runs 10 s and 2 s;
//! `BEADSCOPE_WATCH_BENCH_POLL=1` uses the polling fallback instead of inotify. A missed
//! target is printed, and a skipped frame fails the run.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use beadscope::config::Config;
use beadscope::io::sink::lines::{LineFormat, LineSink};
use beadscope::io::source::watch::{WatchOptions, WatchSource};
use beadscope::io::source::{FrameData, FrameRef, FrameSource as _};
use beadscope::recording::live::{measure_live, LatencySummary, LiveRun};
use beadscope::recording::WidthRow;
use beadscope::synth::{write_recording, SynthCamera, SynthParams, SynthScene};
use beadscope::vision::Pipeline;

/// One scenario.
struct Scenario {
    name: &'static str,
    camera: SynthCamera,
    fps: f64,
    seconds: f64,
    /// Distinct frames rendered once and copied round-robin.
    distinct: usize,
    /// The file format the frames are written in.
    format: FileFormat,
}

/// How the writer encodes the frames.
#[derive(Clone, Copy, PartialEq)]
enum FileFormat {
    /// As the synthetic generator writes them.
    Png,
    /// Uncompressed TIFF.
    Tiff,
}

impl FileFormat {
    fn extension(self) -> &'static str {
        match self {
            FileFormat::Png => "png",
            FileFormat::Tiff => "tif",
        }
    }
}

/// What the writer did.
struct Written {
    frames: usize,
    /// The most the writer fell behind its schedule, ms.
    max_behind_ms: f64,
    elapsed_s: f64,
}

fn main() {
    let short = std::env::var_os("BEADSCOPE_WATCH_BENCH_SHORT").is_some_and(|v| !v.is_empty() && v != "0");
    let poll = std::env::var_os("BEADSCOPE_WATCH_BENCH_POLL").is_some_and(|v| !v.is_empty() && v != "0");
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let scenarios = [
        Scenario {
            name: "xiris_55fps",
            camera: SynthCamera::Xiris,
            fps: 55.0,
            seconds: if short { 10.0 } else { 60.0 },
            distinct: 8,
            format: FileFormat::Png,
        },
        Scenario {
            name: "xiris_55fps_tiff",
            camera: SynthCamera::Xiris,
            fps: 55.0,
            seconds: if short { 10.0 } else { 60.0 },
            distinct: 8,
            format: FileFormat::Tiff,
        },
        Scenario {
            name: "nit_2000fps",
            camera: SynthCamera::Nit,
            fps: 2000.0,
            seconds: if short { 2.0 } else { 10.0 },
            distinct: 16,
            format: FileFormat::Png,
        },
    ];
    let mut skipped = false;
    for s in scenarios.iter().filter(|s| filter.as_deref().is_none_or(|f| s.name.contains(f))) {
        skipped |= !run(s, poll);
    }
    if skipped {
        std::process::exit(1);
    }
}

/// Runs one scenario and prints its figures; false when a frame was skipped.
fn run(s: &Scenario, poll: bool) -> bool {
    // 1. Render a handful of frames once.
    let dir = tempfile::tempdir().expect("temp dir");
    let mut p = SynthParams::new(s.camera);
    p.frames = s.distinct;
    let rec = write_recording(&SynthScene::new(p), &dir.path().join("rec")).expect("synth");
    let config = Config::load(&rec.config_path).expect("config");
    let mut templates: Vec<PathBuf> = std::fs::read_dir(&rec.frames_dir)
        .expect("frames")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    templates.sort();
    let bytes: Vec<Vec<u8>> = templates.iter().map(|p| encode(p, s.format)).collect();
    let floor = Floor::of(&bytes, &config);
    let live = dir.path().join("live");
    let out = dir.path().join("out");
    std::fs::create_dir(&live).expect("live folder");
    let total = (s.fps * s.seconds).round() as usize;

    // 2. The writer: frame i at i / fps, each file written whole and closed.
    let writer = {
        let live = live.clone();
        let fps = s.fps;
        let ext = s.format.extension();
        std::thread::spawn(move || write_frames(&live, &bytes, total, fps, ext))
    };
    // 3. The watch, until the writer is done and the folder idle.
    let options = WatchOptions {
        fps: Some(s.fps),
        idle_timeout: Some(Duration::from_secs(2)),
        force_polling: poll,
        ..WatchOptions::default()
    };
    let cpu_start = cpu_seconds();
    let mut source = WatchSource::open(&live, options).expect("watch");
    let (w, h) = source.frame_size();
    let pipeline = Pipeline::new(&config.pipeline_params(), w, h).expect("pipeline");
    let ready = source.ready_times();
    let mut stream = LineSink::new(std::io::sink(), LineFormat::JsonLines, Path::new("discarded"));
    let outputs = measure_live(&mut source, &ready, &pipeline, &config, &out, &LiveRun::default(), &mut stream)
        .expect("live run");
    let written = writer.join().expect("writer");
    let cpu = cpu_seconds().zip(cpu_start).map(|(b, a)| b - a);

    // 4. Figures.
    let rows: Vec<WidthRow> =
        csv::Reader::from_path(&outputs.width_csv).expect("width.csv").deserialize().map(|r| r.expect("row")).collect();
    let decode_errors = rows.iter().filter(|r| r.reason.as_ref().is_some_and(|r| r.kind() == "decode_error")).count();
    let in_order = rows.iter().enumerate().all(|(i, r)| r.file == frame_name(i, s.format.extension()));
    let latencies: Vec<f64> = outputs.latencies_ms.iter().flatten().copied().collect();
    let all = LatencySummary::of(&latencies);
    let tenth = (latencies.len() / 10).max(1);
    let first = LatencySummary::of(&latencies[..tenth.min(latencies.len())]);
    let last = LatencySummary::of(&latencies[latencies.len().saturating_sub(tenth)..]);
    let ms = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.3}"));
    let detection = source.detection().to_string();
    println!("watch/{} ({}):", s.name, detection.split(' ').next().unwrap_or(""));
    println!(
        "  written {} of {} frames in {:.2} s (writer at most {:.2} ms behind schedule)",
        written.frames, total, written.elapsed_s, written.max_behind_ms
    );
    let cpu = cpu.map_or("-".into(), |c| format!("{c:.2}"));
    println!("  process CPU time {cpu} s (writer, watch and pipeline; load average {})", load_average());
    println!(
        "  rows {} (in name order: {in_order}, decode errors: {decode_errors}, valid: {})",
        rows.len(),
        outputs.summary.valid
    );
    println!(
        "  latency ms: median {}  p99 {}  max {}  over {} frames",
        ms(all.median_ms),
        ms(all.p99_ms),
        ms(all.max_ms),
        all.frames
    );
    println!(
        "  first tenth: median {} p99 {}; last tenth: median {} p99 {}",
        ms(first.median_ms),
        ms(first.p99_ms),
        ms(last.median_ms),
        ms(last.p99_ms)
    );
    println!(
        "  floor (one thread, no watch, no files): decode median {:.3} ms, decode + pipeline median {:.3} ms",
        floor.decode_ms, floor.total_ms
    );
    let complete = rows.len() == total && written.frames == total && decode_errors == 0 && in_order;
    let verdict = |ok: bool| if ok { "met" } else { "MISSED" };
    println!("  no frame skipped: {}", verdict(complete));
    match s.camera {
        SynthCamera::Xiris | SynthCamera::Vga => {
            println!("  median < 5 ms: {}", verdict(all.median_ms.is_some_and(|m| m < 5.0)));
            println!("  p99 < 20 ms: {}", verdict(all.p99_ms.is_some_and(|m| m < 20.0)));
        }
        SynthCamera::Nit => {
            let growth = last.median_ms.zip(first.median_ms).map(|(l, f)| l - f);
            println!(
                "  keeps up (last tenth's median within 2 ms of the first's, {} ms): {}",
                ms(growth),
                verdict(growth.is_some_and(|g| g < 2.0))
            );
        }
    }
    complete
}

/// What a frame costs with nothing but the work itself: decoding its bytes from memory and
/// measuring it, on one thread, median over several rounds of the distinct frames. A live
/// latency cannot go below `total_ms`.
struct Floor {
    decode_ms: f64,
    total_ms: f64,
}

impl Floor {
    fn of(bytes: &[Vec<u8>], config: &Config) -> Floor {
        let frames: Vec<FrameRef> = bytes
            .iter()
            .enumerate()
            .map(|(i, b)| FrameRef::new(i, frame_name(i, "bin"), 0.0, FrameData::Encoded(b.as_slice().into())))
            .collect();
        let first = frames[0].decode().expect("decode frame");
        let pipeline = Pipeline::new(&config.pipeline_params(), first.width(), first.height()).expect("pipeline");
        let (mut decode, mut total) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            for f in &frames {
                let t = Instant::now();
                let image = f.decode().expect("decode frame");
                decode.push(t.elapsed().as_secs_f64() * 1e3);
                std::hint::black_box(pipeline.measure(&image));
                total.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        Floor { decode_ms: median(&mut decode), total_ms: median(&mut total) }
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn frame_name(i: usize, ext: &str) -> String {
    format!("frame_{i:06}.{ext}")
}

/// The bytes of the frame file at `png` in `format`.
fn encode(png: &Path, format: FileFormat) -> Vec<u8> {
    let bytes = std::fs::read(png).expect("frame");
    match format {
        FileFormat::Png => bytes,
        FileFormat::Tiff => {
            let image = image::load_from_memory(&bytes).expect("decode frame");
            let mut out = std::io::Cursor::new(Vec::new());
            image.write_to(&mut out, image::ImageFormat::Tiff).expect("encode tiff");
            out.into_inner()
        }
    }
}

/// Writes `total` frames into `live` at `fps`, round-robin from `bytes`.
fn write_frames(live: &Path, bytes: &[Vec<u8>], total: usize, fps: f64, ext: &str) -> Written {
    // The watch starts meanwhile: every frame is then new to it, none found by listing.
    std::thread::sleep(Duration::from_millis(500));
    let start = Instant::now();
    let mut max_behind = Duration::ZERO;
    for i in 0..total {
        let due = start + Duration::from_secs_f64(i as f64 / fps);
        let now = Instant::now();
        if now < due {
            std::thread::sleep(due - now);
        } else {
            max_behind = max_behind.max(now - due);
        }
        std::fs::write(live.join(frame_name(i, ext)), &bytes[i % bytes.len()]).expect("write frame");
    }
    Written { frames: total, max_behind_ms: max_behind.as_secs_f64() * 1e3, elapsed_s: start.elapsed().as_secs_f64() }
}

/// User and system CPU time of this process so far, s (Linux).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// The 1-minute load average (Linux), for the record.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split(' ').next().map(str::to_string))
        .unwrap_or("-".into())
}
