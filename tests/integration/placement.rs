//! Bead placement end to end: a robot deposition rendered with its joint log
//! (`synth::deposition`), measured by the binary with `--joints`, against the truth.
//! The placement tolerances: placement error below 0.2 mm, travel speed within 1 %.

use std::path::Path;

use beadscope::kinematics::joints::JointReason;
use beadscope::kinematics::placement::{PlacementReason, PlacementRow};
use beadscope::synth::deposition::{write_deposition, DepositionOutput, DepositionParams, DepositionScene};

use crate::util::{beadscope, line_deposition, measure_with_joints, read_placement, read_width, root};

fn render(params: DepositionParams, dir: &Path) -> DepositionOutput {
    let scene = DepositionScene::new(params).expect("scene");
    write_deposition(&scene, dir).expect("written")
}

fn measure_with_path(rec: &DepositionOutput, out: &Path) {
    measure_with_joints(&rec.frames_dir, &rec.config_path, &rec.joints_path, out)
        .arg("--path")
        .arg(&rec.path_path)
        .arg("-q")
        .assert()
        .success();
}

/// Measures `rec` with its joint log and planned path into a folder of its own and checks every
/// frame against the truth: travel speed within 1 %, TCP within 0.01 mm, each measurable frame
/// valid, more than 40 of them, placement (across the bead) and deviation errors below 0.2 mm,
/// widths within 0.2 mm of the 6.5 mm bead.
fn check_deposition(name: &str, rec: &DepositionOutput) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    measure_with_path(rec, &out);
    let rows = read_placement(&out.join("placement.csv"));
    let width = read_width(&out.join("width.csv"));
    assert_eq!(rows.len(), rec.truth.len(), "{name}: one placement row per frame");
    let mut worst_lateral: f64 = 0.0;
    let mut worst_deviation: f64 = 0.0;
    let mut measurable = 0;
    for (row, truth) in rows.iter().zip(&rec.truth) {
        // Travel speed from the TCP, every frame: within 1 % of the commanded speed.
        let speed = row.travel_speed_mm_s.unwrap_or_else(|| panic!("{name} frame {}: no speed", row.frame));
        assert!((speed / truth.travel_speed_mm_s - 1.0).abs() < 0.01, "{name} frame {}: speed {speed}", row.frame);
        let tcp = [row.tcp_x_mm.unwrap(), row.tcp_y_mm.unwrap(), row.tcp_z_mm.unwrap()];
        let tcp_err =
            ((tcp[0] - truth.tcp_x_mm).powi(2) + (tcp[1] - truth.tcp_y_mm).powi(2) + (tcp[2] - truth.tcp_z_mm).powi(2))
                .sqrt();
        assert!(tcp_err < 0.01, "{name} frame {}: TCP off by {tcp_err} mm", row.frame);
        if truth.measurable == 1 {
            measurable += 1;
            assert_eq!(row.valid, 1, "{name} frame {}: measurable but {:?}", row.frame, row.reason);
        }
        if row.valid == 1 {
            // Placement error across the bead: the measured centre against the true centerline.
            let (dx, dy) = (row.x_mm.unwrap() - truth.center_x_mm, row.y_mm.unwrap() - truth.center_y_mm);
            let lateral = (dx * truth.normal_x + dy * truth.normal_y).abs();
            worst_lateral = worst_lateral.max(lateral);
            assert!((row.z_mm.unwrap() - truth.tcp_z_mm).abs() < 0.01, "on the substrate");
            let dev = (row.deviation_mm.unwrap() - truth.deviation_mm).abs();
            worst_deviation = worst_deviation.max(dev);
        }
    }
    assert!(measurable > 40, "{name}: {measurable} measurable frames");
    assert!(worst_lateral < 0.2, "{name}: placement error up to {worst_lateral} mm");
    assert!(worst_deviation < 0.2, "{name}: deviation error up to {worst_deviation} mm");
    // The width is measured along the robot's travel direction, not the config's 90°.
    for w in width.iter().filter(|w| w.valid == 1) {
        let e = (w.width_mm.unwrap() - 6.5).abs();
        assert!(e < 0.2, "{name} frame {}: width {:?}", w.frame, w.width_mm);
    }
    eprintln!("{name}: {measurable} measurable frames, placement error ≤ {worst_lateral:.4} mm, deviation error ≤ {worst_deviation:.4} mm");
}

