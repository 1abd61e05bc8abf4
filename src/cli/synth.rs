//! `beadscope synth`.

use beadscope::synth::{write_recording, SynthScene};

use super::SynthArgs;

/// Renders a recording and says where it went.
pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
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
