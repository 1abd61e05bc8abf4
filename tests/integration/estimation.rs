//! `beadscope ekf` and `beadscope simulate` through the binary, and `measure --ekf`.

use std::path::Path;

use beadscope::synth::deposition::{write_deposition, DepositionParams, DepositionScene, DepositionTruth};

use crate::util::{beadscope, measure_with_joints, read_placement};

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn read_est(path: &Path) -> Vec<Vec<f64>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>(),
        ["t_s", "x_mm", "y_mm", "theta_rad", "p_xx", "p_yy", "p_tt"]
    );
    r.records().map(|rec| rec.unwrap().iter().map(|v| v.parse::<f64>().unwrap()).collect()).collect()
}

const HEADER: &str = "t_s,v_mm_s,omega_rad_s,z_x_mm,z_y_mm,z_theta_rad\n";

/// Two rows worked by hand with the default covariances (eq. 5.13, 5.14): V̂ = diag(0.007569,
/// 0.007569, 0.00190096), Ŵ = diag(0.0441, 0.0441, 0.00190096), θ = 0 and ω = 0 (Euler and
/// RK2 alike), a measurement of x only in row 1.
#[test]
fn ekf_contract_on_a_hand_computed_case() {
    let dir = tempfile::tempdir().unwrap();
    let obs = write(dir.path(), "obs.csv", &format!("{HEADER}0.0,,,0.0,0.0,0.0\n1.0,10.0,0.0,11.0,,\n"));
    let est = dir.path().join("est.csv");
    beadscope().args(["ekf", "--input"]).arg(&obs).arg("--out").arg(&est).assert().success();
    let rows = read_est(&est);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0], vec![0.0, 0.0, 0.0, 0.0, 0.0441, 0.0441, 0.00190096]);
    // P̂xx = 0.0441 + 0.007569; K = P̂xx / (P̂xx + 0.0441); x = 10 + K·(11 − 10).
    let pxx = 0.0441 + 0.007569;
    let k = pxx / (pxx + 0.0441);
    let r = &rows[1];
    assert!((r[1] - (10.0 + k)).abs() < 1e-12, "{r:?}");
    assert!(r[2].abs() < 1e-12 && r[3].abs() < 1e-12);
    assert!((r[4] - pxx * (1.0 - k)).abs() < 1e-12);
    // y and θ were not measured: P̂yy = 0.0441 + 10²·0.00190096 + 0.007569, P̂θθ = 2·0.00190096.
    assert!((r[5] - (0.0441 + 100.0 * 0.00190096 + 0.007569)).abs() < 1e-12, "{}", r[5]);
    assert!((r[6] - 2.0 * 0.00190096).abs() < 1e-15);
}

