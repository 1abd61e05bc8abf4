//! `beadscope watch` as a child process, with frames written into its folder while it runs:
//! in order, out of order, half-written, deleted, corrupt; stopped by SIGINT or idle.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use beadscope::recording::WidthRow;

use crate::util::{read_width, synth};

/// A NIT recording (40 frames, 128×128 16-bit) rendered into `dir/rec`; its frame files.
fn recording(dir: &Path) -> Vec<PathBuf> {
    let rec = dir.join("rec");
    synth(&rec, &["--camera", "nit", "--frames", "40"]);
    let mut frames: Vec<PathBuf> = std::fs::read_dir(rec.join("frames")).unwrap().map(|e| e.unwrap().path()).collect();
    frames.sort();
    frames
}

/// A running `beadscope watch`, its stdout collected and its stderr lines forwarded.
struct Watch {
    child: Child,
    stdout: Option<JoinHandle<String>>,
    stderr_lines: mpsc::Receiver<String>,
    stderr: Vec<String>,
}

impl Watch {
    fn start(live: &Path, config: &Path, out: &Path, extra: &[&str]) -> Watch {
        let mut child = Command::new(assert_cmd::cargo::cargo_bin("beadscope"))
            .arg("watch")
            .arg(live)
            .arg("--config")
            .arg(config)
            .arg("--out")
            .arg(out)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("beadscope watch starts");
        let mut stdout = child.stdout.take().unwrap();
        let stdout = std::thread::spawn(move || {
            let mut s = String::new();
            stdout.read_to_string(&mut s).unwrap();
            s
        });
        let stderr = child.stderr.take().unwrap();
        let (tx, stderr_lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                if tx.send(line.unwrap()).is_err() {
                    break;
                }
            }
        });
        Watch { child, stdout: Some(stdout), stderr_lines, stderr: Vec::new() }
    }

    /// Waits for a stderr line containing `text`.
    fn wait_for_stderr(&mut self, text: &str) {
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            if let Ok(line) = self.stderr_lines.recv_timeout(Duration::from_millis(50)) {
                let found = line.contains(text);
                self.stderr.push(line);
                if found {
                    return;
                }
            }
        }
        panic!("no `{text}` on stderr; got {:?}", self.stderr);
    }

    /// Waits for `out/width.csv` to hold `rows` rows.
    fn wait_for_rows(&mut self, out: &Path, rows: usize) {
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            let text = std::fs::read_to_string(out.join("width.csv")).unwrap_or_default();
            if text.lines().count() > rows {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.stderr.extend(self.stderr_lines.try_iter());
        panic!("width.csv did not reach {rows} rows; stderr {:?}", self.stderr);
    }

    fn interrupt(&self) {
        let ok = Command::new("kill").args(["-INT", &self.child.id().to_string()]).status().unwrap();
        assert!(ok.success());
    }

    /// Waits for the process to end (successfully); its stdout and stderr.
    fn finish(self) -> (String, String) {
        self.finish_with(0)
    }

    /// Waits for the process to end with exit code `code`; its stdout and stderr.
    fn finish_with(mut self, code: i32) -> (String, String) {
        let deadline = Instant::now() + Duration::from_secs(20);
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("watch did not stop; stderr {:?}", self.stderr);
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let stdout = self.stdout.take().unwrap().join().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        self.stderr.extend(self.stderr_lines.try_iter());
        let stderr = self.stderr.join("\n");
        assert_eq!(status.code(), Some(code), "watch ended with {status}; stderr:\n{stderr}");
        (stdout, stderr)
    }
}

/// Copies a frame into the folder under its own name.
fn put(frame: &Path, live: &Path) {
    std::fs::copy(frame, live.join(frame.file_name().unwrap())).unwrap();
}

/// Writes a frame in two halves with a pause between them, the file open all along.
fn put_slowly(frame: &Path, live: &Path, pause: Duration) {
    let bytes = std::fs::read(frame).unwrap();
    let mut file = std::fs::File::create(live.join(frame.file_name().unwrap())).unwrap();
    file.write_all(&bytes[..bytes.len() / 2]).unwrap();
    file.flush().unwrap();
    std::thread::sleep(pause);
    file.write_all(&bytes[bytes.len() / 2..]).unwrap();
}

fn names(rows: &[WidthRow]) -> Vec<String> {
    rows.iter().map(|r| r.file.clone()).collect()
}

fn reason(row: &WidthRow) -> String {
    row.reason.as_ref().map(|r| r.code()).unwrap_or_default()
}

