//! `beadscope plan-next` and the correction columns of `placement.csv`, end to end: a layer
//! of two straight passes rendered by `beadscope synth --path line --beads 2` (the KR90, each
//! pass 0.667 w to the left of the one before, the centerline wandering ±0.5 mm off the
//! path), measured by `measure --joints --path` with a `[spec]` nominal width of 6.5 mm.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::util::{beadscope, config_with, measure_cmd, measure_with_joints, read_placement, read_width};

/// The nominal width of the tests' `[spec]`, mm (the rendered bead's).
const NOMINAL_MM: f64 = 6.5;

/// One row of a `synth --path` truth.csv, the columns these tests use.
#[derive(serde::Deserialize)]
struct Truth {
    frame: usize,
    center_x_mm: f64,
    center_y_mm: f64,
    normal_x: f64,
    normal_y: f64,
    deviation_mm: f64,
    width_mm: f64,
    bead: usize,
}

/// One row of a planned path.
#[derive(serde::Deserialize)]
struct PathRow {
    x_mm: f64,
    y_mm: f64,
    z_mm: f64,
    distance_mm: f64,
    width_mm: f64,
    step_over_mm: f64,
}

/// The rendering, once per run of the tests: `rec/` (frames, config.toml, joints.csv,
/// path.csv, truth.csv) and `spec.toml` (the config with `[spec]`).
fn layer() -> &'static Path {
    static LAYER: OnceLock<(PathBuf, File)> = OnceLock::new();
    &LAYER
        .get_or_init(|| {
            let (dir, lock) = crate::util::shared_dir("plan-next-layer");
            let rec = dir.join("rec");
            crate::util::synth(&rec, &["--path", "line", "--beads", "2"]);
            config_with(
                &rec.join("config.toml"),
                "spec.toml",
                &format!("[spec]\nwidth_nominal_mm = {NOMINAL_MM}\nwidth_tolerance_mm = 0.3\n"),
            );
            (rec, lock)
        })
        .0
}

/// Measures the layer with its joints and path into `out`.
fn measured(out: &Path) {
    let rec = layer();
    measure_with_joints(&rec.join("frames"), &rec.join("spec.toml"), &rec.join("joints.csv"), out)
        .arg("--path")
        .arg(rec.join("path.csv"))
        .arg("-q")
        .assert()
        .success();
}

fn truth() -> Vec<Truth> {
    let mut r = csv::Reader::from_path(layer().join("truth.csv")).unwrap();
    r.deserialize().map(|t| t.unwrap()).collect()
}

fn read_path(path: &Path) -> Vec<PathRow> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>().join(","),
        "x_mm,y_mm,z_mm,distance_mm,width_mm,step_over_mm"
    );
    r.deserialize().map(|p| p.unwrap()).collect()
}

