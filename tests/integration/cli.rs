//! The command line through the real binary: contracts (columns, files) and bad input.

use std::path::Path;

use predicates::str::contains;

use super::util::{beadscope, measure, read_truth, read_width, synth};

/// The width columns, then the `bead` column of layer recordings.
const HEADER: &str =
    "frame,file,time_s,valid,width_px,width_mm,center_u,center_v,width_filtered_mm,reason,bead,width_u_mm,center_u_px";

fn nit(dir: &Path, frames: &str) {
    synth(dir, &["--camera", "nit", "--frames", frames, "--seed", "5"]);
}

#[test]
fn width_csv_has_the_contract_columns_and_one_row_per_frame() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "30");
    measure(tmp.path(), &[])
        .success()
        .stdout(contains("30 frames"))
        .stdout(contains("first half"))
        .stdout(contains("second half"));
    let text = std::fs::read_to_string(tmp.path().join("out/width.csv")).unwrap();
    assert_eq!(text.lines().next().unwrap(), HEADER);
    let rows = read_width(&tmp.path().join("out/width.csv"));
    assert_eq!(rows.len(), 30);
    let truth = read_truth(&tmp.path().join("truth.csv"));
    for (i, (r, t)) in rows.iter().zip(&truth).enumerate() {
        assert_eq!(r.frame, i);
        assert_eq!(r.file, t.file);
        // Times come from the timestamps.csv synth writes beside the frames.
        assert!((r.time_s - t.time_s).abs() < 1e-12);
        if r.valid == 0 {
            assert!(r.reason.is_some(), "invalid row without a reason: {r:?}");
        }
        // A measured frame has its uncertainties, positive and finite; an unmeasured one none.
        let measured = r.width_mm.is_some();
        assert_eq!(r.width_u_mm.is_some_and(|u| u > 0.0 && u.is_finite()), measured, "{r:?}");
        assert_eq!(r.center_u_px.is_some_and(|u| u > 0.0 && u.is_finite()), measured, "{r:?}");
    }
    assert!(!tmp.path().join("out/width.csv.partial").exists());
}

#[test]
fn fps_flag_overrides_timestamps() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "5");
    measure(tmp.path(), &["--fps", "20", "-q"]).success();
    let rows = read_width(&tmp.path().join("out/width.csv"));
    assert!((rows[4].time_s - 0.2).abs() < 1e-12);
}

#[test]
fn corrupt_frame_keeps_its_row_and_the_run_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "12");
    let victim = tmp.path().join("frames/frame_000005.png");
    let bytes = std::fs::read(&victim).unwrap();
    std::fs::write(&victim, &bytes[..bytes.len() / 3]).unwrap();
    // Exit 1: a frame could not be read (its row says why), the others are measured.
    measure(tmp.path(), &["-q"]).code(1).stderr(contains("1 of 12 frames"));
    let rows = read_width(&tmp.path().join("out/width.csv"));
    assert_eq!(rows.len(), 12);
    assert_eq!(rows[5].valid, 0);
    assert!(matches!(rows[5].reason, Some(beadscope::vision::Reason::DecodeError(_))), "{:?}", rows[5]);
    assert!(rows[5].width_px.is_none());
    // The rest are measured and valid (the warm-up's first readings too, once they agree).
    assert!(rows.iter().filter(|r| r.valid == 1).count() >= 10);
}

#[test]
fn missing_and_empty_folders_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "2");
    let cfg = tmp.path().join("config.toml");
    beadscope()
        .args(["measure", "/no/such/folder", "--config"])
        .arg(&cfg)
        .args(["--out"])
        .arg(tmp.path().join("o"))
        .assert()
        .code(2)
        .stderr(contains("/no/such/folder"));
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "x").unwrap();
    beadscope()
        .arg("measure")
        .arg(&empty)
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(tmp.path().join("o"))
        .assert()
        .code(2)
        .stderr(contains("holds no .png"))
        .stderr(contains("empty"));
}

