//! `beadscope geometry` and `beadscope compare` through the binary.

use beadscope::vision::previous_bead::BeadSide;

use crate::util::beadscope;

#[test]
fn geometry_prints_the_chapter_3_models() {
    let out = beadscope()
        .args(["geometry", "--wfs-m-min", "6", "--ts-mm-s", "6", "--wire-mm", "1.2", "--width-mm", "7.0"])
        .assert()
        .success();
    let v: serde_json::Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
    let a = v["deposited_area_mm2"].as_f64().unwrap();
    assert!((a - std::f64::consts::PI * 100.0 * 1.44 / 24.0).abs() < 1e-9, "eq. 3.11: {a}");
    // Parabola h = 3A/2w, cosine πA/2w; every model's area is the deposited one.
    assert!((v["models"]["parabola"]["height_mm"].as_f64().unwrap() - 1.5 * a / 7.0).abs() < 1e-9);
    assert!((v["models"]["cosine"]["height_mm"].as_f64().unwrap() - std::f64::consts::PI * a / 14.0).abs() < 1e-9);
    for m in ["parabola", "cosine", "arc"] {
        assert!((v["models"][m]["area_mm2"].as_f64().unwrap() - a).abs() < 1e-6, "{m}");
        let lambda = v["models"][m]["lambda"].as_f64().unwrap();
        assert!((lambda - 7.0 / v["models"][m]["height_mm"].as_f64().unwrap()).abs() < 1e-12);
    }
    assert!((v["step_over_mm"]["flat_overlapping"].as_f64().unwrap() - 0.667 * 7.0).abs() < 1e-12);
    assert!((v["step_over_mm"]["tangent_overlapping"].as_f64().unwrap() - 0.738 * 7.0).abs() < 1e-12);

    // A measured cosine profile: the cosine model's error is near zero, the others' are not.
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("x_mm,y_mm\n");
    for i in 0..=300 {
        let x = -4.0 + 8.0 * i as f64 / 300.0;
        let y = if x.abs() <= 3.5 { 2.0 * (std::f64::consts::PI * x / 7.0).cos() } else { 0.0 };
        text.push_str(&format!("{x},{y}\n"));
    }
    let profile = dir.path().join("profile.csv");
    std::fs::write(&profile, text).unwrap();
    let out = beadscope()
        .args(["geometry", "--wfs-m-min", "6", "--ts-mm-s", "6", "--wire-mm", "1.2", "--profile"])
        .arg(&profile)
        .assert()
        .success();
    let v: serde_json::Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
    let p = &v["profile"];
    assert!((p["height_mm"].as_f64().unwrap() - 2.0).abs() < 1e-3);
    assert!(p["models"]["cosine"]["error_pct"].as_f64().unwrap() < 1.0);
    assert!(p["models"]["parabola"]["error_pct"].as_f64().unwrap() > 3.0);
    beadscope()
        .args(["geometry", "--wfs-m-min", "0", "--ts-mm-s", "6", "--wire-mm", "1.2"])
        .assert()
        .failure()
        .stderr(predicates::str::contains("--wfs-m-min"));
}

