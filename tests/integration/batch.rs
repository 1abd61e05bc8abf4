//! A run's outputs as one set (`run.json`), kills at any moment, and `batch`: many
//! recordings in parallel, skipped when current, its plan run by GNU parallel.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use beadscope::io::sink::set::Manifest;

use crate::util::{beadscope, measure_cmd, read_width, synth};

/// The files of the set in `out` (after finishing an interrupted commit), name → bytes;
/// panics if a file the manifest names is missing or changed.
fn set_files(out: &Path) -> BTreeMap<String, Vec<u8>> {
    let manifest = Manifest::open(out).unwrap_or_else(|e| panic!("{}: {e}", out.display()));
    let mut files = BTreeMap::new();
    for entry in &manifest.files {
        let path = manifest.trusted(out, &entry.name).unwrap_or_else(|e| panic!("{e}")).unwrap();
        if path.is_dir() {
            let mut names: Vec<PathBuf> = std::fs::read_dir(&path).unwrap().map(|e| e.unwrap().path()).collect();
            names.sort();
            for p in names {
                let rel = format!("{}{}", entry.name, p.file_name().unwrap().to_string_lossy());
                files.insert(rel, std::fs::read(&p).unwrap());
            }
        } else {
            files.insert(entry.name.clone(), std::fs::read(&path).unwrap());
        }
    }
    files
}

/// Two small NIT recordings under `dir`: `a` (seed 1) and `b` (seed 2).
fn two_recordings(dir: &Path, frames: &str) -> (PathBuf, PathBuf) {
    let (a, b) = (dir.join("a"), dir.join("b"));
    synth(&a, &["--camera", "nit", "--frames", frames, "--seed", "1"]);
    synth(&b, &["--camera", "nit", "--frames", frames, "--seed", "2"]);
    (a, b)
}

#[test]
fn a_reused_output_folder_holds_only_the_new_run() {
    let dir = tempfile::tempdir().unwrap();
    let (a, _) = two_recordings(dir.path(), "12");
    let out = dir.path().join("out");
    // The first run: with overlays and a comparison and report added to its set.
    measure_cmd(&a.join("frames"), &a.join("config.toml"), &out).args(["-q", "--overlay", "4"]).assert().success();
    std::fs::write(dir.path().join("macro.csv"), "section,time_s,width_mm\nA,0.05,6.5\n").unwrap();
    let macro_csv = dir.path().join("macro.csv");
    beadscope()
        .args(["compare", "-q", "--travel-speed-mm-s", "10", "--macro"])
        .arg(&macro_csv)
        .arg("--width")
        .arg(out.join("width.csv"))
        .assert()
        .success();
    beadscope().args(["report", "-q"]).arg(&out).assert().success();
    let first = set_files(&out);
    assert!(first.contains_key("comparison.csv") && first.contains_key("report.html"), "{:?}", first.keys());
    assert!(first.keys().any(|k| k.starts_with("overlay/")));
    std::fs::write(out.join("mine.txt"), "the user's").unwrap();
    // The second run writes neither overlays nor a comparison: none of the first's is left.
    measure_cmd(&a.join("frames"), &a.join("config.toml"), &out).arg("-q").assert().success();
    let second = set_files(&out);
    assert_eq!(second.keys().collect::<Vec<_>>(), ["beads.csv", "width.csv"]);
    for stale in ["overlay", "comparison.csv", "report.html", "report"] {
        assert!(!out.join(stale).exists(), "{stale} of the earlier run left beside the new one");
    }
    assert!(out.join("mine.txt").exists(), "a file beadscope did not write was removed");
    let names: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    let leftover = |n: &String| n.ends_with(".partial") || (n.starts_with(".beadscope") && n != ".beadscope-lock");
    assert!(!names.iter().any(leftover), "{names:?}");
    // A reader refuses a file changed since: the manifest no longer vouches for it.
    std::fs::write(out.join("width.csv"), "frame\n").unwrap();
    let err = beadscope().args(["report", "-q"]).arg(&out).assert().failure().get_output().stderr.clone();
    let err = String::from_utf8_lossy(&err);
    assert!(err.contains("width.csv") && err.contains("changed"), "{err}");
}