#[test]
fn watch_measures_frames_as_they_are_written_and_stops_on_sigint() {
    let dir = tempfile::tempdir().unwrap();
    let frames = recording(dir.path());
    let (live, out) = (dir.path().join("live"), dir.path().join("out"));
    std::fs::create_dir(&live).unwrap();
    // 1. Three frames are there before the watch starts.
    for f in &frames[..3] {
        put(f, &live);
    }
    let config = dir.path().join("rec/config.toml");
    let mut watch = Watch::start(&live, &config, &out, &["--fps", "55"]);
    watch.wait_for_stderr("completion by inotify");
    // 2. In order.
    for f in &frames[3..10] {
        put(f, &live);
        std::thread::sleep(Duration::from_millis(15));
    }
    // 3. Out of order: 11 still being written when 12 is complete.
    let bytes = std::fs::read(&frames[10]).unwrap();
    let mut slow = std::fs::File::create(live.join(frames[10].file_name().unwrap())).unwrap();
    slow.write_all(&bytes[..bytes.len() / 2]).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    put(&frames[11], &live);
    std::thread::sleep(Duration::from_millis(60));
    slow.write_all(&bytes[bytes.len() / 2..]).unwrap();
    drop(slow);
    // 4. Half-written for longer than the settle time, then completed.
    put_slowly(&frames[12], &live, Duration::from_millis(400));
    // 5. Deleted while being written.
    let deleted = live.join(frames[13].file_name().unwrap());
    let mut file = std::fs::File::create(&deleted).unwrap();
    file.write_all(&std::fs::read(&frames[13]).unwrap()[..100]).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    std::fs::remove_file(&deleted).unwrap();
    drop(file);
    // 6. Corrupt: garbage, complete.
    std::fs::write(live.join(frames[14].file_name().unwrap()), b"not a png at all, just bytes").unwrap();
    for f in &frames[15..20] {
        put(f, &live);
        std::thread::sleep(Duration::from_millis(10));
    }
    watch.wait_for_rows(&out, 20);
    watch.interrupt();
    // Exit 1: two frames could not be read (their rows say why).
    let (stdout, stderr) = watch.finish_with(1);
    assert!(stderr.contains("stopped: interrupted"), "{stderr}");

    // Every frame one row, in name order, with its reason.
    let rows = read_width(&out.join("width.csv"));
    let expected: Vec<String> = frames[..20].iter().map(|f| f.file_name().unwrap().to_string_lossy().into()).collect();
    assert_eq!(names(&rows), expected);
    assert!(rows.iter().enumerate().all(|(i, r)| r.frame == i && (r.time_s - i as f64 / 55.0).abs() < 1e-12));
    assert!(reason(&rows[13]).starts_with("decode_error") && reason(&rows[13]).contains("deleted"), "{:?}", rows[13]);
    assert!(reason(&rows[14]).starts_with("decode_error"), "{:?}", rows[14]);
    for (i, r) in rows.iter().enumerate().filter(|(i, _)| ![13, 14].contains(i)) {
        assert!(r.width_mm.is_some(), "frame {i} {} not measured: {:?}", r.file, r.reason);
    }
    // The stream: the same rows with latency_ms (and the spec's alarm, empty without a spec);
    // beads.csv and latency.csv complete.
    let mut stream = csv::Reader::from_reader(stdout.as_bytes());
    let head: Vec<String> = stream.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(head[head.len() - 2..], ["latency_ms", "alarm"]);
    let streamed: Vec<csv::StringRecord> = stream.records().map(|r| r.unwrap()).collect();
    assert_eq!(streamed.len(), 20);
    assert!(streamed.iter().all(|r| r[13].parse::<f64>().is_ok_and(|ms| ms >= 0.0)));
    assert!(streamed.iter().zip(&rows).all(|(s, r)| s[1] == r.file));
    let latency = std::fs::read_to_string(out.join("latency.csv")).unwrap();
    assert_eq!(latency.lines().count(), 21);
    let beads = std::fs::read_to_string(out.join("beads.csv")).unwrap();
    assert!(beads.lines().count() >= 2, "{beads}");
    assert!(stderr.contains("latency (file complete to row written) over 20 frames: median"), "{stderr}");
}