#[test]
fn rows_without_measurements_predict_and_theta_wraps_across_pi() {
    let dir = tempfile::tempdir().unwrap();
    // A unicycle turning through θ = π at 0.5 rad/s, measured on every other row.
    let mut text = String::from(HEADER);
    let (v, w, dt) = (10.0, 0.5, 0.1);
    let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 2.8f64);
    for k in 0..40 {
        let t = k as f64 * dt;
        if k > 0 {
            x += v * dt * (th + w * dt / 2.0).cos();
            y += v * dt * (th + w * dt / 2.0).sin();
            th += w * dt;
        }
        let wrapped = (th + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        if k % 2 == 0 {
            text.push_str(&format!("{t},{v},{w},{x},{y},{wrapped}\n"));
        } else {
            text.push_str(&format!("{t},{v},{w},,,\n"));
        }
    }
    let obs = write(dir.path(), "obs.csv", &text);
    let est = dir.path().join("est.csv");
    beadscope().args(["ekf", "--integrator", "rk2", "--input"]).arg(&obs).arg("--out").arg(&est).assert().success();
    let rows = read_est(&est);
    assert_eq!(rows.len(), 40);
    for (k, r) in rows.iter().enumerate() {
        assert!(r[3] > -std::f64::consts::PI && r[3] <= std::f64::consts::PI, "row {k}: θ {}", r[3]);
        if k > 0 && k % 2 == 1 {
            assert!(r[4] > rows[k - 1][4], "row {k}: a prediction only makes P grow");
        }
    }
    // Exact data through the same model: the estimate stays on the path, across the wrap.
    let last = &rows[39];
    assert!((last[1] - x).abs() < 1e-6 && (last[2] - y).abs() < 1e-6, "{last:?} vs {x} {y}");
    // θ ran from 2.8 to 4.75 rad: wrapped past π, and still on the truth.
    let wrapped = (th + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    assert!(th > std::f64::consts::PI && (last[3] - wrapped).abs() < 1e-6, "θ {} vs {wrapped}", last[3]);
}

#[test]
fn bad_observations_and_covariances_name_the_row_or_key() {
    let dir = tempfile::tempdir().unwrap();
    let est = dir.path().join("est.csv");
    let run = |name: &str, text: &str| {
        let obs = write(dir.path(), name, text);
        beadscope().args(["ekf", "--input"]).arg(&obs).arg("--out").arg(&est).assert().failure()
    };
    run("cols.csv", "t_s,v_mm_s,z_x_mm\n0,1,2\n").stderr(predicates::str::contains("missing column(s) omega_rad_s"));
    run("time.csv", &format!("{HEADER}0,0,0,0,0,0\n1,1,0,,,\n1,1,0,,,\n"))
        .stderr(predicates::str::contains("row 3: t_s = 1 does not increase"));
    run("nan.csv", &format!("{HEADER}0,0,0,0,0,0\n1,NaN,0,,,\n"))
        .stderr(predicates::str::contains("row 2, column v_mm_s"));
    run("first.csv", &format!("{HEADER}0,0,0,0,0,\n")).stderr(predicates::str::contains("row 1: the first row"));
    let obs = write(dir.path(), "ok.csv", &format!("{HEADER}0,0,0,0,0,0\n"));
    let cfg = write(
        dir.path(),
        "ekf.toml",
        "[ekf]\nprocess_covariance = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]\n",
    );
    beadscope()
        .args(["ekf", "--input"])
        .arg(&obs)
        .arg("--out")
        .arg(&est)
        .arg("--config")
        .arg(&cfg)
        .assert()
        .failure()
        .stderr(
            predicates::str::contains("ekf.process_covariance").and(predicates::str::contains("positive definite")),
        );
    assert!(!est.exists(), "nothing written on error");
}

use predicates::prelude::PredicateBooleanExt;

#[test]
fn simulate_writes_its_contract() {
    let dir = tempfile::tempdir().unwrap();
    beadscope()
        .args(["simulate", "--trajectory", "circular", "--integrator", "euler", "--seed", "4", "--out"])
        .arg(dir.path())
        .assert()
        .success()
        .stdout(predicates::str::contains("estimated (EKF)"));
    let mut r = csv::Reader::from_path(dir.path().join("simulation.csv")).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    assert_eq!(
        header.join(","),
        "t_s,planned_x_mm,planned_y_mm,real_x_mm,real_y_mm,pred_x_mm,pred_y_mm,meas_x_mm,meas_y_mm,est_x_mm,est_y_mm,wire_angle_real_deg,wire_angle_meas_deg,wire_angle_est_deg,manipulability"
    );
    assert!(r.records().count() > 500);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap()).unwrap();
    for key in ["rmse_mm", "variance_mm2"] {
        for part in ["predicted", "measured", "estimated"] {
            assert!(summary[key][part].as_f64().unwrap() > 0.0, "{key}.{part}");
        }
    }
    let r = &summary["rmse_mm"];
    assert!(r["estimated"].as_f64() < r["measured"].as_f64());
    beadscope()
        .args(["simulate", "--speed-mm-s", "30", "--out"])
        .arg(dir.path())
        .assert()
        .failure()
        .stderr(predicates::str::contains("1.66 to 16"));
}

/// The shared straight deposition ([`crate::util::line_deposition`]: 80 mm, 96 frames of
/// 1280×1024) measured with `--ekf`: every estimate from the first placed frame on within
/// 0.2 mm of the true centerline across the bead (the placement tolerance), without and
/// with a wire-angle series.
#[test]
fn measure_with_ekf_adds_estimates_to_placement() {
    let dir = tempfile::tempdir().unwrap();
    let rec = crate::util::line_deposition();
    let out = dir.path().join("out");
    measure_with_joints(&rec.frames_dir, &rec.config_path, &rec.joints_path, &out)
        .arg("--ekf")
        .arg("-q")
        .assert()
        .success();
    let rows = read_placement(&out.join("placement.csv"));
    let first = rows.iter().position(|r| r.valid == 1).expect("a placed frame");
    for (row, truth) in rows.iter().zip(&rec.truth).skip(first) {
        let (ex, ey) = (row.est_x_mm.expect("estimate"), row.est_y_mm.expect("estimate"));
        if truth.measurable == 1 {
            let lateral = ((ex - truth.center_x_mm) * truth.normal_x + (ey - truth.center_y_mm) * truth.normal_y).abs();
            assert!(lateral < 0.2, "frame {}: estimate {lateral} mm off the centerline", row.frame);
        }
    }
    assert!(rows[..first].iter().all(|r| r.est_x_mm.is_none()), "no estimate before the first placement");
    // Each frame's own uncertainty as the measurement noise: the estimate is never further
    // from the true centerline across the bead than the measurements it filters (median).
    for row in rows.iter().filter(|r| r.valid == 1) {
        assert!(row.center_u_mm.is_some_and(|u| u > 0.0 && u < 0.05), "frame {}: {:?}", row.frame, row.center_u_mm);
    }
    let (m, e) = lateral_medians(&rows, &rec.truth);
    assert!(e <= m, "EKF median {e} mm across the bead, measurements {m} mm");

    // A wire-angle series adds heading measurements: a straight wire says "along the TCP",
    // every 10 ms over the whole recording.
    let mut series = String::from("time_s,wire_angle_deg\n");
    let end_s = rec.truth.last().expect("frames").time_s;
    for k in 0..=(end_s * 100.0).ceil() as usize {
        series.push_str(&format!("{},0.0\n", k as f64 * 0.01));
    }
    let wire = write(dir.path(), "wire.csv", &series);
    let out2 = dir.path().join("out2");
    let measure = |wire: &Path, out: &Path| {
        let mut cmd = measure_with_joints(&rec.frames_dir, &rec.config_path, &rec.joints_path, out);
        cmd.arg("--ekf").arg("--wire-angle").arg(wire).arg("-q");
        cmd
    };
    measure(&wire, &out2).assert().success();
    let rows2 = read_placement(&out2.join("placement.csv"));
    for (row, truth) in rows2.iter().zip(&rec.truth).filter(|(_, t)| t.measurable == 1) {
        let (ex, ey) = (row.est_x_mm.unwrap(), row.est_y_mm.unwrap());
        let lateral = ((ex - truth.center_x_mm) * truth.normal_x + (ey - truth.center_y_mm) * truth.normal_y).abs();
        assert!(lateral < 0.2, "frame {}: {lateral} mm", row.frame);
    }
    let bad = write(dir.path(), "bad_wire.csv", "time_s,wire_angle_deg\n0,0\n0,1\n");
    measure(&bad, &dir.path().join("out3"))
        .assert()
        .failure()
        .stderr(predicates::str::contains("row 2: time_s = 0 does not increase"));
}