/// Distance of `(x, y)` from the polyline `line`, mm.
fn distance_from(line: &[(f64, f64)], x: f64, y: f64) -> f64 {
    line.windows(2)
        .map(|w| {
            let ((ax, ay), (bx, by)) = (w[0], w[1]);
            let (dx, dy) = (bx - ax, by - ay);
            let s = (((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            (x - ax - s * dx).hypot(y - ay - s * dy)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The plan of bead k + 1 from bead k's measurement (k = 1 towards the later bead, k = 2 away
/// from the earlier one) against the optimum from the truth, the true centerline of bead k
/// moved 0.667 × its true width along its left normal: within 0.05 mm over the path but its
/// first and last 2 mm (measured: at most 0.0054 mm, median 0.0028 to 0.0037 mm). The
/// path's points at most 0.5 mm apart, in order along the travel, on the substrate; the
/// default output joins the run's set and `measure --path` reads it back.
#[test]
fn the_next_pass_lies_on_the_optimum_from_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, out) = (layer(), dir.path().join("out"));
    measured(&out);
    let truth = truth();
    for k in 1..=2 {
        let path_csv = dir.path().join(format!("next_{k}.csv"));
        beadscope()
            .args(["plan-next"])
            .arg(&out)
            .arg("--joints")
            .arg(rec.join("joints.csv"))
            .args(["--bead", &k.to_string(), "--out"])
            .arg(&path_csv)
            .assert()
            .success()
            .stdout(predicates::str::contains("to the left"));
        let optimum: Vec<(f64, f64)> = truth
            .iter()
            .filter(|t| t.bead == k)
            .map(|t| {
                let d = 0.667 * t.width_mm;
                (t.center_x_mm + d * t.normal_x, t.center_y_mm + d * t.normal_y)
            })
            .collect();
        let path = read_path(&path_csv);
        let length = path.last().unwrap().distance_mm;
        assert!(length > 20.0, "bead {k}: a path of {length} mm");
        let mut errors: Vec<f64> = path
            .iter()
            .filter(|p| p.distance_mm >= 2.0 && p.distance_mm <= length - 2.0)
            .map(|p| distance_from(&optimum, p.x_mm, p.y_mm))
            .collect();
        errors.sort_by(f64::total_cmp);
        let (max, median) = (errors[errors.len() - 1], errors[errors.len() / 2]);
        eprintln!("bead {k} → {}: planned path off the optimum by ≤ {max:.4} mm, median {median:.4} mm", k + 1);
        assert!(max < 0.05, "bead {k}: planned path up to {max} mm off the optimum");
        for w in path.windows(2) {
            let gap = (w[1].x_mm - w[0].x_mm).hypot(w[1].y_mm - w[0].y_mm);
            assert!(gap <= 0.5 + 1e-9 && w[1].distance_mm > w[0].distance_mm, "bead {k}: a gap of {gap} mm");
        }
        for p in &path {
            assert!((p.z_mm - 500.0).abs() < 0.01, "bead {k}: z {} off the substrate", p.z_mm);
            assert!((p.width_mm - 6.5).abs() < 0.05 && (p.step_over_mm - 0.667 * p.width_mm).abs() < 1e-9);
        }
    }
    // The default: OUT/next_path.csv from the last bead, named in the run's set.
    let json = beadscope()
        .arg("plan-next")
        .arg(&out)
        .arg("--joints")
        .arg(rec.join("joints.csv"))
        .arg("--json")
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let plan: serde_json::Value = serde_json::from_slice(&json).unwrap();
    assert_eq!(plan["bead"], 2);
    assert_eq!((plan["side"].as_str(), plan["side_from"].as_str()), (Some("left"), Some("earlier_beads")));
    assert!((plan["mean_step_over_mm"].as_f64().unwrap() - 0.667 * 6.5).abs() < 0.02, "{plan}");
    assert!((plan["overlap"]["overlap_share"].as_f64().unwrap() - 12.0 / 81.0).abs() < 1e-3, "{plan}");
    let layer = &plan["layer"];
    assert!((layer["step_over_mm"].as_f64().unwrap() - 0.667 * 6.5).abs() < 0.05, "{plan}");
    assert!((layer["width_mm"].as_f64().unwrap() - (6.5 + 0.667 * 6.5)).abs() < 0.1, "{plan}");
    assert!((layer["design"]["width_after_mm"].as_f64().unwrap() - 6.5 * (1.0 + 2.0 * 0.667)).abs() < 1e-9);
    let manifest = beadscope::io::sink::set::Manifest::open(&out).unwrap();
    assert!(manifest.trusted(&out, "next_path.csv").unwrap().is_some(), "next_path.csv is not in the set");
    assert!(manifest.trusted(&out, "placement.csv").unwrap().is_some(), "the amend lost placement.csv");
    // `measure --path` reads it back.
    measure_with_joints(
        &rec.join("frames"),
        &rec.join("config.toml"),
        &rec.join("joints.csv"),
        &dir.path().join("again"),
    )
    .arg("--path")
    .arg(out.join("next_path.csv"))
    .arg("-q")
    .assert()
    .success();
}

/// `correction_mm` is minus `deviation_mm` on every placed frame and, the centerline
/// wandering ±0.5 mm, within 0.2 mm (the placement tests' tolerance) of minus the true
/// deviation; `correction_u_mm` is `center_u_mm`; `width_error_mm` is the filtered width less
/// the nominal 6.5 mm. The contract columns keep their order, the new ones follow.
#[test]
fn placement_gives_the_correction_back_onto_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    measured(&out);
    let header = std::fs::read_to_string(out.join("placement.csv")).unwrap();
    assert_eq!(
        header.lines().next().unwrap(),
        "frame,time_s,valid,x_mm,y_mm,z_mm,tcp_x_mm,tcp_y_mm,tcp_z_mm,travel_speed_mm_s,manipulability,reason,\
         deviation_mm,travel_direction_deg,est_x_mm,est_y_mm,center_u_mm,correction_mm,correction_u_mm,width_error_mm,\
         correction_tool_x_mm,correction_tool_y_mm"
    );
    let (rows, width, truth) =
        (read_placement(&out.join("placement.csv")), read_width(&out.join("width.csv")), truth());
    let (mut worst, mut widest, mut placed) = (0.0f64, 0.0f64, 0);
    for ((row, w), t) in rows.iter().zip(&width).zip(&truth) {
        assert_eq!((row.frame, w.frame, t.frame), (row.frame, row.frame, row.frame));
        match w.width_filtered_mm {
            Some(f) => assert!((row.width_error_mm.unwrap() - (f - NOMINAL_MM)).abs() < 1e-12, "frame {}", row.frame),
            None => assert_eq!(row.width_error_mm, None),
        }
        if row.valid != 1 {
            assert_eq!(row.correction_mm, None);
            continue;
        }
        placed += 1;
        let c = row.correction_mm.unwrap();
        assert_eq!(c, -row.deviation_mm.unwrap());
        assert_eq!(row.correction_u_mm, row.center_u_mm);
        assert!(row.correction_u_mm.is_some_and(|u| u > 0.0 && u < 0.05));
        // In the tool's axes: the torch is turned 20° off the path, so the correction across
        // the path lies 70° from the tool's x axis, its length kept.
        let (x, y) = (row.correction_tool_x_mm.unwrap(), row.correction_tool_y_mm.unwrap());
        assert!((x.hypot(y) - c.abs()).abs() < 1e-9, "frame {}: ({x}, {y}) for {c}", row.frame);
        if c.abs() > 0.05 {
            assert!(
                (x.abs() / c.abs() - 70f64.to_radians().cos()).abs() < 0.01,
                "frame {}: ({x}, {y}) for {c}",
                row.frame
            );
        }
        worst = worst.max((c + t.deviation_mm).abs());
        widest = widest.max(t.deviation_mm.abs());
    }
    eprintln!(
        "{placed} placed frames: correction_mm within {worst:.4} mm of −(true deviation), which reaches {widest:.3} mm"
    );
    assert!(placed > 40 && widest > 0.3, "{placed} frames, deviation up to {widest}");
    assert!(worst < 0.2, "correction off −(true deviation) by up to {worst} mm");
}

/// A run without `placement.csv`, a bead that is not in the run, bead 0 and a missing joint
/// log: exit 2 before any output, the message naming what is wrong.
#[test]
fn plan_next_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let rec = layer();
    let plan = |out: &Path, extra: &[&str]| {
        beadscope().arg("plan-next").arg(out).arg("--joints").arg(rec.join("joints.csv")).args(extra).assert()
    };
    let unplaced = dir.path().join("unplaced");
    measure_cmd(&rec.join("frames"), &rec.join("config.toml"), &unplaced).arg("-q").assert().success();
    plan(&unplaced, &[]).code(2).stderr(predicates::str::contains("placement.csv"));
    assert!(!unplaced.join("next_path.csv").exists());
    let out = dir.path().join("out");
    measured(&out);
    plan(&out, &["--bead", "7"]).code(2).stderr(predicates::str::contains("bead 7 is not in the run"));
    plan(&out, &["--bead", "0"]).code(2).stderr(predicates::str::contains("--bead 0"));
    beadscope()
        .arg("plan-next")
        .arg(&out)
        .arg("--joints")
        .arg(dir.path().join("missing.csv"))
        .assert()
        .code(2)
        .stderr(predicates::str::contains("missing.csv"));
    assert!(!out.join("next_path.csv").exists());
    // --out onto a file of the run's set is refused, however the path is written.
    let width = std::fs::read(out.join("width.csv")).unwrap();
    for target in [out.join("width.csv"), out.join(".").join("placement.csv")] {
        let target = target.to_string_lossy().into_owned();
        plan(&out, &["--out", &target]).code(2).stderr(predicates::str::contains("a file of the run's set"));
    }
    assert_eq!(std::fs::read(out.join("width.csv")).unwrap(), width);
}
