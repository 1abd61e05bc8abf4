//! A video measured end to end against ffmpeg alone decoding it (`cargo bench --bench video`).
//!
//! The video: Xiris frames (1280×1024, 8-bit) from the synthetic generator, a few rendered and
//! looped by ffmpeg into an H.264 MP4 (libx264 at its default quality, yuv420p). Each round times, one after the
//! other on the same file:
//!
//! - `ffmpeg alone`: `ffmpeg -i F -f rawvideo -pix_fmt gray -y /dev/null`, the decoding
//!   beadscope cannot avoid;
//! - `beadscope`: `source::open` and `measure_recording` (ffprobe, ffmpeg into the pipe, the
//!   pipeline on every core, rows into memory), as `beadscope measure` runs without files.
//!
//! It prints both rates per round and the medians' ratio (beadscope / ffmpeg alone; the target
//! is at least 0.9). Options: `--frames N` (default 300), `--rounds N` (default 5),
//! `--threads N` (rayon's pool; default all cores). ffmpeg must be on the PATH.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use beadscope::config::Config;
use beadscope::io::source::{self, InputOptions};
use beadscope::recording::{measure_recording, MeasureOptions, WidthRow};
use beadscope::synth::{write_recording, SynthCamera, SynthParams, SynthScene};
use beadscope::vision::filter::MeasurementFilter;
use beadscope::vision::Pipeline;

#[path = "common/mod.rs"]
mod common;
use common::arg;

/// Frames rendered; the video loops them.
const RENDERED: usize = 10;

fn ffmpeg(args: &[&str]) {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg on the PATH");
    assert!(out.status.success(), "ffmpeg {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// Renders the frames and encodes the looped video; returns it with its config.
fn video(dir: &Path, frames: usize) -> (std::path::PathBuf, Config) {
    let mut p = SynthParams::new(SynthCamera::Xiris);
    p.frames = RENDERED;
    p.saturation_rate = 0.0;
    let out = write_recording(&SynthScene::new(p), dir).expect("synth");
    let config = Config::load(&out.config_path).expect("config");
    let pattern = dir.join("frames/frame_%06d.png");
    let video = dir.join("xiris_1280x1024.mp4");
    let loops = frames.div_ceil(RENDERED).saturating_sub(1).to_string();
    let n = frames.to_string();
    let (pattern, video_s) = (pattern.to_str().expect("utf-8"), video.to_str().expect("utf-8"));
    ffmpeg(&[
        "-framerate",
        "55",
        "-stream_loop",
        &loops,
        "-i",
        pattern,
        "-frames:v",
        &n,
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        video_s,
    ]);
    (video, config)
}

/// ffmpeg alone decoding `video` to gray into /dev/null: seconds.
fn ffmpeg_alone(video: &Path) -> f64 {
    let start = Instant::now();
    ffmpeg(&["-i", video.to_str().expect("utf-8"), "-f", "rawvideo", "-pix_fmt", "gray", "/dev/null"]);
    start.elapsed().as_secs_f64()
}

/// beadscope measuring `video`: seconds and rows.
fn beadscope(video: &Path, config: &Config) -> (f64, usize) {
    let start = Instant::now();
    let mut source = source::open(video, &InputOptions::default()).expect("video source");
    let (w, h) = source.frame_size();
    let pipeline = Pipeline::new(&config.pipeline_params(), w, h).expect("pipeline");
    let mut filter = MeasurementFilter::new(config.filter.clone());
    let mut rows: Vec<WidthRow> = Vec::new();
    measure_recording(
        source.as_mut(),
        &pipeline,
        &mut filter,
        &mut rows,
        &MeasureOptions::default(),
        None,
        &mut |_| {},
    )
    .expect("run");
    (start.elapsed().as_secs_f64(), rows.len())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; only our own options are read.
    let frames = arg("--frames", 300);
    let rounds = arg("--rounds", 5).max(1);
    let threads = arg("--threads", 0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    let dir = tempfile::tempdir().expect("temp dir");
    let (video, config) = video(dir.path(), frames);
    println!("video/h264_1280x1024: {frames} frames, {} rayon threads", pool.current_num_threads());
    let (mut alone, mut ours) = (Vec::new(), Vec::new());
    for round in 1..=rounds {
        let a = frames as f64 / ffmpeg_alone(&video);
        let (t, rows) = pool.install(|| beadscope(&video, &config));
        assert_eq!(rows, frames, "one row per frame");
        let b = frames as f64 / t;
        println!("  round {round}: ffmpeg alone {a:7.1} frames/s, beadscope {b:7.1} frames/s, ratio {:.3}", b / a);
        alone.push(a);
        ours.push(b);
    }
    let (a, b) = (median(alone), median(ours));
    println!("  median: ffmpeg alone {a:.1} frames/s, beadscope {b:.1} frames/s, ratio {:.3}", b / a);
}
