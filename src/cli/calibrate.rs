//! `beadscope calibrate`.

use std::path::Path;

use anyhow::Context;
use beadscope::config::calibration::{write_into, WidthCalibration};
use beadscope::config::Config;
use beadscope::io::sink::set::Manifest;
use beadscope::quality::calibration::{
    calibrate, cut_points, distance_for_unit_scale_mm, uncalibrated, Calibration, CalibrationModel, CovarianceBasis,
};
use beadscope::quality::macrograph::match_cuts;

use super::{CalibrateArgs, CalibrationModelArg};

/// Fits the calibration, prints it with its `[calibration]` table and, with `--write`, adds
/// the table to a config file.
pub fn run(args: &CalibrateArgs) -> anyhow::Result<()> {
    // 1. Flags.
    anyhow::ensure!(
        args.ref_u_mm >= 0.0 && args.ref_u_mm.is_finite(),
        "--ref-u-mm {}: must be 0 or more (mm)",
        args.ref_u_mm
    );
    let model = match args.model {
        CalibrationModelArg::Offset => CalibrationModel::Offset,
        CalibrationModelArg::Scale => CalibrationModel::Scale,
        CalibrationModelArg::Affine => CalibrationModel::Affine,
    };
    // 2. The run's set, as its manifest names it (the cuts' frames as `compare` takes
    // them), its widths back to uncalibrated.
    let super::compare::CutInputs { out_dir, manifest, mut width, placed, distances, cuts } =
        super::compare::cut_inputs(&args.width, &args.macro_csv, args.window_mm, args.travel_speed_mm_s)?;
    let applied = WidthCalibration::from_options(&manifest.options).map_err(|bad| {
        anyhow::anyhow!("{}: option {} = {}: {}", out_dir.join("run.json").display(), bad.key, bad.value, bad.reason)
    })?;
    uncalibrated(&mut width, &applied);
    // 3. The fit.
    let matches = match_cuts(&width, &distances, &cuts, args.window_mm);
    let points = cut_points(&width, &cuts, &matches, args.ref_u_mm, &args.macro_csv)?;
    let cal = calibrate(points, model, &args.macro_csv)?;
    // 4. The report, then the config.
    if !args.quiet {
        if !applied.is_identity() {
            println!("the run was measured {}; fitted on its widths without it", applied.summary());
        }
        print_calibration(&cal);
        if model == CalibrationModel::Scale && !placed {
            print_distance_hint(&manifest, args.write.as_deref(), cal.fit.calibration.scale);
        }
    }
    if let Some(config) = &args.write {
        write_into(config, &cal.fit.calibration)?;
        if !args.quiet {
            println!("wrote [calibration] into {}", config.display());
        }
    }
    Ok(())
}

/// The cuts, the fit, the leave-one-out errors and the table.
fn print_calibration(cal: &Calibration) {
    let fit = &cal.fit;
    let c = &fit.calibration;
    println!(" section   reference mm   vision mm (± u, frames)   before mm   after mm   left out mm");
    for ((q, r), loo) in cal.points.iter().zip(&fit.residuals_mm).zip(&cal.loo.after_mm) {
        println!(
            " {:<9} {:>12.4}   {:>9.4} (± {:.4}, {:>3})   {:>+9.4}   {:>+8.4}   {:>+11.4}",
            q.section,
            q.ref_mm,
            q.vision_mm,
            q.vision_u_mm,
            q.n_frames,
            q.vision_mm - q.ref_mm,
            r,
            loo
        );
    }
    println!(
        "{} fit over {} cuts: scale {:.5} ± {:.5}, offset {:+.4} ± {:.4} mm (correlation {:+.3})",
        fit.model.name(),
        cal.points.len(),
        c.scale,
        c.scale_u,
        c.offset_mm,
        c.offset_u_mm,
        correlation(fit.covariance)
    );
    let basis = match fit.basis {
        CovarianceBasis::Stated => "from the stated uncertainties".to_string(),
        CovarianceBasis::ScaledByReducedChiSquare(r) => format!("scaled by the reduced χ² {r:.2}"),
    };
    println!("χ² {:.3} over {} degree(s) of freedom; uncertainties {basis}", fit.chi_square, fit.dof);
    let (b, a) = (cal.loo.before, cal.loo.after);
    println!(
        "leave-one-out error: before RMS {:.4} mm, max {:.4} mm; after RMS {:.4} mm, max {:.4} mm",
        b.rms_mm, b.max_abs_mm, a.rms_mm, a.max_abs_mm
    );
    if let Some(mean_ref) = mean(cal.points.iter().map(|q| q.ref_mm)) {
        println!(
            "mean vision {:.3} mm against {:.3} mm by reference ({:+.2} %)",
            mean(cal.points.iter().map(|q| q.vision_mm)).unwrap_or(f64::NAN),
            mean_ref,
            100.0 * mean(cal.loo.before_mm.iter().copied()).unwrap_or(f64::NAN) / mean_ref
        );
    }
    println!();
    print!("{}", c.to_table());
}

/// The correlation of scale and offset, 0 when one is fixed.
fn correlation(cov: [[f64; 2]; 2]) -> f64 {
    let d = (cov[0][0] * cov[1][1]).sqrt();
    if d > 0.0 {
        cov[0][1] / d
    } else {
        0.0
    }
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v;
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

/// A scale fit of a camera looking straight down: the `camera.distance_mm` that would make
/// the scale 1, from the run's config (or the one `--write` edits).
fn print_distance_hint(manifest: &Manifest, write: Option<&Path>, scale: f64) {
    let recorded = manifest.inputs.iter().find(|i| i.role == "config").map(|i| std::path::PathBuf::from(&i.path));
    let Some(path) = write.map(Path::to_path_buf).or(recorded) else { return };
    match Config::load(&path).with_context(|| "for the camera.distance_mm hint".to_string()) {
        Ok(config) => {
            let d = config.camera.distance_mm;
            println!(
                "hint: camera.distance_mm = {:.2} (now {d}) would make the scale 1 (pinhole widths grow with the distance)",
                distance_for_unit_scale_mm(d, scale)
            );
        }
        Err(e) => eprintln!("warning: no camera.distance_mm hint: {}", super::error_message(&e)),
    }
}
