//! `beadscope synth`.

use beadscope::synth::{write_recording, SynthScene};

use super::{PathArg, SynthArgs};

fn deposition(args: &SynthArgs, path: PathArg) -> anyhow::Result<()> {
    use beadscope::synth::deposition::{write_deposition, DepositionParams, DepositionScene, PlantedKind};
    let scene_args = &args.scene;
    let mut params = match (path, scene_args.beads) {
        (PathArg::Line, 1) => DepositionParams::line(),
        (PathArg::Line, n) => DepositionParams::layer(n),
        (PathArg::Circle, 1) => DepositionParams::circle(),
        (PathArg::Circle, _) => anyhow::bail!("--beads with --path needs --path line (parallel straight passes)"),
    };
    if scene_args.beads > 1 {
        // Each pass to the left of the one before puts the earlier bead on the right.
        let share = scene_args.step_over.unwrap_or(beadscope::layer::bead_geometry::FLAT_STEP_OVER);
        anyhow::ensure!(share > 0.0 && share <= 2.0, "--step-over must be in (0, 2] (a share of the width)");
        let sign = match scene_args.previous_side.to_lib() {
            beadscope::vision::previous_bead::BeadSide::Right => 1.0,
            beadscope::vision::previous_bead::BeadSide::Left => -1.0,
        };
        params.step_over_mm = sign * share * params.width_mm;
    }
    params.robot = args.robot.clone();
    params.seed = args.scene.seed;
    params.noise = !args.scene.no_noise;
    params.camera_shake_px = args.camera_shake_px.unwrap_or(0.0);
    if let Some(fps) = args.path_fps {
        params.fps = fps;
    }
    params.defects = args.defect.clone();
    let narrowest = params.defects.iter().filter(|d| d.kind == PlantedKind::Narrow).map(|d| d.amount_mm).sum::<f64>();
    anyhow::ensure!(
        params.width_mm - narrowest >= 0.5,
        "--defect: the narrow stretches leave {:.2} mm of the {} mm bead (at least 0.5 mm)",
        params.width_mm - narrowest,
        params.width_mm
    );
    let scene = DepositionScene::new(params)?;
    let out = write_deposition(&scene, &args.out_dir)?;
    println!(
        "{} frames in {}
config {}
joints {}
path {}
truth {}",
        out.truth.len(),
        out.frames_dir.display(),
        out.config_path.display(),
        out.joints_path.display(),
        out.path_path.display(),
        out.truth_path.display()
    );
    println!(
        "measure it: beadscope measure {} --config {} --joints {} --path {} --out OUT",
        out.frames_dir.display(),
        out.config_path.display(),
        out.joints_path.display(),
        out.path_path.display()
    );
    Ok(())
}

/// Renders a recording and says where it went.
pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    if let Some(path) = args.path {
        return deposition(args, path);
    }
    let scene = SynthScene::new(args.scene.to_params()?);
    let out = write_recording(&scene, &args.out_dir)?;
    let flashes = out.truth.iter().filter(|t| t.measurable == 0).count();
    println!(
        "{} frames ({} short-circuit flashes) in {}\nconfig {}\ntruth {}",
        out.truth.len(),
        flashes,
        out.frames_dir.display(),
        out.config_path.display(),
        out.truth_path.display()
    );
    println!(
        "measure it: beadscope measure {} --config {} --out OUT",
        out.frames_dir.display(),
        out.config_path.display()
    );
    Ok(())
}