#[test]
fn a_failed_run_leaves_no_partial_files_and_no_empty_folder() {
    let dir = tempfile::tempdir().unwrap();
    let (a, _) = two_recordings(dir.path(), "6");
    let out = dir.path().join("new_out");
    let joints = dir.path().join("joints.csv");
    std::fs::write(&joints, "time_s,j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0,0\nx,1,2,3,4,5,6\n").unwrap();
    measure_cmd(&a.join("frames"), &a.join("config.toml"), &out)
        .arg("--joints")
        .arg(&joints)
        .args(["--robot", "kr90_r2700", "-q"])
        .assert()
        .code(2);
    assert!(!out.exists(), "a failed run left its output folder");
}

#[test]
fn a_sigkill_at_any_moment_leaves_the_old_set_or_the_new_one() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = two_recordings(dir.path(), "150");
    // Two different sets: a with overlays of every third frame, b without.
    let run = |rec: &Path, out: &Path| {
        let mut cmd = std::process::Command::new(assert_cmd::cargo::cargo_bin("beadscope"));
        cmd.arg("measure").arg(rec.join("frames")).arg("--config").arg(rec.join("config.toml")).arg("--out").arg(out);
        cmd.arg("-q");
        if rec == a.as_path() {
            cmd.args(["--overlay", "3"]);
        }
        cmd
    };
    let reference = |rec: &Path, name: &str| {
        let out = dir.path().join(name);
        assert!(run(rec, &out).status().unwrap().success());
        set_files(&out)
    };
    let (set_a, set_b) = (reference(&a, "ref_a"), reference(&b, "ref_b"));
    assert_ne!(set_a.keys().collect::<Vec<_>>(), set_b.keys().collect::<Vec<_>>());
    let out = dir.path().join("out");
    assert!(run(&a, &out).status().unwrap().success());
    let started = std::time::Instant::now();
    assert!(run(&b, &out).status().unwrap().success());
    let full_ms = started.elapsed().as_millis().max(20) as u64;
    let mut now_a = false;
    let (mut old_seen, mut new_seen) = (0, 0);
    let mut rng = beadscope::base::rng::Rng::new(7);
    // At least 40 kills, and on until both outcomes were met (at most 200).
    let mut kills = 0;
    while kills < 40 || (old_seen == 0 || new_seen == 0) && kills < 200 {
        let i = kills;
        kills += 1;
        let (rec, new, old) = if now_a { (&b, &set_b, &set_a) } else { (&a, &set_a, &set_b) };
        let mut child = run(rec, &out).spawn().unwrap();
        // Anywhere from the start to half again the run's usual length; on a loaded machine
        // runs last longer than the one timed, so every 40 kills without a new set stretch
        // the range by that much again.
        let stretch = if new_seen == 0 { 1.5 * (1 + kills / 40) as f64 } else { 1.5 };
        let wait_ms = (rng.uniform() * stretch * full_ms as f64) as u64;
        std::thread::sleep(std::time::Duration::from_millis(wait_ms));
        let _ = child.kill();
        let _ = child.wait();
        let now = set_files(&out);
        if now == *new {
            new_seen += 1;
            now_a = !now_a;
        } else {
            assert!(now == *old, "kill {i} after {wait_ms} ms left a mix: {:?}", now.keys().collect::<Vec<_>>());
            old_seen += 1;
        }
    }
    eprintln!(
        "{kills} kills over {full_ms} ms runs: {old_seen} left the earlier set, {new_seen} the new one, none a mix"
    );
    // Both outcomes were met: the kills fell before and after the commit.
    assert!(old_seen > 0 && new_seen > 0, "old {old_seen}, new {new_seen} (run {full_ms} ms)");
}