/// The shared straight deposition ([`crate::util::line_deposition`]: 80 mm of a 6.5 mm bead,
/// 96 frames of 1280×1024) against four macrograph cuts: cut A's error within 0.02 mm (0.3 %)
/// of the 0.1 mm it is off, cut C's vision width within 0.02 mm of the 6.5 mm bead.
#[test]
fn compare_against_macrograph_cuts() {
    let dir = tempfile::tempdir().unwrap();
    let rec = crate::util::line_deposition();
    let out = dir.path().join("out");
    crate::util::measure_with_joints(&rec.frames_dir, &rec.config_path, &rec.joints_path, &out)
        .arg("-q")
        .assert()
        .success();
    // Cuts by distance along the bead and one by time; the bead is 6.5 mm wide throughout.
    let macro_csv = dir.path().join("macro.csv");
    std::fs::write(
        &macro_csv,
        "section,width_mm,distance_mm,time_s\nA,6.40,5,\nB,6.55,20,\nC,6.50,,6.0\nD,6.50,900,\n",
    )
    .unwrap();
    let width = out.join("width.csv");
    beadscope()
        .args(["compare", "--width"])
        .arg(&width)
        .arg("--macro")
        .arg(&macro_csv)
        .assert()
        // Exit 1: cut D lies beyond every frame, named on stderr; the others are compared.
        .code(1)
        .stderr(predicates::str::contains("cut D is not matched"))
        .stdout(predicates::str::contains("largest").and(predicates::str::contains("without valid frames")));
    let mut r = csv::Reader::from_path(out.join("comparison.csv")).unwrap();
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>().join(","),
        "section,ref_width_mm,vision_width_mm,vision_std_mm,n_frames,error_mm,error_pct,time_s",
        "the contract columns, then the cut's time"
    );
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    let f = |row: &csv::StringRecord, i: usize| row.get(i).unwrap().parse::<f64>().unwrap();
    // A: vision ≈ 6.5 against 6.40 → +0.1 mm, +1.56 %.
    assert!((f(&rows[0], 5) - 0.1).abs() < 0.02, "{:?}", rows[0]);
    assert!((f(&rows[0], 6) - 100.0 * 0.1 / 6.4).abs() < 0.3);
    // A 2 mm window at 10 mm/s and 12 fps holds two or three frames.
    assert!((2.0..=3.0).contains(&f(&rows[0], 4)), "{:?}", rows[0]);
    assert!((f(&rows[2], 2) - 6.5).abs() < 0.02, "cut by time: {:?}", rows[2]);
    assert_eq!(rows[3].get(4), Some("0"), "beyond the bead");
    assert_eq!(rows[3].get(7), Some(""), "a cut outside the recording has no time");
    assert_eq!(rows[2].get(7), Some("6.0"), "a cut by time is plotted at its time");
    // Without placement.csv a travel speed is needed.
    let out = dir.path().join("out_without_joints");
    crate::util::measure_cmd(&rec.frames_dir, &rec.config_path, &out).arg("-q").assert().success();
    let width = out.join("width.csv");
    beadscope()
        .args(["compare", "--width"])
        .arg(&width)
        .arg("--macro")
        .arg(&macro_csv)
        .assert()
        .failure()
        .stderr(predicates::str::contains("--travel-speed-mm-s"));
    beadscope()
        .args(["compare", "--travel-speed-mm-s", "10", "--width"])
        .arg(&width)
        .arg("--macro")
        .arg(&macro_csv)
        .assert()
        .code(1)
        .stderr(predicates::str::contains("cut D is not matched"));
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "section,width\nA,6.4\n").unwrap();
    beadscope()
        .args(["compare", "--travel-speed-mm-s", "10", "--width"])
        .arg(&width)
        .arg("--macro")
        .arg(&bad)
        .assert()
        .failure()
        .stderr(predicates::str::contains("needs columns section,width_mm"));
}

use predicates::prelude::PredicateBooleanExt;

