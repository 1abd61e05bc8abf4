//! A batch of many recordings against one long recording of as many frames
//! (`cargo bench --bench batch`), both through the `beadscope` binary on every core.
//!
//! The frames: 400 NIT-like frames (128×128, 16-bit) from the synthetic generator, hard-linked
//! into every recording, so that both sides read the very same files. Each round times, one
//! after the other:
//!
//! - `long`: `beadscope measure LONG --config C --out O -q` on one folder of N frames;
//! - `batch`: `beadscope batch ROOT --out O --force --no-report --jobs J -q` on R folders of
//!   N / R frames, each with its `beadscope.toml`.
//!
//! It prints both rates (frames/s) per round, the medians' ratio (batch / long; the target is
//! at least 0.9) and the peak resident memory of each command, and then the peak memory of
//! batches and recordings of other sizes: memory must not grow with the number or the length
//! of the recordings. Options: `--frames N` (default 20000), `--recordings R` (default 50),
//! `--rounds K` (default 3), `--jobs J` (default 2).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use beadscope::synth::{write_recording, SynthCamera, SynthParams, SynthScene};

#[path = "common/mod.rs"]
mod common;
use common::arg;

/// Frames rendered; every recording links them in turn.
const RENDERED: usize = 400;

/// A folder of `n` frames linked from `rendered` (in turn), with the config beside them.
fn folder(rendered: &[PathBuf], config: &Path, dir: &Path, n: usize) {
    std::fs::create_dir_all(dir).expect("folder");
    for i in 0..n {
        let to = dir.join(format!("frame_{i:06}.png"));
        std::fs::hard_link(&rendered[i % rendered.len()], &to).expect("link");
    }
    std::fs::copy(config, dir.join("beadscope.toml")).expect("config");
}

/// Runs `cmd`, returning its wall time and its peak resident memory (VmHWM, read from
/// /proc while it runs; 0 where /proc has none).
fn run(mut cmd: Command) -> (Duration, u64) {
    let started = Instant::now();
    let mut child = cmd.spawn().expect("beadscope");
    let status_path = format!("/proc/{}/status", child.id());
    let mut peak_kb = 0;
    loop {
        if let Ok(text) = std::fs::read_to_string(&status_path) {
            if let Some(kb) = text
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            {
                peak_kb = peak_kb.max(kb);
            }
        }
        if let Some(status) = child.try_wait().expect("wait") {
            assert!(status.success(), "{cmd:?} failed");
            return (started.elapsed(), peak_kb);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn beadscope() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_beadscope"));
    cmd.stdout(std::process::Stdio::null());
    cmd
}

fn measure(dir: &Path, out: &Path) -> Command {
    let mut cmd = beadscope();
    cmd.arg("measure").arg(dir).arg("--config").arg(dir.join("beadscope.toml")).arg("--out").arg(out).arg("-q");
    cmd
}

fn batch(root: &Path, out: &Path, jobs: usize) -> Command {
    let mut cmd = beadscope();
    cmd.arg("batch").arg(root).arg("--out").arg(out).args(["--force", "--no-report", "-q", "--jobs"]);
    cmd.arg(jobs.to_string());
    cmd
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let (frames, recordings, rounds, jobs) =
        (arg("--frames", 20_000), arg("--recordings", 50), arg("--rounds", 3), arg("--jobs", 2));
    assert!(recordings > 0 && frames >= recordings && rounds > 0 && jobs > 0);
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut p = SynthParams::new(SynthCamera::Nit);
    p.frames = RENDERED;
    let rendered = write_recording(&SynthScene::new(p), &tmp.path().join("rendered")).expect("synth");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&rendered.frames_dir)
        .expect("frames")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    files.sort();
    let config = rendered.config_path.clone();
    let per = frames / recordings;
    let long = tmp.path().join("long");
    folder(&files, &config, &long, per * recordings);
    let root = tmp.path().join("root");
    for r in 0..recordings {
        folder(&files, &config, &root.join(format!("rec{r:03}")), per);
    }
    let total = (per * recordings) as f64;
    println!("{recordings} recordings of {per} frames against one of {total} frames, {jobs} jobs, {rounds} rounds");
    let (mut long_fps, mut batch_fps, mut long_kb, mut batch_kb) = (Vec::new(), Vec::new(), 0, 0);
    for round in 1..=rounds {
        let (t_long, kb) = run(measure(&long, &tmp.path().join("out_long")));
        long_kb = long_kb.max(kb);
        let (t_batch, kb) = run(batch(&root, &tmp.path().join("out_batch"), jobs));
        batch_kb = batch_kb.max(kb);
        let (a, b) = (total / t_long.as_secs_f64(), total / t_batch.as_secs_f64());
        println!(
            "round {round}: long {a:.0} frames/s ({:.2} s), batch {b:.0} frames/s ({:.2} s)",
            t_long.as_secs_f64(),
            t_batch.as_secs_f64()
        );
        long_fps.push(a);
        batch_fps.push(b);
    }
    let (a, b) = (median(long_fps), median(batch_fps));
    println!("median: long {a:.0} frames/s, batch {b:.0} frames/s, batch / long {:.3} (target ≥ 0.9)", b / a);
    println!("peak memory: long {:.1} MiB, batch {:.1} MiB", long_kb as f64 / 1024.0, batch_kb as f64 / 1024.0);
    // Peak memory against the number and the length of the recordings.
    let sizes = [(recordings / 5).max(1), recordings];
    for n in sizes {
        let small = tmp.path().join(format!("root_{n}"));
        for r in 0..n {
            folder(&files, &config, &small.join(format!("rec{r:03}")), per);
        }
        let (_, kb) = run(batch(&small, &tmp.path().join(format!("out_root_{n}")), jobs));
        println!("peak memory: batch of {n} recordings of {per} frames: {:.1} MiB", kb as f64 / 1024.0);
        std::fs::remove_dir_all(&small).ok();
    }
    for n in [per * recordings / 5, per * recordings] {
        let dir = tmp.path().join(format!("long_{n}"));
        folder(&files, &config, &dir, n);
        let (_, kb) = run(measure(&dir, &tmp.path().join(format!("out_long_{n}"))));
        println!("peak memory: one recording of {n} frames: {:.1} MiB", kb as f64 / 1024.0);
        std::fs::remove_dir_all(&dir).ok();
    }
}
