//! Video input: recordings rendered by `beadscope synth`, encoded by the `ffmpeg` program, and
//! measured straight from the file against the frame folder they were made from; bad streams,
//! a missing ffmpeg, and the child process's end.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use crate::util::{beadscope, measure_cmd, read_width, synth};
use beadscope::recording::WidthRow;

/// Runs `ffmpeg -y ARGS` quietly; panics with its stderr when it fails.
fn ffmpeg(args: &[&str]) {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg on the PATH (apt-get install ffmpeg)");
    assert!(out.status.success(), "ffmpeg {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A NIT recording (128×128, 16-bit) and an 8-bit Xiris one (1280×1024), rendered once for
/// every test here, with the videos made from them.
struct Recordings {
    _dir: tempfile::TempDir,
    nit: PathBuf,
    xiris: PathBuf,
}

const NIT_FRAMES: usize = 30;
const XIRIS_FRAMES: usize = 6;
/// The synthetic cameras' frame rate, frames/s.
const SYNTH_FPS: &str = "55";

fn recordings() -> &'static Recordings {
    static R: OnceLock<Recordings> = OnceLock::new();
    R.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let nit = dir.path().join("nit");
        let xiris = dir.path().join("xiris");
        synth(&nit, &["--camera", "nit", "--frames", &NIT_FRAMES.to_string()]);
        synth(&xiris, &["--camera", "xiris", "--frames", &XIRIS_FRAMES.to_string()]);
        Recordings { _dir: dir, nit, xiris }
    })
}

/// Encodes `rec`'s frames at the synthetic rate with FFV1 (lossless) into `out`.
fn ffv1(rec: &Path, pix_fmt: &str, out: &Path) {
    let pattern = rec.join("frames/frame_%06d.png");
    ffmpeg(&["-framerate", SYNTH_FPS, "-i", s(&pattern), "-c:v", "ffv1", "-pix_fmt", pix_fmt, s(out)]);
}

/// Measures `input` with `rec`'s config into `out`; returns the rows.
fn measured(input: &Path, rec: &Path, out: &Path, extra: &[&str]) -> Vec<WidthRow> {
    measure_cmd(input, &rec.join("config.toml"), out).arg("-q").args(extra).assert().success();
    read_width(&out.join("width.csv"))
}

/// The video's rows are the folder's: the same frames, flags, reasons and widths; times
/// within `time_tol` s.
fn assert_same_rows(folder: &[WidthRow], video: &[WidthRow], time_tol: f64) {
    assert_eq!(folder.len(), video.len(), "frame count");
    for (f, v) in folder.iter().zip(video) {
        assert_eq!(v.frame, f.frame);
        assert_eq!(v.file, format!("frame_{:06}", f.frame));
        assert_eq!((v.valid, &v.reason, v.bead), (f.valid, &f.reason, f.bead), "frame {}", f.frame);
        for (a, b) in [(f.width_mm, v.width_mm), (f.width_filtered_mm, v.width_filtered_mm), (f.center_u, v.center_u)] {
            match (a, b) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-9, "frame {}: {a} against {b}", f.frame),
                (a, b) => assert_eq!(a, b, "frame {}", f.frame),
            }
        }
        assert!((v.time_s - f.time_s).abs() <= time_tol, "frame {}: {} s against {} s", f.frame, v.time_s, f.time_s);
    }
}

#[test]
fn lossless_16_bit_video_measures_as_its_frame_folder() {
    let rec = &recordings().nit;
    let dir = tempfile::tempdir().unwrap();
    let folder = measured(&rec.join("frames"), rec, &dir.path().join("folder"), &["--fps", SYNTH_FPS]);
    assert!(folder.iter().filter(|r| r.valid == 1).count() > NIT_FRAMES / 2);
    // NUT keeps the rate's own clock (1/55 s): the times agree to the nanosecond rounding.
    let nut = dir.path().join("nit.nut");
    ffv1(rec, "gray16le", &nut);
    assert_same_rows(&folder, &measured(&nut, rec, &dir.path().join("nut"), &[]), 1e-6);
    // Matroska counts in milliseconds.
    let mkv = dir.path().join("nit.mkv");
    ffv1(rec, "gray16le", &mkv);
    assert_same_rows(&folder, &measured(&mkv, rec, &dir.path().join("mkv"), &[]), 0.5e-3);

    // Matroska does not store the frame count: inspect counts the packets.
    let out = beadscope().arg("inspect").arg(&mkv).arg("--json").output().unwrap();
    assert!(out.status.success());
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["kind"], "video");
    assert_eq!(info["codec"], "ffv1");
    assert_eq!(info["pixel_format"], "gray16le");
    assert_eq!((info["width"].as_u64(), info["height"].as_u64()), (Some(128), Some(128)));
    assert_eq!(info["frames"].as_u64(), Some(NIT_FRAMES as u64));
    assert_eq!(info["fps"].as_f64(), Some(55.0));
    assert_eq!(info["bits"].as_u64(), Some(16));
    assert!(info["container"].as_str().unwrap().contains("matroska"));
}

