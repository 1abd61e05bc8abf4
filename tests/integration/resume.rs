//! `measure --resume`: a run stopped by Ctrl-C or killed goes on from its saved rows and ends
//! exactly as an uninterrupted run ends, no frame measured twice or lost.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::util::{read_width, synth};

/// `beadscope measure` of `rec` (a synth folder) into `out`, with `extra` flags.
fn measure(rec: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("beadscope"));
    cmd.arg("measure").arg(rec.join("frames")).arg("--config").arg(rec.join("config.toml")).arg("--out").arg(out);
    cmd.arg("-q").args(extra).stdout(Stdio::null()).stderr(Stdio::piped());
    cmd
}

/// The files of a finished run that must equal the uninterrupted run's.
fn outputs(out: &Path, names: &[&str]) -> Vec<(String, Vec<u8>)> {
    names.iter().map(|n| (n.to_string(), std::fs::read(out.join(n)).unwrap_or_else(|e| panic!("{n}: {e}")))).collect()
}

fn staged_checkpoint(out: &Path) -> PathBuf {
    out.join(beadscope::io::sink::set::STAGING).join(beadscope::recording::folder::CHECKPOINT)
}

/// Waits until the run has saved its state at least once (it does so after every batch).
fn wait_for_checkpoint(child: &mut Child, out: &Path) {
    let started = Instant::now();
    while !staged_checkpoint(out).is_file() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before saving its state: make it longer");
        assert!(started.elapsed() < Duration::from_secs(60), "no state saved in 60 s");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A NIT recording long enough to be interrupted mid-run, also on a fast machine: 3000
/// rendered frames hard-linked in turn into a folder of [`LONG_FRAMES`] (3 s of measuring at
/// 4000 frames/s; the run saves its state every second), with its `timestamps.csv` and config.
fn long_recording(dir: &Path) -> PathBuf {
    let rendered = dir.join("rendered");
    synth(&rendered, &["--camera", "nit", "--frames", "3000", "--seed", "4", "--step-width-mm", "7.5"]);
    let mut frames: Vec<PathBuf> = std::fs::read_dir(rendered.join("frames"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    frames.sort();
    let rec = dir.join("rec");
    std::fs::create_dir_all(rec.join("frames")).unwrap();
    let mut times = String::from("file,time_s\n");
    for i in 0..LONG_FRAMES {
        let name = format!("frame_{i:06}.png");
        std::fs::hard_link(&frames[i % frames.len()], rec.join("frames").join(&name)).unwrap();
        times.push_str(&format!("{name},{}\n", i as f64 / 1000.0));
    }
    std::fs::write(rec.join("frames/timestamps.csv"), times).unwrap();
    std::fs::copy(rendered.join("config.toml"), rec.join("config.toml")).unwrap();
    rec
}

/// Frames of [`long_recording`].
const LONG_FRAMES: usize = 12_000;

#[test]
fn ctrl_c_keeps_the_run_and_resume_ends_it_as_if_never_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let rec = long_recording(dir.path());
    let reference = dir.path().join("reference");
    assert!(measure(&rec, &reference, &[]).status().unwrap().success());
    let out = dir.path().join("out");
    let mut child = measure(&rec, &out, &[]).spawn().unwrap();
    wait_for_checkpoint(&mut child, &out);
    // SIGINT, as Ctrl-C sends it.
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let ended = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&ended.stderr);
    if ended.status.success() {
        // The run finished before the signal reached it: nothing to resume, and no test.
        panic!("the run ended before Ctrl-C: make the recording longer ({stderr})");
    }
    assert_eq!(ended.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted after") && stderr.contains("--resume"), "{stderr}");
    assert!(!out.join("width.csv").exists(), "an interrupted run committed a set");
    // Another config or option refuses to resume, and keeps the run.
    let refused = measure(&rec, &out, &["--resume", "--overlay", "5"]).output().unwrap();
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("options differ"), "{:?}", refused);
    assert!(staged_checkpoint(&out).is_file());
    // A kill after a batch's state was saved and before its rows reached the file leaves a
    // latest state that says more rows than the file holds: the resume goes on from the one
    // before (here: the same state kept as the one before, the latest made to say more).
    let latest = staged_checkpoint(&out);
    std::fs::copy(&latest, latest.with_extension("previous.json")).unwrap();
    let mut state: serde_json::Value = serde_json::from_slice(&std::fs::read(&latest).unwrap()).unwrap();
    let bytes = state["width_bytes"].as_u64().unwrap();
    state["width_bytes"] = serde_json::json!(bytes + 1_000_000);
    std::fs::write(&latest, serde_json::to_vec(&state).unwrap()).unwrap();
    // The resumed run ends as the uninterrupted one did, byte for byte.
    let resumed = measure(&rec, &out, &["--resume"]).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let names = ["width.csv", "beads.csv"];
    assert_eq!(outputs(&out, &names), outputs(&reference, &names));
    assert!(!out.join(beadscope::io::sink::set::STAGING).exists());
    // Nothing left to resume now.
    let again = measure(&rec, &out, &["--resume"]).output().unwrap();
    assert_eq!(again.status.code(), Some(2), "{}", String::from_utf8_lossy(&again.stderr));
}

#[test]
fn a_killed_placed_run_resumes_with_its_filter_and_ekf_state() {
    let dir = tempfile::tempdir().unwrap();
    let rec = crate::util::line_deposition();
    let run = |out: &Path, extra: &[&str]| {
        let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("beadscope"));
        cmd.arg("measure").arg(&rec.frames_dir).arg("--config").arg(&rec.config_path);
        cmd.arg("--joints").arg(&rec.joints_path).arg("--ekf").arg("--out").arg(out).arg("-q").args(extra);
        // Every frame drawn, on one thread: the run lasts seconds, long enough to be killed
        // after its first save; the overlays must come out the same too.
        cmd.arg("--overlay").arg("1");
        cmd.env("RAYON_NUM_THREADS", "1").stdout(Stdio::null()).stderr(Stdio::piped());
        cmd
    };
    let reference = dir.path().join("reference");
    assert!(run(&reference, &[]).status().unwrap().success());
    let out = dir.path().join("out");
    let mut child = run(&out, &[]).spawn().unwrap();
    wait_for_checkpoint(&mut child, &out);
    std::thread::sleep(Duration::from_millis(150));
    let _ = child.kill();
    let killed = child.wait().unwrap();
    assert!(!killed.success(), "the run ended before the kill");
    let resumed = run(&out, &["--resume"]).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let names = ["width.csv", "beads.csv", "placement.csv", "layer.csv", "overlay/overlay_000095.png"];
    assert_eq!(outputs(&out, &names), outputs(&reference, &names));
    let count = |d: &Path| std::fs::read_dir(d.join("overlay")).unwrap().count();
    assert_eq!(count(&out), count(&reference));
}