/// The shared straight deposition ([`line_deposition`]: 80 mm, 96 frames of 1280×1024, 62
/// of them measurable), tolerances as [`check_deposition`] says.
#[test]
fn straight_deposition_is_placed_within_a_fifth_of_a_millimetre() {
    check_deposition("line", line_deposition());
}

/// [`DepositionParams::circle`]: a 105 mm arc of radius 60 mm, the torch turning with the
/// path, 126 frames of 1280×1024 (92 of them measurable); tolerances as [`check_deposition`]
/// says.
#[test]
fn circular_deposition_is_placed_within_a_fifth_of_a_millimetre() {
    let dir = tempfile::tempdir().unwrap();
    check_deposition("circle", &render(DepositionParams::circle(), dir.path()));
}

/// The shared straight deposition ([`line_deposition`], 8 s) with its joint log cut after the
/// first second.
#[test]
fn frames_outside_the_joint_log_and_bad_joint_input() {
    let dir = tempfile::tempdir().unwrap();
    let rec = line_deposition();
    // Keep only the first second of the log: later frames have no joints.
    let text = std::fs::read_to_string(&rec.joints_path).unwrap();
    let short: Vec<&str> = text.lines().take(1 + 250).collect();
    let short_path = dir.path().join("short.csv");
    std::fs::write(&short_path, short.join("\n")).unwrap();
    let out = dir.path().join("out");
    measure_with_joints(&rec.frames_dir, &rec.config_path, &short_path, &out).arg("-q").assert().success();
    let rows = read_placement(&out.join("placement.csv"));
    assert_eq!(rows.len(), rec.truth.len());
    let late: Vec<&PlacementRow> = rows.iter().filter(|r| r.time_s > 1.0).collect();
    assert!(
        !late.is_empty()
            && late.iter().all(|r| r.reason == Some(PlacementReason::Joints(JointReason::OutsideLog))
                && r.valid == 0
                && r.x_mm.is_none())
    );
    // Width rows are still measured with the configured direction.
    assert_eq!(read_width(&out.join("width.csv")).len(), rec.truth.len());

    let run = |extra: &[&str], joints: &Path| {
        measure_with_joints(&rec.frames_dir, &rec.config_path, joints, &dir.path().join("bad"))
            .args(extra)
            .assert()
            .failure()
    };
    // Unreadable file.
    let missing = dir.path().join("missing.csv");
    run(&[], &missing).stderr(predicates::str::contains("missing.csv"));
    // Fewer than six joints.
    let five = dir.path().join("five.csv");
    std::fs::write(&five, "time_s,j1,j2,j3,j4,j5\n0,1,2,3,4,5\n").unwrap();
    run(&[], &five).stderr(predicates::str::contains("5 joints, the robot has 6"));
    // A URDF without the named links.
    let urdf = root().join("fixtures/robots/kr90_r2700.urdf");
    let text = std::fs::read_to_string(&urdf).unwrap().replace("tool0", "tool_zero");
    let broken = dir.path().join("broken.urdf");
    std::fs::write(&broken, text).unwrap();
    run(&["--robot", broken.to_str().unwrap()], &rec.joints_path)
        .stderr(predicates::str::contains("no tip link `tool0`"));
    // Unknown joint names in the config.
    let mut cfg = std::fs::read_to_string(&rec.config_path).unwrap();
    cfg = cfg.replace("unit = \"deg\"", "unit = \"deg\"\nnames = [\"a1\", \"a2\", \"a3\", \"a4\", \"a5\", \"a9\"]");
    let cfg_path = dir.path().join("names.toml");
    std::fs::write(&cfg_path, cfg).unwrap();
    measure_with_joints(&rec.frames_dir, &cfg_path, &rec.joints_path, &dir.path().join("bad2"))
        .assert()
        .failure()
        .stderr(predicates::str::contains("a9"));
}