#[test]
fn lossless_8_bit_video_measures_as_its_frame_folder() {
    let rec = &recordings().xiris;
    let dir = tempfile::tempdir().unwrap();
    let folder = measured(&rec.join("frames"), rec, &dir.path().join("folder"), &["--fps", SYNTH_FPS]);
    let nut = dir.path().join("xiris.nut");
    ffv1(rec, "gray", &nut);
    assert_same_rows(&folder, &measured(&nut, rec, &dir.path().join("nut"), &[]), 1e-6);
    let text = beadscope().arg("inspect").arg(&nut).output().unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("ffv1 gray 1280×1024") && text.contains("measured in 8 bits"), "{text}");
}

/// A dark bead on a brighter background in an H.264 MP4 of 640×480 at 30000/1001 frames/s, as
/// a top-view camera records it: the Xiris frames cropped around the bead and negated. With
/// `setpts`, the same frames at a variable rate.
fn dark_h264(out: &Path, vfr: bool) -> PathBuf {
    let rec = &recordings().xiris;
    let mut filter = "crop=640:480:320:320,negate".to_string();
    if vfr {
        // Three frames 1001/30000 s apart, then three times as far (units of 1/30000 s; the
        // encoder keeps a clock of 1001/30000 s).
        filter.push_str(",settb=1/30000,setpts='if(lt(N,3),N*1001,3*1001+(N-3)*3003)'");
    }
    let pattern = rec.join("frames/frame_%06d.png");
    let mut args = vec!["-framerate", "30000/1001", "-i", s(&pattern), "-vf", &filter, "-c:v", "libx264"];
    args.extend(["-pix_fmt", "yuv420p", "-crf", "18", "-video_track_timescale", "30000"]);
    if vfr {
        args.extend(["-fps_mode", "passthrough"]);
    }
    args.push(s(out));
    ffmpeg(&args);
    out.to_path_buf()
}

/// The Xiris config moved to the 640×480 crop, for a dark bead.
fn dark_config(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(recordings().xiris.join("config.toml")).unwrap();
    let moved = text
        .replace("x = 400\n", "x = 80\n")
        .replace("y = 380\n", "y = 60\n")
        .replace("c0_px = [640.0, 560.0]", "c0_px = [320.0, 240.0]")
        .replace("polarity = \"bright\"", "polarity = \"dark\"");
    assert!(moved.contains("x = 80\n") && moved.contains("[320.0, 240.0]") && moved.contains("\"dark\""), "{text}");
    let path = dir.join("dark.toml");
    std::fs::write(&path, moved).unwrap();
    path
}

fn measure_dark(video: &Path, config: &Path, out: &Path, extra: &[&str]) -> Vec<WidthRow> {
    measure_cmd(video, config, out).arg("-q").args(extra).assert().success();
    read_width(&out.join("width.csv"))
}

#[test]
fn h264_mp4_of_a_dark_bead_at_the_ntsc_rate() {
    let dir = tempfile::tempdir().unwrap();
    let video = dark_h264(&dir.path().join("dark.mp4"), false);
    let config = dark_config(dir.path());
    let rows = measure_dark(&video, &config, &dir.path().join("out"), &[]);
    assert_eq!(rows.len(), XIRIS_FRAMES, "one row for every frame");
    assert!(rows.iter().filter(|r| r.valid == 1).count() >= XIRIS_FRAMES / 2, "the dark bead is measured");
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.frame, i);
        let expected = i as f64 * 1001.0 / 30000.0;
        assert!((r.time_s - expected).abs() < 1e-6, "frame {i}: {} s, the stream says {expected} s", r.time_s);
    }
    // --fps overrides the stream's clock.
    let rows = measure_dark(&video, &config, &dir.path().join("fps"), &["--fps", "10"]);
    for (i, r) in rows.iter().enumerate() {
        assert!((r.time_s - i as f64 / 10.0).abs() < 1e-12, "frame {i}: {} s", r.time_s);
    }
    let text = beadscope().arg("inspect").arg(&video).output().unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("h264 yuv420p 640×480") && text.contains(&format!("{XIRIS_FRAMES} frames at 29.970")),
        "{text}"
    );
}

