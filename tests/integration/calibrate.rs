//! `beadscope calibrate` through the binary: a synthetic recording measured with a known scale
//! error (a `camera.distance_mm` 3 % short) and a known edge bias, five cuts from its truth,
//! the correction recovered within its stated uncertainty, written into the config and
//! applied by `measure`.
//!
//! The edge bias is induced on the reference side: each cut's width is the truth plus 0.5 px
//! at the true scale (0.0277 mm for the Xiris camera at 285 mm), as if the vision found
//! every edge a quarter pixel inside the bead's toe. To the fit this is the same as a vision
//! width 0.5 px narrow; the widths `measure` gives after calibration are then the references'
//! widths, truth + 0.5 px.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use predicates::prelude::PredicateBooleanExt;

use crate::util::{beadscope, measure_cmd, read_truth, read_width, synth};

/// The true lens-to-substrate distance of the Xiris scene, mm.
const DISTANCE_MM: f64 = 285.0;
/// The distance the measuring config says: 3 % short.
const WRONG_DISTANCE_MM: f64 = 276.45;
/// The edge bias put into the references, mm: 0.5 px at 6.8 µm, 35 mm, 285 mm.
const BIAS_MM: f64 = 0.5 * 6.8e-3 * DISTANCE_MM / 35.0;
/// Travel speed given for the cuts' window, mm/s (any: it only sizes the window).
const SPEED: &str = "10";
/// Cuts average the frames within this length, mm (five frames at 55 frames/s).
const WINDOW: &str = "1";
/// Where the cuts are, s: on the 5.5 mm and on the 8.0 mm plateau.
const CUT_TIMES_S: [f64; 5] = [0.15, 0.30, 1.45, 1.60, 1.75];

/// The recording, measured with the wrong distance; shared by the tests, read-only.
struct Measured {
    dir: PathBuf,
    /// The config with `camera.distance_mm` 3 % short.
    wrong_config: PathBuf,
    /// Its output folder.
    out: PathBuf,
}

fn measured() -> &'static Measured {
    static REC: OnceLock<(Measured, tempfile::TempDir)> = OnceLock::new();
    &REC.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        synth(
            &dir,
            &[
                "--camera",
                "xiris",
                "--frames",
                "100",
                "--seed",
                "7",
                "--width-mm",
                "5.5",
                "--step-width-mm",
                "8.0",
                "--saturation-rate",
                "0",
            ],
        );
        let text = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        let from = format!("distance_mm = {DISTANCE_MM:.1}");
        assert!(text.contains(&from), "the synth config's distance moved: {text}");
        let wrong = text.replace(&from, &format!("distance_mm = {WRONG_DISTANCE_MM} # 3 % short, on purpose"));
        let wrong_config = dir.join("wrong.toml");
        std::fs::write(&wrong_config, wrong).unwrap();
        let out = dir.join("out");
        measure_cmd(&dir.join("frames"), &wrong_config, &out).arg("-q").assert().success();
        (Measured { dir, wrong_config, out }, tmp)
    })
    .0
}