#[test]
fn watch_gives_the_rows_measure_gives_for_the_same_frames() {
    let dir = tempfile::tempdir().unwrap();
    let frames = recording(dir.path());
    let (live, out) = (dir.path().join("live"), dir.path().join("out"));
    std::fs::create_dir(&live).unwrap();
    put(&frames[0], &live);
    let config = dir.path().join("rec/config.toml");
    let mut watch = Watch::start(&live, &config, &out, &["--fps", "55", "--idle-timeout", "1"]);
    watch.wait_for_stderr("completion by");
    for (i, f) in frames.iter().enumerate().skip(1) {
        match i {
            // Renamed into place, as camera software that writes a temporary name does.
            5 => {
                let tmp = live.join("incoming.part");
                std::fs::copy(f, &tmp).unwrap();
                std::fs::rename(&tmp, live.join(f.file_name().unwrap())).unwrap();
            }
            9 => std::fs::write(live.join(f.file_name().unwrap()), vec![0x89, b'P', b'N', b'G', 1, 2, 3]).unwrap(),
            _ => put(f, &live),
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let (_, stderr) = watch.finish_with(1);
    assert!(stderr.contains("stopped: no new frame for 1 s"), "{stderr}");
    crate::util::measure_cmd(&live, &config, &dir.path().join("measured"))
        .args(["--fps", "55", "-q"])
        .assert()
        // Exit 1: the broken frame keeps its row with the reason.
        .code(1);
    let watched = read_width(&out.join("width.csv"));
    let measured = read_width(&dir.path().join("measured/width.csv"));
    assert_eq!(watched.len(), 40);
    assert_eq!(watched, measured);
    assert!(reason(&watched[9]).starts_with("decode_error"));
    let beads = |p: &Path| std::fs::read_to_string(p.join("beads.csv")).unwrap();
    assert_eq!(beads(&out), beads(&dir.path().join("measured")));
}

#[test]
fn watch_jsonl_stream_and_polling_fallback() {
    let dir = tempfile::tempdir().unwrap();
    let frames = recording(dir.path());
    let (live, out) = (dir.path().join("live"), dir.path().join("out"));
    std::fs::create_dir(&live).unwrap();
    for f in &frames[..4] {
        put(f, &live);
    }
    let nominal_mm = 7.0;
    let spec = format!("[spec]\nwidth_nominal_mm = {nominal_mm}\nwidth_tolerance_mm = 0.3\n");
    let config = crate::util::config_with(&dir.path().join("rec/config.toml"), "spec.toml", &spec);
    let args = ["--format", "jsonl", "--poll", "--idle-timeout", "1"];
    let mut watch = Watch::start(&live, &config, &out, &args);
    watch.wait_for_stderr("completion by polling");
    for f in &frames[4..8] {
        put(f, &live);
    }
    // A pause shorter than the settle time does not make a half-written frame complete.
    put_slowly(&frames[8], &live, Duration::from_millis(50));
    let (stdout, stderr) = watch.finish();
    assert!(stderr.contains("stopped: no new frame for 1 s"), "{stderr}");
    let lines: Vec<serde_json::Value> =
        stdout.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}"))).collect();
    assert_eq!(lines.len(), 9);
    let columns = [
        "frame",
        "file",
        "time_s",
        "valid",
        "width_px",
        "width_mm",
        "center_u",
        "center_v",
        "width_filtered_mm",
        "reason",
        "bead",
        "width_u_mm",
        "center_u_px",
        "latency_ms",
        "alarm",
        "width_error_mm",
        "correction_mm",
        "correction_u_mm",
    ];
    // The correction toward C0 across the configured travel direction, from the true centre.
    let cfg = beadscope::config::Config::load(&config).unwrap();
    let ([c0_u, c0_v], phi) = (cfg.measure.c0_px, cfg.measure.travel_direction_deg.to_radians());
    let truth = crate::util::read_truth(&dir.path().join("rec/truth.csv"));
    let mut worst: f64 = 0.0;
    for (i, v) in lines.iter().enumerate() {
        match v["width_filtered_mm"].as_f64() {
            Some(f) => assert!((v["width_error_mm"].as_f64().unwrap() - (f - nominal_mm)).abs() < 1e-9, "{v}"),
            None => assert!(v["width_error_mm"].is_null(), "{v}"),
        }
        if v["valid"] == 1 {
            let scale = v["width_mm"].as_f64().unwrap() / v["width_px"].as_f64().unwrap();
            let t = &truth[i];
            let across_px = (t.center_u - c0_u) * phi.sin() - (t.center_v - c0_v) * phi.cos();
            worst = worst.max((v["correction_mm"].as_f64().unwrap() + across_px * scale).abs() / scale);
        } else {
            assert!(v["correction_mm"].is_null(), "{v}");
        }
    }
    // The centre's own accuracy on the NIT's 128×128 frames: within half a pixel.
    eprintln!("watch: correction_mm within {worst:.3} px of the true centre's offset from C0");
    assert!(worst < 0.5, "correction_mm off the truth by up to {worst} px");
    for (i, v) in lines.iter().enumerate() {
        let object = v.as_object().unwrap();
        assert_eq!(object.len(), columns.len());
        assert!(columns.iter().all(|c| object.contains_key(*c)), "{v}");
        assert_eq!(v["frame"], i);
        assert!(v["latency_ms"].as_f64().is_some_and(|ms| ms >= 0.0), "{v}");
        assert!(v["width_mm"].as_f64().is_some(), "frame {i} not measured: {v}");
    }
    // Without --fps, times are the files' write times: never going back.
    let times: Vec<f64> = lines.iter().map(|v| v["time_s"].as_f64().unwrap()).collect();
    assert!(times[0] == 0.0 && times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    assert_eq!(read_width(&out.join("width.csv")).len(), 9);
    assert!(out.join("beads.csv").is_file());
}

#[test]
fn watch_without_a_frame_ends_with_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("config.toml");
    crate::util::beadscope().arg("config").assert().success();
    let text = crate::util::beadscope().arg("config").output().unwrap().stdout;
    std::fs::write(&config, text).unwrap();
    crate::util::beadscope()
        .args(["watch", "--idle-timeout", "0.3"])
        .arg(dir.path())
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(dir.path().join("out"))
        .assert()
        .failure()
        .stderr(predicates::str::contains("no new frame for 0.3 s before a readable frame arrived"));
}

#[test]
fn watch_ends_with_complete_outputs_when_its_folder_is_removed() {
    let dir = tempfile::tempdir().unwrap();
    let frames = recording(dir.path());
    let (live, out) = (dir.path().join("live"), dir.path().join("out"));
    std::fs::create_dir(&live).unwrap();
    for f in &frames[..4] {
        put(f, &live);
    }
    let config = dir.path().join("rec/config.toml");
    let mut watch = Watch::start(&live, &config, &out, &["--fps", "10"]);
    watch.wait_for_rows(&out, 4);
    std::fs::remove_dir_all(&live).unwrap();
    let (_, stderr) = watch.finish();
    assert!(stderr.contains("stopped: folder lost: the folder was removed or moved away"), "{stderr}");
    assert_eq!(read_width(&out.join("width.csv")).len(), 4);
    assert!(out.join("beads.csv").is_file());
}

#[test]
fn watch_refuses_bad_durations_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, value) in [
        ("--idle-timeout", "1e20"),
        ("--idle-timeout", "1e19"),
        ("--idle-timeout", "NaN"),
        ("--idle-timeout", "-1"),
        ("--settle-ms", "0"),
        ("--reorder-window-ms", "18446744073709551615"),
        ("--poll-interval-ms", "0"),
        ("--fps", "inf"),
    ] {
        crate::util::beadscope()
            .arg("watch")
            .arg(dir.path())
            .args(["--config", "missing.toml", "--out"])
            .arg(dir.path().join("out"))
            .arg(format!("{flag}={value}"))
            .assert()
            .failure()
            .stderr(predicates::str::contains(flag));
    }
}