/// Median distance across the bead from the true centerline of the placed centres and of the
/// EKF's estimates in `placement.csv`, over the placed measurable frames.
fn lateral_medians(rows: &[beadscope::kinematics::placement::PlacementRow], truth: &[DepositionTruth]) -> (f64, f64) {
    let lateral = |x: f64, y: f64, t: &DepositionTruth| {
        ((x - t.center_x_mm) * t.normal_x + (y - t.center_y_mm) * t.normal_y).abs()
    };
    let (mut measured, mut estimated) = (Vec::new(), Vec::new());
    for (row, t) in rows.iter().zip(truth).filter(|(r, t)| r.valid == 1 && t.measurable == 1) {
        if let (Some(x), Some(y), Some(ex), Some(ey)) = (row.x_mm, row.y_mm, row.est_x_mm, row.est_y_mm) {
            measured.push(lateral(x, y, t));
            estimated.push(lateral(ex, ey, t));
        }
    }
    assert!(measured.len() > 20, "{} placed frames", measured.len());
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (median(&mut measured), median(&mut estimated))
}

/// [`lateral_medians`] of the deposition `params` renders, measured with `--ekf`.
fn ekf_medians(params: DepositionParams) -> (f64, f64) {
    let dir = tempfile::tempdir().unwrap();
    let rec = write_deposition(&DepositionScene::new(params).unwrap(), dir.path()).unwrap();
    let out = dir.path().join("out");
    measure_with_joints(&rec.frames_dir, &rec.config_path, &rec.joints_path, &out)
        .args(["--ekf", "-q"])
        .assert()
        .success();
    lateral_medians(&read_placement(&out.join("placement.csv")), &rec.truth)
}

/// The camera's mount shaking by 5 px² (the dissertation's camera 1 noise), which no image
/// shows: the placed centres scatter about 0.09 mm (median) around the centerline, and the
/// EKF, learning that noise from its innovations, lies closer to the centerline than they do.
#[test]
fn ekf_filters_placement_noise_that_no_image_shows() {
    let (m, e) = ekf_medians(DepositionParams { camera_shake_px: 5f64.sqrt(), ..DepositionParams::line() });
    assert!(m > 0.04, "the shake shows in the placement: {m} mm");
    assert!(e < 0.9 * m, "EKF median {e} mm across the bead, measurements {m} mm");
}

/// The robot's 60 mm-radius circle: the bead's edges bend over the ±1 mm each edge fit uses
/// (a straight fit lies 2.8 µm off such an arc at its middle). With the bend the two edges
/// share fitted out, the placed centres lie within 1.5 µm of the true centerline across the
/// bead (median; 2.7 µm with straight fits alone, 0.7 µm measured), and the EKF is never
/// further from it than they are.
#[test]
fn on_the_circle_the_placed_centres_follow_the_bend_and_the_ekf_them() {
    let (m, e) = ekf_medians(DepositionParams::circle());
    assert!(m < 0.0015, "placed centres {m} mm across the bead from the centerline");
    assert!(e <= m, "EKF median {e} mm across the bead, measurements {m} mm");
}