/// A NIT layer recording (128×128; splitting does not depend on the camera) of three beads of
/// 120 frames, 30 arc-off frames between them (420 frames): every arc-on frame in its bead,
/// arc-off frames unmeasured, beads.csv's columns, frames and times as the truth has them,
/// more than 90 % valid, and each bead's halves within 0.15 mm of 6.55 and 7.4 mm (the
/// generator's wire-feed step from 6.5 to 7.5 mm, ramp included).
#[test]
fn a_layer_recording_splits_into_beads() {
    use crate::util::{read_truth, read_width};
    let dir = tempfile::tempdir().unwrap();
    crate::util::synth(
        dir.path(),
        &["--camera", "nit", "--beads", "3", "--frames", "120", "--gap-frames", "30", "--seed", "2"],
    );
    let out = dir.path().join("out");
    crate::util::measure(dir.path(), &[]).success().stdout(predicates::str::contains("3 beads"));
    let truth = read_truth(&dir.path().join("truth.csv"));
    let width = read_width(&out.join("width.csv"));
    // Every frame with the arc on is in its bead; arc-off frames are never measured.
    for (t, w) in truth.iter().zip(&width) {
        if t.bead != 0 {
            assert_eq!(w.bead, t.bead, "frame {}", t.frame);
        } else {
            assert_eq!(w.valid, 0, "frame {} has the arc off", t.frame);
            assert!(w.reason == Some(beadscope::vision::Reason::ArcOff), "frame {}: {:?}", t.frame, w.reason);
        }
    }
    let mut r = csv::Reader::from_path(out.join("beads.csv")).unwrap();
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>().join(","),
        "bead,start_s,end_s,frames,valid_frac,mean_width_mm,std_width_mm,first_half_mm,second_half_mm,steady_mean_mm,\
         previous_bead_side",
        "the bead columns, then the side taken"
    );
    let beads: Vec<beadscope::layer::beads::BeadRow> = r.deserialize().map(|b| b.unwrap()).collect();
    assert_eq!(beads.len(), 3);
    for b in &beads {
        let frames: Vec<_> = truth.iter().filter(|t| t.bead == b.bead).collect();
        assert_eq!(b.frames, frames.len(), "bead {}", b.bead);
        assert!(
            (b.start_s - frames[0].time_s).abs() < 1e-9 && (b.end_s - frames[frames.len() - 1].time_s).abs() < 1e-9
        );
        assert!(b.valid_frac > 0.9, "bead {}: {}", b.bead, b.valid_frac);
        // Each bead steps from 6.5 to 7.5 mm halfway (the generator's wire-feed step).
        assert!((b.first_half_mm.unwrap() - 6.55).abs() < 0.15, "bead {}: {:?}", b.bead, b.first_half_mm);
        assert!((b.second_half_mm.unwrap() - 7.4).abs() < 0.15, "bead {}: {:?}", b.bead, b.second_half_mm);
    }
}

/// Per bead of a synth layer recording measured in `out`: (bead, median |width − truth| px over
/// its measurable frames, first frame, last frame), and the beads.csv rows.
fn bead_accuracy(
    dir: &std::path::Path,
    out: &std::path::Path,
) -> (Vec<(usize, f64)>, Vec<beadscope::layer::beads::BeadRow>) {
    use crate::util::{read_truth, read_width};
    let truth = read_truth(&dir.join("truth.csv"));
    let width = read_width(&out.join("width.csv"));
    assert_eq!(truth.len(), width.len());
    let beads: Vec<beadscope::layer::beads::BeadRow> =
        csv::Reader::from_path(out.join("beads.csv")).unwrap().deserialize().map(|b| b.unwrap()).collect();
    let count = truth.iter().map(|t| t.bead).max().unwrap();
    assert_eq!(beads.len(), count, "one beads.csv row per bead");
    let mut medians = Vec::new();
    for b in 1..=count {
        let frames: Vec<usize> = truth.iter().filter(|t| t.bead == b).map(|t| t.frame).collect();
        // Split at the right frames: ±3 frames of the truth's first and last arc-on frame.
        let row = &beads[b - 1];
        let first = width.iter().position(|w| (w.time_s - row.start_s).abs() < 1e-9).unwrap();
        let last = width.iter().position(|w| (w.time_s - row.end_s).abs() < 1e-9).unwrap();
        assert!(first.abs_diff(frames[0]) <= 3, "bead {b} starts at frame {first}, truth {}", frames[0]);
        assert!(last.abs_diff(*frames.last().unwrap()) <= 3, "bead {b} ends at frame {last}");
        let mut errors: Vec<f64> = frames
            .iter()
            .filter(|&&f| truth[f].measurable == 1)
            .filter_map(|&f| width[f].width_px.map(|w| (w - truth[f].width_px).abs()))
            .collect();
        assert!(
            errors.len() * 10 >= frames.len() * 8,
            "bead {b}: {} of {} frames measured",
            errors.len(),
            frames.len()
        );
        errors.sort_by(f64::total_cmp);
        medians.push((b, errors[errors.len() / 2]));
        // `auto` decides the earlier bead's side as the truth has it, on every bead (the first W1).
        assert_eq!(BeadSide::code_or_none(row.previous_bead_side), truth[frames[0]].previous_side, "bead {b}");
    }
    (medians, beads)
}