/// A batch root: two good recordings (a frame folder, and frames in a sub-folder), one whose
/// config is broken.
fn batch_root(dir: &Path) -> PathBuf {
    let (a, b) = two_recordings(dir, "20");
    let root = dir.join("root");
    let copy_frames = |from: &Path, to: &Path| {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    };
    copy_frames(&a.join("frames"), &root.join("cell1/bead1"));
    std::fs::copy(a.join("config.toml"), root.join("cell1/bead1/beadscope.toml")).unwrap();
    copy_frames(&b.join("frames"), &root.join("cell2/frames"));
    std::fs::copy(b.join("config.toml"), root.join("cell2/beadscope.toml")).unwrap();
    copy_frames(&b.join("frames"), &root.join("cell3"));
    std::fs::write(root.join("cell3/beadscope.toml"), "[canny]\nhigh_threshold = -1\n").unwrap();
    root
}

fn read_batch(path: &Path) -> Vec<BTreeMap<String, String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    reader.deserialize().map(|r| r.unwrap()).collect()
}

#[test]
fn a_batch_measures_every_recording_and_skips_current_ones() {
    let dir = tempfile::tempdir().unwrap();
    let root = batch_root(dir.path());
    let out = dir.path().join("o");
    let run = |extra: &[&str]| {
        let output = beadscope().arg("batch").arg(&root).arg("--out").arg(&out).args(extra).output().unwrap();
        (output.status.code(), String::from_utf8_lossy(&output.stdout).into_owned())
    };
    // One failing recording: exit 1, the others measured all the same.
    let (code, stdout) = run(&["--jobs", "2"]);
    assert_eq!(code, Some(1), "{stdout}");
    let rows = read_batch(&out.join("batch.csv"));
    let by: BTreeMap<&str, &BTreeMap<String, String>> = rows.iter().map(|r| (r["recording"].as_str(), r)).collect();
    assert_eq!(by.keys().copied().collect::<Vec<_>>(), ["cell1/bead1", "cell2/frames", "cell3"]);
    for name in ["cell1/bead1", "cell2/frames"] {
        let r = by[name];
        assert_eq!((r["status"].as_str(), r["frames"].as_str(), r["input_kind"].as_str()), ("ok", "20", "folder"));
        let share: f64 = r["valid_share"].parse().unwrap();
        let mean: f64 = r["width_filtered_mean_mm"].parse().unwrap();
        assert!(share > 0.7 && (5.0..8.0).contains(&mean), "{r:?}");
        assert_eq!(read_width(&out.join(name).join("width.csv")).len(), 20);
        assert!(out.join(name).join("report.html").is_file());
    }
    assert_eq!(by["cell3"]["status"], "failed");
    assert!(by["cell3"]["error"].contains("camera"), "{:?}", by["cell3"]);
    assert!(stdout.contains("[3/3]") && stdout.contains("cell3"), "{stdout}");
    // The second run skips what is current and redoes only the failed one.
    let width = out.join("cell1/bead1/width.csv");
    let before = std::fs::metadata(&width).unwrap().modified().unwrap();
    let (code, _) = run(&[]);
    assert_eq!(code, Some(1));
    let rows = read_batch(&out.join("batch.csv"));
    let statuses: Vec<&str> = rows.iter().map(|r| r["status"].as_str()).collect();
    assert_eq!(statuses, ["skipped", "skipped", "failed"]);
    assert_eq!(rows[0]["frames"], "20");
    assert_eq!(std::fs::metadata(&width).unwrap().modified().unwrap(), before);
    // A changed input is redone; --force redoes everything.
    std::fs::write(root.join("cell3/beadscope.toml"), std::fs::read(root.join("cell2/beadscope.toml")).unwrap())
        .unwrap();
    let (code, _) = run(&[]);
    assert_eq!(code, Some(0));
    let statuses: Vec<String> = read_batch(&out.join("batch.csv")).iter().map(|r| r["status"].clone()).collect();
    assert_eq!(statuses, ["skipped", "skipped", "ok"]);
    let (code, _) = run(&["--force", "--jobs", "3"]);
    assert_eq!(code, Some(0));
    let statuses: Vec<String> = read_batch(&out.join("batch.csv")).iter().map(|r| r["status"].clone()).collect();
    assert_eq!(statuses, ["ok", "ok", "ok"]);
}