#[test]
fn variable_frame_rate_times_follow_the_timestamps() {
    let dir = tempfile::tempdir().unwrap();
    let video = dark_h264(&dir.path().join("vfr.mp4"), true);
    let rows = measure_dark(&video, &dark_config(dir.path()), &dir.path().join("out"), &[]);
    assert_eq!(rows.len(), XIRIS_FRAMES);
    for (i, r) in rows.iter().enumerate() {
        let expected = if i < 3 { i as f64 * 1001.0 } else { 3.0 * 1001.0 + (i - 3) as f64 * 3003.0 } / 30000.0;
        assert!((r.time_s - expected).abs() < 1e-6, "frame {i}: {} s, its pts says {expected} s", r.time_s);
    }
}

/// `beadscope measure INPUT` with the NIT config, within `limit`; the output and whether it
/// finished.
fn measure_within(input: &Path, out: &Path, limit: Duration, path_env: Option<&Path>) -> std::process::Output {
    let mut cmd = measure_cmd(input, &recordings().nit.join("config.toml"), out);
    cmd.arg("-q").timeout(limit);
    if let Some(p) = path_env {
        cmd.env("PATH", p);
    }
    cmd.output().unwrap()
}

#[test]
fn a_text_file_named_mp4_is_refused_with_what_ffprobe_said() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("notes.mp4");
    std::fs::write(&fake, "these are not frames\n").unwrap();
    let out = measure_within(&fake, &dir.path().join("out"), Duration::from_secs(60), None);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("notes.mp4 is not a video ffmpeg can read") && err.contains("ffprobe says: "), "{err}");
    assert!(err.contains("Invalid data"), "{err}");
    let out = beadscope().arg("inspect").arg(&fake).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a video"), "inspect too");
}

#[test]
fn without_ffmpeg_the_error_says_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("nit.mkv");
    ffv1(&recordings().nit, "gray16le", &video);
    let empty = dir.path().join("no-programs");
    std::fs::create_dir(&empty).unwrap();
    let out = measure_within(&video, &dir.path().join("out"), Duration::from_secs(60), Some(&empty));
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nit.mkv") && err.contains("not on the PATH") && err.contains("apt-get install ffmpeg"),
        "{err}"
    );
}

#[test]
fn truncated_videos_give_rows_or_a_clear_error_never_a_panic_or_a_hang() {
    let dir = tempfile::tempdir().unwrap();
    let rec = &recordings().nit;
    let mkv = dir.path().join("nit.mkv");
    ffv1(rec, "gray16le", &mkv);
    // An MP4 with its index first (faststart), so that a cut file still opens.
    let mp4 = dir.path().join("nit.mp4");
    let pattern = rec.join("frames/frame_%06d.png");
    ffmpeg(
        &["-framerate", SYNTH_FPS, "-i", s(&pattern), "-c:v", "libx264", "-pix_fmt", "yuv420p"]
            .into_iter()
            .chain(["-movflags", "+faststart", s(&mp4)])
            .collect::<Vec<_>>(),
    );
    let mut outcomes = Vec::new();
    for video in [&mkv, &mp4] {
        let bytes = std::fs::read(video).unwrap();
        for share in [0.02, 0.3, 0.7, 0.97] {
            let cut = dir.path().join(format!("cut-{share}-{}", video.file_name().unwrap().to_str().unwrap()));
            std::fs::write(&cut, &bytes[..(bytes.len() as f64 * share) as usize]).unwrap();
            let out_dir = cut.with_extension("out");
            let out = measure_within(&cut, &out_dir, Duration::from_secs(120), None);
            let err = String::from_utf8_lossy(&out.stderr).to_string();
            assert!(!err.contains("panicked"), "{}: {err}", cut.display());
            match out.status.code() {
                Some(0) => {
                    let rows = read_width(&out_dir.join("width.csv"));
                    assert!(!rows.is_empty() && rows.len() <= NIT_FRAMES, "{}: {} rows", cut.display(), rows.len());
                    assert!(rows.iter().enumerate().all(|(i, r)| r.frame == i));
                    outcomes.push(rows.len());
                }
                // 2: refused before any frame; 1: no frame decoded (the recording failed).
                Some(1 | 2) => {
                    assert!(err.contains(cut.file_name().unwrap().to_str().unwrap()), "{err}");
                    outcomes.push(0);
                }
                other => panic!("{}: ended with {other:?} (timed out or crashed): {err}", cut.display()),
            }
        }
    }
    assert!(outcomes.iter().any(|&n| n > 0), "some cut file keeps its first frames: {outcomes:?}");
}

/// A long video (the NIT frames looped to 6,000), so that ffmpeg is still decoding when
/// beadscope is stopped.
fn long_video(dir: &Path) -> PathBuf {
    let short = dir.join("nit.mkv");
    ffv1(&recordings().nit, "gray16le", &short);
    let long = dir.join("long.mkv");
    ffmpeg(&["-stream_loop", "199", "-i", s(&short), "-c", "copy", s(&long)]);
    long
}