/// The layer targets on synth layers: each bead's width within 0.5 px (median |error|) of
/// the truth, beads split within ±3 frames, `auto` right on every bead (the first W1). A pad
/// of two layers of five beads (NIT, earlier beads on the left; 10 beads of 60 frames, 20
/// arc-off frames between them: 780 frames) and a layer of four (Xiris 1280×1024, on the
/// right; 4 beads of 40 frames, 220 frames), at step-over 0.667 w with the W2 contrast; the
/// same frames measured W1 only read more than half the W2 frames over 1.3 × too wide.
#[test]
fn layers_and_a_pad_measure_each_beads_own_width() {
    for (camera, beads, layers, frames, side) in [("nit", "5", "2", "60", "left"), ("xiris", "4", "1", "40", "right")] {
        let dir = tempfile::tempdir().unwrap();
        let args = ["--camera", camera, "--beads", beads, "--layers", layers, "--frames", frames, "--gap-frames", "20"];
        crate::util::synth(dir.path(), &[&args[..], &["--previous-side", side, "--seed", "11"]].concat());
        let out = crate::util::synth_measured(dir.path());
        let (medians, _) = bead_accuracy(dir.path(), &out);
        eprintln!("{camera}: median |width error| per bead, px: {medians:.3?}");
        for (b, m) in &medians {
            assert!(*m <= 0.5, "{camera} bead {b}: median |error| {m:.3} px (tolerance 0.5 px)");
        }
        // The dissertation's pipeline alone (every bead W1) reads the earlier bead's far edge.
        let none = crate::util::config_with(
            &dir.path().join("config.toml"),
            "none.toml",
            "[layer]\nprevious_bead_side = \"none\"\n",
        );
        let out_none = dir.path().join("out_none");
        crate::util::measure_cmd(&dir.path().join("frames"), &none, &out_none).arg("-q").assert().success();
        let truth = crate::util::read_truth(&dir.path().join("truth.csv"));
        let width = crate::util::read_width(&out_none.join("width.csv"));
        let wide = truth
            .iter()
            .zip(&width)
            .filter(|(t, w)| t.previous_side != "none" && t.measurable == 1 && w.width_px.is_some())
            .filter(|(t, w)| w.width_px.unwrap() > 1.3 * t.width_px)
            .count();
        let w2_frames = truth.iter().filter(|t| t.previous_side != "none").count();
        assert!(wide * 2 > w2_frames, "{camera}: W1 alone read {wide} of {w2_frames} W2 frames wide");
    }
}

