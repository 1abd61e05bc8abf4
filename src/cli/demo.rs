//! `beadscope demo`: render, measure, compare with the truth.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::Context;
use beadscope::base::table::read_rows;
use beadscope::recording::WidthRow;
use beadscope::synth::evaluate::compare;
use beadscope::synth::{write_recording, SynthScene};

use super::{DemoArgs, MeasureArgs};

/// Encodes the frames in `frames_dir` at `fps` into `out` with ffmpeg's libx264 at `crf`.
fn encode_h264(frames_dir: &Path, fps: f64, crf: u8, out: &Path) -> anyhow::Result<PathBuf> {
    let pattern = frames_dir.join("frame_%06d.png");
    let result = Command::new("ffmpeg")
        .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y", "-framerate"])
        .arg(format!("{fps}"))
        .arg("-i")
        .arg(&pattern)
        .args(["-c:v", "libx264", "-crf"])
        .arg(crf.to_string())
        .args(["-pix_fmt", "yuv420p"])
        .arg(out)
        .output()
        .context("cannot run ffmpeg (apt-get install ffmpeg) to encode the frames")?;
    anyhow::ensure!(
        result.status.success(),
        "ffmpeg could not encode {}: {}",
        pattern.display(),
        String::from_utf8_lossy(&result.stderr).trim()
    );
    println!("encoded with libx264 at CRF {crf} into {}", out.display());
    Ok(out.to_path_buf())
}

/// Runs the demo.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let scene = SynthScene::new(args.scene.to_params()?);
    let (dir, temporary) = match &args.out {
        Some(d) => (d.clone(), false),
        None => (std::env::temp_dir().join(format!("beadscope-demo-{}", std::process::id())), true),
    };
    println!("rendering {} synthetic frames into {}", scene.params.frames, dir.display());
    let rec = write_recording(&scene, &dir)?;
    if args.no_subpixel || args.toe_edges {
        let mut text = std::fs::read_to_string(&rec.config_path)
            .with_context(|| format!("cannot read {}", rec.config_path.display()))?;
        text.push_str(if args.no_subpixel {
            "\n[subpixel]\nenabled = false\n"
        } else {
            "\n[subpixel]\nedge = \"toe\"\n"
        });
        std::fs::write(&rec.config_path, text)
            .with_context(|| format!("cannot write {}", rec.config_path.display()))?;
    }
    if let Some(share) = args.min_local_contrast {
        anyhow::ensure!((0.0..=1.0).contains(&share), "--min-local-contrast must be 0 to 1");
        let text = std::fs::read_to_string(&rec.config_path)
            .with_context(|| format!("cannot read {}", rec.config_path.display()))?;
        let text = text.replacen("[measure]\n", &format!("[measure]\nmin_local_contrast = {share:?}\n"), 1);
        std::fs::write(&rec.config_path, text)
            .with_context(|| format!("cannot write {}", rec.config_path.display()))?;
    }
    let input = match args.crf {
        Some(crf) => encode_h264(&rec.frames_dir, scene.params.fps, crf, &dir.join(format!("crf{crf}.mp4")))?,
        None => rec.frames_dir.clone(),
    };
    let out = dir.join("measured");
    super::measure::run(&MeasureArgs {
        input,
        config: rec.config_path.clone(),
        out: out.clone(),
        fps: None,
        image_topic: None,
        joint_topic: None,
        overlay: Some(scene.params.frames.div_ceil(4).max(1)),
        quiet: false,
        joints: None,
        robot: None,
        joint_unit: None,
        path: None,
        ekf: false,
        wire_angle: None,
        resume: false,
    })?;
    let rows: Vec<WidthRow> = read_rows(&out.join("width.csv"))?;
    let report = compare(&rows, &rec.truth);

    println!("\n frame   truth mm   measured mm   filtered mm   reason");
    let step = (rows.len() / 12).max(1);
    for (row, truth) in rows.iter().zip(&rec.truth).step_by(step) {
        let fmt = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
        println!(
            "{:>6}   {:>8.3}   {:>11}   {:>11}   {}",
            row.frame,
            truth.width_mm,
            fmt(row.width_mm),
            fmt(row.width_filtered_mm),
            row.reason.as_ref().map_or(String::new(), beadscope::vision::Reason::code)
        );
    }
    println!(
        "\naccuracy against the truth ({} measurable frames):\n  |width error| median {:.3} px, 95th percentile {:.3} px, max {:.3} px (1 px = {:.4} mm)\n  valid {:.1} % of measurable frames; {} of {} short-circuit flashes rejected\n  signed error (measured − truth): median {:+.3} px",
        report.measurable,
        report.median_abs_error_px,
        report.p95_abs_error_px,
        report.max_abs_error_px,
        scene.mm_per_px(),
        100.0 * report.valid_share(),
        report.rejected_unmeasurable,
        report.unmeasurable,
        report.median_error_px,
    );
    if report.coverage_2u.is_finite() {
        println!(
            "  uncertainty: median u {:.3} px, {:.1} % of the errors within ±2u",
            report.median_u_px,
            100.0 * report.coverage_2u
        );
    }
    if temporary {
        std::fs::remove_dir_all(&dir).with_context(|| format!("cannot remove {}", dir.display()))?;
        println!("(rerun with --out DIR to keep the frames, width.csv and overlays)");
    } else {
        println!("frames, width.csv and overlays are in {}", dir.display());
    }
    Ok(())
}