#[test]
fn watch_raises_an_alarm_the_moment_a_segment_goes_out_of_spec() {
    let dir = tempfile::tempdir().unwrap();
    let frames = recording(dir.path());
    let (live, out) = (dir.path().join("live"), dir.path().join("out"));
    std::fs::create_dir(&live).unwrap();
    // The recording's bead steps from 6.5 mm to 7.5 mm: beyond a 6.5 ± 0.4 mm band.
    let config = crate::util::config_with(
        &dir.path().join("rec/config.toml"),
        "spec.toml",
        "[spec]\nwidth_nominal_mm = 6.5\nwidth_tolerance_mm = 0.4\nmin_frames = 3\n",
    );
    let mut watch = Watch::start(&live, &config, &out, &["--format", "jsonl", "--idle-timeout", "1"]);
    watch.wait_for_stderr("watching");
    for f in &frames {
        put(f, &live);
    }
    let (stdout, stderr) = watch.finish();
    let lines: Vec<serde_json::Value> = stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let alarmed: Vec<&serde_json::Value> = lines.iter().filter(|v| !v["alarm"].is_null()).collect();
    assert_eq!(alarmed.len(), 1, "one alarm, when the wide segment starts to count: {alarmed:?}");
    assert_eq!(alarmed[0]["alarm"], "too_wide");
    let frame = alarmed[0]["frame"].as_u64().unwrap();
    assert!(stderr.contains("ALARM frame") && stderr.contains("too_wide since frame"), "{stderr}");
    // The first wide reading is three frames before the one that made the segment count; the
    // row that carries the alarm is two readings after that (the running median's lag).
    let first_wide = lines.iter().position(|v| v["width_mm"].as_f64().is_some_and(|w| w > 6.9)).unwrap() as u64;
    assert!(frame >= first_wide + 2 && frame <= first_wide + 8, "alarm at {frame}, first wide frame {first_wide}");
    let defects = std::fs::read_to_string(out.join("defects.csv")).unwrap();
    assert_eq!(defects.lines().filter(|l| l.contains("too_wide")).count(), 1, "{defects}");
    assert!(stderr.contains("spec: OUT OF SPEC"), "{stderr}");
}