/// Starts `beadscope measure` on `video` (in a process group of its own with `own_group`),
/// and waits until its ffmpeg child runs; returns both.
#[cfg(target_os = "linux")]
fn measuring_with_ffmpeg(video: &Path, out: &Path, own_group: bool) -> (std::process::Child, u32) {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(assert_cmd::cargo::cargo_bin("beadscope"));
    cmd.arg("measure").arg(video).arg("--config").arg(recordings().nit.join("config.toml"));
    cmd.arg("--out").arg(out).arg("-q").stdout(Stdio::null()).stderr(Stdio::null());
    if own_group {
        cmd.process_group(0);
    }
    let mut child = cmd.spawn().unwrap();
    let start = Instant::now();
    loop {
        if let Some(ffmpeg) = decoder_of(child.id(), video) {
            return (child, ffmpeg);
        }
        if start.elapsed() > Duration::from_secs(60) || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            panic!("beadscope never ran ffmpeg");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The children of every thread of `pid`.
#[cfg(target_os = "linux")]
fn children(pid: u32) -> Vec<u32> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return Vec::new() };
    tasks
        .flatten()
        .filter_map(|t| std::fs::read_to_string(t.path().join("children")).ok())
        .flat_map(|c| c.split_whitespace().filter_map(|p| p.parse().ok()).collect::<Vec<u32>>())
        .collect()
}

/// The child of `parent` that is ffmpeg decoding `video` into its pipe (not the short
/// `ffmpeg -version` before it, nor another test's ffmpeg).
#[cfg(target_os = "linux")]
fn decoder_of(parent: u32, video: &Path) -> Option<u32> {
    children(parent).into_iter().find(|pid| {
        let Ok(cmdline) = std::fs::read(format!("/proc/{pid}/cmdline")) else { return false };
        let args: Vec<String> = cmdline.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).to_string()).collect();
        args.first().is_some_and(|a| a.ends_with("ffmpeg"))
            && args.iter().any(|a| a == "pipe:1")
            && args.iter().any(|a| a.ends_with(s(video)))
    })
}

/// Whether `pid` still runs (a zombie has exited; only its parent's wait is missing).
#[cfg(target_os = "linux")]
fn running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat.rsplit_once(") ").is_some_and(|(_, rest)| !rest.starts_with('Z') && !rest.starts_with('X')),
        Err(_) => false,
    }
}

#[cfg(target_os = "linux")]
fn assert_ends_within(pid: u32, limit: Duration, what: &str) {
    let start = Instant::now();
    while running(pid) {
        assert!(start.elapsed() < limit, "{what}: ffmpeg (pid {pid}) still runs after {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(target_os = "linux")]
#[test]
fn ffmpeg_does_not_outlive_a_killed_or_interrupted_beadscope() {
    let dir = tempfile::tempdir().unwrap();
    let video = long_video(dir.path());

    // SIGKILL: beadscope cannot clean up; ffmpeg's next write into the closed pipe fails.
    let (mut child, ffmpeg) = measuring_with_ffmpeg(&video, &dir.path().join("killed"), false);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_ends_within(ffmpeg, Duration::from_secs(20), "after SIGKILL");

    // Ctrl-C: the terminal sends SIGINT to the whole process group.
    let (mut child, ffmpeg) = measuring_with_ffmpeg(&video, &dir.path().join("interrupted"), true);
    let group = format!("-{}", child.id());
    assert!(Command::new("kill").args(["-INT", "--", &group]).status().unwrap().success());
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            panic!("beadscope still runs 30 s after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_ends_within(ffmpeg, Duration::from_secs(20), "after SIGINT");
}

#[test]
fn a_source_dropped_early_reaps_its_ffmpeg() {
    use beadscope::io::source::{self, InputOptions};
    let dir = tempfile::tempdir().unwrap();
    let video = long_video(dir.path());
    let mut src = source::open(&video, &InputOptions::default()).unwrap();
    assert_eq!(src.frame_size(), (128, 128));
    assert_eq!(src.len_hint(), Some(200 * NIT_FRAMES));
    let batch = src.next_batch(10).unwrap();
    assert_eq!(batch.len(), 10);
    assert_eq!(batch[9].name, "frame_000009");
    #[cfg(target_os = "linux")]
    let ffmpeg = decoder_of(std::process::id(), &video).expect("ffmpeg decoding");
    drop(src);
    // Killed and reaped: not even a zombie is left.
    #[cfg(target_os = "linux")]
    assert!(!Path::new(&format!("/proc/{ffmpeg}")).exists(), "ffmpeg {ffmpeg} left behind");
}