#[test]
fn frames_of_different_sizes_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "3");
    image::GrayImage::new(64, 48).save(tmp.path().join("frames/frame_000003.png")).unwrap();
    measure(tmp.path(), &[]).code(2).stderr(contains("no time for frame frame_000003.png"));
    // A frame of another size keeps its row with the reason; the others are measured.
    measure(tmp.path(), &["--fps", "10"]).code(1).stderr(contains("1 of 4 frames"));
    let rows = read_width(&tmp.path().join("out/width.csv"));
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[3].file, "frame_000003.png");
    assert!(matches!(&rows[3].reason, Some(beadscope::vision::Reason::SizeMismatch { .. })), "{:?}", rows[3]);
    assert!(rows[..3]
        .iter()
        .all(|r| r.reason.as_ref().is_none_or(|x| !matches!(x, beadscope::vision::Reason::SizeMismatch { .. }))));
}

#[test]
fn roi_and_c0_outside_the_frame_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "2");
    let cfg = tmp.path().join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, text.replace("x = 16", "x = 100")).unwrap();
    measure(tmp.path(), &[]).code(2).stderr(contains("[roi] x = 100")).stderr(contains("128×128"));
    std::fs::write(&cfg, text.replace("c0_px = [64.0, 60.0]", "c0_px = [5.0, 60.0]")).unwrap();
    measure(tmp.path(), &[]).code(2).stderr(contains("c0_px = [5, 60]")).stderr(contains("outside the ROI"));
}

#[test]
fn bad_config_keys_and_types_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "2");
    let cfg = tmp.path().join("config.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&cfg, format!("{text}\n[hough]\nvote_treshold = 5\n")).unwrap();
    measure(tmp.path(), &[]).code(2).stderr(contains("vote_treshold")).stderr(contains("config.toml"));
    std::fs::write(&cfg, text.replace("distance_mm = 285.0", "distance_mm = \"far\"")).unwrap();
    measure(tmp.path(), &[]).code(2).stderr(contains("distance_mm"));
    std::fs::write(&cfg, format!("{text}\n[gaussian]\nkernel_size = 4\n")).unwrap();
    measure(tmp.path(), &[]).code(2).stderr(contains("gaussian.kernel_size"));
}

#[test]
fn bad_timestamps_row_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "3");
    std::fs::write(
        tmp.path().join("frames/timestamps.csv"),
        "file,time_s\nframe_000000.png,0.0\nframe_000001.png,soon\nframe_000002.png,0.04\n",
    )
    .unwrap();
    measure(tmp.path(), &[]).code(2).stderr(contains("timestamps.csv, row 3")).stderr(contains("soon"));
}

#[test]
fn overlay_writes_every_nth_frame() {
    let tmp = tempfile::tempdir().unwrap();
    nit(tmp.path(), "11");
    measure(tmp.path(), &["--overlay", "5", "-q"]).success();
    let mut names: Vec<String> = std::fs::read_dir(tmp.path().join("out/overlay"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["overlay_000000.png", "overlay_000005.png", "overlay_000010.png"]);
    let img = image::open(tmp.path().join("out/overlay/overlay_000005.png")).unwrap();
    assert_eq!((img.width(), img.height()), (128, 128));
}

#[test]
fn config_command_prints_a_config_that_parses() {
    let out = beadscope().arg("config").assert().success().get_output().stdout.clone();
    let text = String::from_utf8(out).unwrap();
    let cfg = beadscope::config::Config::parse(&text, Path::new("printed")).unwrap();
    assert_eq!(cfg, beadscope::config::Config::default());
    assert!(text.contains("# "), "printed config has no comments");
}

#[test]
fn demo_runs_and_reports_accuracy() {
    let tmp = tempfile::tempdir().unwrap();
    beadscope()
        .args(["demo", "--camera", "nit", "--frames", "40", "--out"])
        .arg(tmp.path())
        .assert()
        .success()
        .stdout(contains("median"))
        .stdout(contains("95th percentile"));
}