/// A placed layer of two beads stopped by SIGINT on its second bead: the resumed run reads the
/// first bead's centerline back from the rows kept (the saved state does not hold it) and
/// ends with the uninterrupted run's `layer.csv` (the step-over between the beads), byte for
/// byte.
#[test]
fn a_layer_stopped_on_its_second_bead_resumes_with_the_first_beads_centerline() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    synth(&rec, &["--path", "line", "--beads", "2"]);
    let run = |out: &Path, extra: &[&str]| {
        let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("beadscope"));
        cmd.arg("measure").arg(rec.join("frames")).arg("--config").arg(rec.join("config.toml"));
        cmd.arg("--joints").arg(rec.join("joints.csv")).arg("--ekf").arg("--out").arg(out).arg("-q").args(extra);
        // Every frame drawn, on one thread: about 30 ms a frame, 16 frames a batch.
        cmd.arg("--overlay").arg("1");
        cmd.env("RAYON_NUM_THREADS", "1").stdout(Stdio::null()).stderr(Stdio::piped());
        cmd
    };
    let reference = dir.path().join("reference");
    assert!(run(&reference, &[]).status().unwrap().success());
    let first_of_bead_2 = read_width(&reference.join("width.csv")).iter().position(|r| r.bead == 2).unwrap();
    let out = dir.path().join("out");
    let mut child = run(&out, &[]).spawn().unwrap();
    let partial = out.join(beadscope::io::sink::set::STAGING).join("width.csv.partial");
    let started = Instant::now();
    // Rows flushed past bead 2's first frame (the header is a line too).
    while std::fs::read_to_string(&partial).map_or(0, |t| t.lines().count()) <= first_of_bead_2 + 1 {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its second bead was reached");
        assert!(started.elapsed() < Duration::from_secs(60), "bead 2 not reached in 60 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let ended = child.wait_with_output().unwrap();
    assert_eq!(ended.status.code(), Some(130), "{}", String::from_utf8_lossy(&ended.stderr));
    let resumed = run(&out, &["--resume"]).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let names = ["width.csv", "beads.csv", "placement.csv", "layer.csv"];
    assert_eq!(outputs(&out, &names), outputs(&reference, &names));
    let layer = std::fs::read_to_string(out.join("layer.csv")).unwrap();
    assert_eq!(layer.lines().count(), 2, "one step-over row: {layer}");
}