#[test]
fn both_joint_log_layouts_parse_to_the_same_joints() {
    use beadscope::kinematics::joints::{JointLayout, JointLog, JointParams, JointUnit};
    let dir = root().join("fixtures/joints");
    let plain = JointLog::read(
        &dir.join("plain_deg.csv"),
        &JointParams { unit: Some(JointUnit::Deg), ..JointParams::default() },
        6,
    )
    .unwrap();
    let names: Vec<String> = (1..=6).map(|k| format!("joint_a{k}")).collect();
    let ros =
        JointLog::read(&dir.join("joint_states_rostopic.csv"), &JointParams { names, ..JointParams::default() }, 6)
            .unwrap();
    assert_eq!((plain.layout, ros.layout), (JointLayout::Plain, JointLayout::Rostopic));
    for k in 0..40 {
        let t = k as f64 * 0.005;
        let (a, b) = (plain.at(t).unwrap(), ros.at(t).unwrap());
        for (x, y) in a.iter().zip(&b) {
            // The plain fixture rounds degrees to 1e-6, the rostopic one radians to 1e-9.
            assert!((x - y).abs() < 1e-7, "t {t}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn fk_prints_the_tool0_pose_as_json() {
    let out = beadscope().args(["fk", "--robot", "kr90_r2700", "--joints-deg", "0,-90,90,0,0,0"]).assert().success();
    let v: serde_json::Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
    let m = &v["matrix_mm"];
    assert!((m[0][3].as_f64().unwrap() - 1765.0).abs() < 0.01);
    assert!((m[2][3].as_f64().unwrap() - 1784.0).abs() < 0.01);
    assert!((m[0][2].as_f64().unwrap() - 1.0).abs() < 1e-9, "tool0 z along base +x");
    assert!(v["manipulability"].as_f64().unwrap() >= 0.0);
    // The URDF route gives the same matrix.
    let urdf = root().join("fixtures/robots/kr90_r2700.urdf");
    let out2 = beadscope()
        .args(["fk", "--robot", urdf.to_str().unwrap(), "--joints-deg", "0,-90,90,0,0,0"])
        .assert()
        .success();
    let v2: serde_json::Value = serde_json::from_slice(&out2.get_output().stdout).unwrap();
    for r in 0..4 {
        for c in 0..4 {
            let (a, b) = (v["matrix_mm"][r][c].as_f64().unwrap(), v2["matrix_mm"][r][c].as_f64().unwrap());
            assert!((a - b).abs() < 1e-6, "[{r}][{c}] {a} vs {b}");
        }
    }
    beadscope()
        .args(["fk", "--robot", "kr16", "--joints-deg", "0,0,0,0,0,0"])
        .assert()
        .failure()
        .stderr(predicates::str::contains("unknown robot `kr16`"));
}

/// The straight deposition with the camera tilted 15° about its image rows: 80 mm, 96 frames
/// of 1280×1024; tolerances as [`check_deposition`] says.
#[test]
fn tilted_camera_places_through_the_substrate_plane() {
    let mut params = DepositionParams::line();
    params.camera_tilt_deg = 15.0;
    let dir = tempfile::tempdir().unwrap();
    check_deposition("tilted line", &render(params, dir.path()));
}

#[test]
fn a_run_placed_through_a_urdf_stamps_the_file() {
    let rec = line_deposition();
    let dir = tempfile::tempdir().unwrap();
    let urdf = dir.path().join("arm.urdf");
    std::fs::copy(root().join("fixtures/robots/kr90_r2700.urdf"), &urdf).unwrap();
    let out = dir.path().join("out");
    measure_with_joints(&rec.frames_dir, &rec.config_path, &rec.joints_path, &out)
        .args(["--robot", urdf.to_str().unwrap(), "-q"])
        .assert()
        .success();
    let run: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    let inputs = run["inputs"].as_array().unwrap();
    let stamp = inputs.iter().find(|i| i["role"] == "urdf").unwrap_or_else(|| panic!("no urdf among {inputs:?}"));
    assert_eq!(stamp["bytes"].as_u64(), Some(std::fs::metadata(&urdf).unwrap().len()));
    assert!(stamp["path"].as_str().unwrap().ends_with("arm.urdf"), "{stamp}");
}