/// A layer of three straight 50 mm passes deposited by the KR90 ([`layer`](beadscope::synth::deposition::DepositionParams::layer):
/// 204 ray-cast frames of 1280×1024 at 12 frames/s, joint log), each pass 0.667 w to the left
/// of the one before, 1 s of arc-off return move between them:
/// beads split at the right frames by brightness and, with the arc's brightness ignored
/// (`arc_on_level = 0`), by the TCP motion alone; `auto` finds the earlier bead on the right;
/// each bead within 0.5 px median of the truth; `layer.csv` measures the step-over to
/// 0.05 mm of the deposited 4.336 mm (tolerance: a tenth of a pixel is 0.0055 mm, the bead
/// centerlines are placed to ≤ 0.0024 mm on a single bead).
#[test]
fn a_robot_layer_measures_its_step_over() {
    use beadscope::synth::deposition::{write_deposition, DepositionParams, DepositionScene};
    let dir = tempfile::tempdir().unwrap();
    let scene = DepositionScene::new(DepositionParams::layer(3)).unwrap();
    let rec = write_deposition(&scene, dir.path()).unwrap();
    let step_mm = scene.params.step_over_mm;
    assert!((step_mm - 0.667 * 6.5).abs() < 1e-12);
    let motion_only = crate::util::config_with(&rec.config_path, "motion.toml", "[layer]\narc_on_level = 0.0\n");
    for (config, name) in [(&rec.config_path, "out"), (&motion_only, "out_motion")] {
        let out = dir.path().join(name);
        crate::util::measure_with_joints(&rec.frames_dir, config, &rec.joints_path, &out)
            .arg("--path")
            .arg(&rec.path_path)
            .arg("-q")
            .assert()
            .success();
        let width = crate::util::read_width(&out.join("width.csv"));
        let beads: Vec<beadscope::layer::beads::BeadRow> =
            csv::Reader::from_path(out.join("beads.csv")).unwrap().deserialize().map(|b| b.unwrap()).collect();
        assert_eq!(beads.len(), 3, "{name}");
        let gsd = 285.0 * 6.8e-3 / 35.0;
        for b in 1..=3 {
            let frames: Vec<usize> = rec.truth.iter().filter(|t| t.bead == b).map(|t| t.frame).collect();
            let measured: Vec<usize> = width.iter().filter(|w| w.bead == b).map(|w| w.frame).collect();
            assert!(measured[0].abs_diff(frames[0]) <= 3, "{name} bead {b} starts at {}", measured[0]);
            let (last, truth_last) = (*measured.last().unwrap(), *frames.last().unwrap());
            assert!(last.abs_diff(truth_last) <= 3, "{name} bead {b} ends at {last}, truth {truth_last}");
            let mut errors: Vec<f64> = frames
                .iter()
                .filter(|&&f| rec.truth[f].measurable == 1)
                .filter_map(|&f| width[f].width_mm.map(|w| (w - rec.truth[f].width_mm).abs() / gsd))
                .collect();
            assert!(errors.len() >= 20, "{name} bead {b}: {} measured", errors.len());
            errors.sort_by(f64::total_cmp);
            let median = errors[errors.len() / 2];
            eprintln!("{name} bead {b}: median |width error| {median:.3} px over {} frames", errors.len());
            assert!(median <= 0.5, "{name} bead {b}: median |error| {median:.3} px");
            let side = beads[b - 1].previous_bead_side;
            assert_eq!(side, if b == 1 { None } else { Some(BeadSide::Right) }, "{name} bead {b}");
        }
        let mut r = csv::Reader::from_path(out.join("layer.csv")).unwrap();
        assert_eq!(
            r.headers().unwrap().iter().collect::<Vec<_>>().join(","),
            "bead,previous_bead,step_over_mm,step_over_std_mm,n_frames,width_mm,step_over_ratio,flat_optimum_mm,\
             tangent_optimum_mm,flat_error_mm,tangent_error_mm"
        );
        let rows: Vec<beadscope::layer::beads::LayerRow> = r.deserialize().map(|x| x.unwrap()).collect();
        assert_eq!(rows.len(), 2);
        for row in &rows {
            let step = row.step_over_mm.unwrap();
            eprintln!("{name}: step-over {} → {}: {step:.4} mm (deposited {step_mm:.4})", row.previous_bead, row.bead);
            assert!((step - step_mm).abs() < 0.05, "{name} bead {}: step-over {step} mm", row.bead);
            assert!(row.n_frames >= 20);
            assert!((row.step_over_ratio.unwrap() - 0.667).abs() < 0.01, "{row:?}");
            assert!(row.flat_error_mm.unwrap().abs() < 0.05 && row.tangent_error_mm.unwrap() < -0.3);
        }
    }
}