#[test]
fn a_skipped_recording_keeps_its_unread_frames_in_the_exit_code() {
    let dir = tempfile::tempdir().unwrap();
    let (a, _) = two_recordings(dir.path(), "8");
    let root = dir.path().join("root");
    std::fs::create_dir_all(root.join("r")).unwrap();
    for e in std::fs::read_dir(a.join("frames")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, root.join("r").join(p.file_name().unwrap())).unwrap();
    }
    std::fs::write(root.join("r/frame_000003.png"), b"not a png").unwrap();
    std::fs::copy(a.join("config.toml"), root.join("r/beadscope.toml")).unwrap();
    for expected in ["some_failed", "skipped"] {
        beadscope().arg("batch").arg(&root).arg("-q").assert().code(1);
        let rows = read_batch(&root.join("beadscope-out/batch.csv"));
        assert_eq!(rows[0]["status"], expected);
        assert!(rows[0]["error"].contains("could not be read"), "{:?}", rows[0]);
    }
}

#[test]
fn a_batch_without_recordings_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = beadscope().arg("batch").arg(dir.path()).assert().code(2).get_output().stderr.clone();
    assert!(String::from_utf8_lossy(&out).contains("beadscope.toml"));
    beadscope().arg("batch").arg(dir.path().join("missing")).assert().code(2);
}

/// GNU parallel, which `.ci/run` installs.
fn parallel_available() -> bool {
    let found = Command::new("parallel").arg("--version").output().is_ok_and(|o| o.status.success());
    assert!(found || std::env::var_os("BEADSCOPE_REQUIRE_BROWSER").is_none(), "GNU parallel is required here");
    found
}

#[test]
fn the_plan_run_by_gnu_parallel_gives_what_batch_gives() {
    if !parallel_available() {
        eprintln!("skipped: GNU parallel not installed (apt-get install parallel)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let root = batch_root(dir.path());
    std::fs::remove_dir_all(root.join("cell3")).unwrap();
    let (by_batch, by_parallel) = (dir.path().join("batch"), dir.path().join("parallel"));
    beadscope().arg("batch").arg(&root).arg("--out").arg(&by_batch).args(["-q"]).assert().success();
    let plan = beadscope().arg("batch").arg(&root).arg("--out").arg(&by_parallel).arg("--plan").output().unwrap();
    assert!(plan.status.success());
    let lines = String::from_utf8(plan.stdout).unwrap();
    assert_eq!(lines.lines().count(), 2, "{lines}");
    let plan_file = dir.path().join("plan.txt");
    std::fs::write(&plan_file, &lines).unwrap();
    let status = Command::new("parallel")
        .args(["--will-cite", "--halt", "now,fail=1", "-j", "2", "--arg-file"])
        .arg(&plan_file)
        .status()
        .unwrap();
    assert!(status.success());
    for name in ["cell1/bead1", "cell2/frames"] {
        for file in ["width.csv", "beads.csv"] {
            let (a, b) = (by_batch.join(name).join(file), by_parallel.join(name).join(file));
            assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "{name}/{file}");
        }
    }
    // A batch afterwards measures nothing again: it adds the reports, then skips.
    let width = by_parallel.join("cell1/bead1/width.csv");
    let measured = std::fs::metadata(&width).unwrap().modified().unwrap();
    for expected in ["ok", "skipped"] {
        beadscope().arg("batch").arg(&root).arg("--out").arg(&by_parallel).arg("-q").assert().success();
        let rows = read_batch(&by_parallel.join("batch.csv"));
        assert!(rows.iter().all(|r| r["status"] == expected), "{rows:?}");
    }
    assert_eq!(std::fs::metadata(&width).unwrap().modified().unwrap(), measured);
    assert!(by_parallel.join("cell1/bead1/report.html").is_file());
    // --json: one object per recording with its argv.
    let json = beadscope().arg("batch").arg(&root).args(["--plan", "--json"]).output().unwrap();
    let first: serde_json::Value =
        serde_json::from_str(String::from_utf8(json.stdout).unwrap().lines().next().unwrap()).unwrap();
    assert_eq!(first["recording"], "cell1/bead1");
    assert_eq!(first["argv"][1], "measure");
}