/// A cut table at [`CUT_TIMES_S`], each width the truth of the nearest frame plus `bias_mm`.
fn cuts_from_truth(rec: &Measured, name: &str, bias_mm: f64) -> PathBuf {
    let truth = read_truth(&rec.dir.join("truth.csv"));
    let mut text = String::from("section,width_mm,time_s\n");
    for (k, t) in CUT_TIMES_S.iter().enumerate() {
        let nearest = truth.iter().min_by(|a, b| (a.time_s - t).abs().total_cmp(&(b.time_s - t).abs())).unwrap();
        text.push_str(&format!("C{},{},{t}\n", k + 1, nearest.width_mm + bias_mm));
    }
    let path = rec.dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// `beadscope calibrate` on `width` with the shared window and speed.
fn calibrate(width: &Path, macro_csv: &Path, extra: &[&str]) -> assert_cmd::assert::Assert {
    beadscope()
        .arg("calibrate")
        .arg("--width")
        .arg(width)
        .arg("--macro")
        .arg(macro_csv)
        .args(["--travel-speed-mm-s", SPEED, "--window-mm", WINDOW])
        .args(extra)
        .assert()
}

/// The `[calibration]` table printed at the end of stdout.
fn printed_table(stdout: &str) -> toml::Table {
    let start = stdout.find("[calibration]").unwrap_or_else(|| panic!("no table in {stdout}"));
    let end = stdout[start..].find("\n\n").map_or(stdout.len(), |e| start + e);
    let body: String = stdout[start..end].lines().take(5).map(|l| format!("{l}\n")).collect();
    let whole: toml::Table = toml::from_str(&body).unwrap_or_else(|e| panic!("{e}: {body}"));
    whole["calibration"].as_table().cloned().unwrap_or_else(|| panic!("{body}"))
}

fn number(table: &toml::Table, key: &str) -> f64 {
    table[key].as_float().unwrap_or_else(|| panic!("{key} in {table:?}"))
}

/// The number after `label` in `text`.
fn after(text: &str, label: &str) -> f64 {
    let at = text.find(label).unwrap_or_else(|| panic!("no {label:?} in {text}")) + label.len();
    let word: String =
        text[at..].trim_start().chars().take_while(|c| c.is_ascii_digit() || "+-.".contains(*c)).collect();
    word.parse().unwrap_or_else(|e| panic!("{label:?} {word:?}: {e}"))
}

#[test]
fn recovers_a_scale_error_and_an_edge_bias_then_measure_applies_them() {
    let rec = measured();
    let cuts = cuts_from_truth(rec, "cuts.csv", BIAS_MM);
    let config = rec.dir.join("calibrated.toml");
    std::fs::copy(&rec.wrong_config, &config).unwrap();
    let before = std::fs::read_to_string(&config).unwrap();
    let out =
        calibrate(&rec.out.join("width.csv"), &cuts, &["--ref-u-mm", "0.002", "--write", config.to_str().unwrap()])
            .success()
            .get_output()
            .stdout
            .clone();
    let stdout = String::from_utf8(out).unwrap();
    // 1. Scale and offset within twice their stated uncertainty, the uncertainty useful.
    let (s_true, o_true) = (DISTANCE_MM / WRONG_DISTANCE_MM, BIAS_MM);
    let table = printed_table(&stdout);
    let (s, o, su, ou) = (
        number(&table, "scale"),
        number(&table, "offset_mm"),
        number(&table, "scale_u"),
        number(&table, "offset_u_mm"),
    );
    assert!((s - s_true).abs() <= 2.0 * su, "scale {s} ± {su}, true {s_true}\n{stdout}");
    assert!((o - o_true).abs() <= 2.0 * ou, "offset {o} ± {ou}, true {o_true}\n{stdout}");
    assert!(su > 0.0 && su <= 0.003, "u(scale) {su}: at most 0.3 %");
    assert!(ou > 0.0 && ou <= 0.015, "u(offset) {ou}: at most 0.015 mm");
    // 2. The leave-one-out error: 3 % off before, within 0.02 mm after.
    let loo = &stdout[stdout.find("leave-one-out error:").unwrap_or_else(|| panic!("{stdout}"))..];
    let loo = loo.lines().next().unwrap();
    let (before_part, after_part) = loo.split_once("after").unwrap();
    let (before_max, after_max) = (after(before_part, "max"), after(after_part, "max"));
    assert!(before_max > 0.15, "{stdout}");
    assert!(after_max <= 0.02, "leave-one-out after: {after_max}\n{stdout}");
    // 3. The config gained the table and kept the rest, comments included.
    let written = std::fs::read_to_string(&config).unwrap();
    assert!(written.starts_with(before.trim_end()), "the rest of the config is kept:\n{written}");
    assert!(written.contains("# 3 % short, on purpose"));
    let parsed: toml::Table = toml::from_str(&written).unwrap();
    assert_eq!(parsed["calibration"]["scale"].as_float(), Some(s));
    // 4. measure applies it: widths within 0.02 mm of the references' truth, said and recorded.
    let out_dir = rec.dir.join("out_calibrated");
    let measured = measure_cmd(&rec.dir.join("frames"), &config, &out_dir).assert().success();
    let summary = String::from_utf8(measured.get_output().stdout.clone()).unwrap();
    assert!(summary.contains("calibrated: scale 1.03"), "{summary}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(manifest["options"]["calibration.scale"].as_str().map(|v| v.parse::<f64>().unwrap()), Some(s));
    let truth = read_truth(&rec.dir.join("truth.csv"));
    let rows = read_width(&out_dir.join("width.csv"));
    let mut checked = 0;
    for (r, t) in rows.iter().zip(&truth) {
        // The plateaus, where the truth is the rendered width (the ramp between lags the filter).
        if r.valid == 1 && (t.width_mm == 5.5 || t.width_mm == 8.0) {
            let w = r.width_mm.unwrap();
            assert!((w - (t.width_mm + BIAS_MM)).abs() <= 0.02, "frame {}: {w} against {}", r.frame, t.width_mm);
            checked += 1;
        }
    }
    assert!(checked >= 40, "{checked} plateau frames");
    // 5. Calibrating the calibrated run fits on its uncalibrated widths: the same correction
    // (within a tenth of its uncertainty: the filter's floor on each reading's uncertainty is
    // in mm, so its weights, and the filtered widths, move a little with the scale), not a
    // second one of about 1 on top.
    let again = calibrate(&out_dir.join("width.csv"), &cuts, &["--ref-u-mm", "0.002"]).success();
    let again = String::from_utf8(again.get_output().stdout.clone()).unwrap();
    assert!(again.contains("the run was measured calibrated"), "{again}");
    let table = printed_table(&again);
    assert!((number(&table, "scale") - s).abs() <= 0.1 * su, "{again}");
    assert!((number(&table, "offset_mm") - o).abs() <= 0.1 * ou, "{again}");
}

#[test]
fn a_scale_fit_to_a_gauge_checks_the_camera_distance() {
    let rec = measured();
    // A gauge of known width: references without bias.
    let cuts = cuts_from_truth(rec, "gauge.csv", 0.0);
    let out = calibrate(&rec.out.join("width.csv"), &cuts, &["--model", "scale"]).success();
    let stdout = String::from_utf8(out.get_output().stdout.clone()).unwrap();
    let table = printed_table(&stdout);
    let (s, su) = (number(&table, "scale"), number(&table, "scale_u"));
    assert_eq!(number(&table, "offset_mm"), 0.0);
    assert!((s - DISTANCE_MM / WRONG_DISTANCE_MM).abs() <= 2.0 * su, "scale {s} ± {su}\n{stdout}");
    let hint = after(&stdout, "hint: camera.distance_mm =");
    assert!((hint - DISTANCE_MM).abs() <= (2.0 * su * WRONG_DISTANCE_MM).max(0.01), "hint {hint}\n{stdout}");
    assert!((hint - DISTANCE_MM).abs() < 1.0, "hint {hint} mm\n{stdout}");
}

#[test]
fn bad_references_are_named_with_their_file_and_row() {
    let rec = measured();
    let width = rec.out.join("width.csv");
    let write = |name: &str, text: &str| {
        let p = rec.dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let two = write("two.csv", "section,width_mm,time_s\nA,5.5,0.15\nB,8.0,1.6\n");
    calibrate(&width, &two, &[])
        .failure()
        .stderr(predicates::str::contains("two.csv").and(predicates::str::contains("needs at least 3")));
    let away = write("away.csv", "section,width_mm,time_s\nA,5.5,0.15\nB,5.5,0.3\nC,8.0,10\nD,8.0,1.6\n");
    calibrate(&width, &away, &[]).failure().stderr(
        predicates::str::contains("away.csv, row 3: cut C is not matched")
            .and(predicates::str::contains("outside the recording")),
    );
    let nan = write("nan.csv", "section,width_mm,time_s\nA,5.5,0.15\nB,NaN,0.3\nC,8.0,1.45\nD,8.0,1.6\n");
    calibrate(&width, &nan, &[])
        .failure()
        .stderr(predicates::str::contains("nan.csv").and(predicates::str::contains("row 2")));
    let zero = write("zero.csv", "section,width_mm,time_s\nA,5.5,0.15\nB,0,0.3\nC,8.0,1.45\nD,8.0,1.6\n");
    calibrate(&width, &zero, &[])
        .failure()
        .stderr(predicates::str::contains("zero.csv, row 2: cut B: width_mm 0 must be positive"));
    // Three cuts on one plateau: their vision widths differ by less than their uncertainty.
    let one_width = write("flat.csv", "section,width_mm,time_s\nA,5.5,0.15\nB,5.5,0.2\nC,5.5,0.3\n");
    calibrate(&width, &one_width, &[])
        .failure()
        .stderr(predicates::str::contains("flat.csv").and(predicates::str::contains("different widths")));
    calibrate(&width, &two, &["--ref-u-mm=-1"]).failure().stderr(predicates::str::contains("--ref-u-mm -1"));
    // A config that --write cannot edit is left as it was.
    let bad_config = write("bad.toml", "[camera\n");
    let cuts = cuts_from_truth(rec, "ok.csv", 0.0);
    calibrate(&width, &cuts, &["--write", bad_config.to_str().unwrap()])
        .failure()
        .stderr(predicates::str::contains("bad.toml"));
    assert_eq!(std::fs::read_to_string(&bad_config).unwrap(), "[camera\n");
}
