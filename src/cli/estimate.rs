//! `beadscope ekf` and `beadscope simulate`.

use anyhow::Context;
use beadscope::estimation::ekf::EkfParams;
use beadscope::estimation::observations::{filter_observations, read_observations};
use beadscope::estimation::simulation::{simulate, SimulationParams, Trajectory};

use super::{EkfArgs, SimulateArgs, TrajectoryArg};

/// Filters OBS.csv into EST.csv.
pub fn run_ekf(args: &EkfArgs) -> anyhow::Result<()> {
    let mut params = match &args.config {
        Some(c) => beadscope::config::load_ekf(c)?,
        None => EkfParams::default(),
    };
    if let Some(i) = args.integrator {
        params.integrator = i.to_lib();
    }
    let obs = read_observations(&args.input).map_err(anyhow::Error::msg)?;
    let est = filter_observations(&obs, &params);
    beadscope::io::sink::csv::write_all(&args.out, &est)?;
    Ok(())
}

/// Runs the two-camera simulation and writes its outputs.
pub fn run_simulate(args: &SimulateArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1.66..=16.0).contains(&args.speed_mm_s),
        "--speed-mm-s {}: the simulation covers 1.66 to 16 mm/s",
        args.speed_mm_s
    );
    let trajectory = match args.trajectory {
        TrajectoryArg::Linear => Trajectory::Linear,
        TrajectoryArg::Circular => Trajectory::Circular,
    };
    let mut params = SimulationParams::new(trajectory, args.integrator.to_lib(), args.seed);
    params.travel_speed_mm_s = args.speed_mm_s;
    let (rows, summary) = simulate(&params)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    beadscope::io::sink::csv::write_all(&args.out.join("simulation.csv"), &rows)?;
    let json_path = args.out.join("summary.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    let r = summary.rmse_mm;
    println!("{} steps; placement RMSE against the real bead:", summary.steps);
    println!("  predicted (pure pursuit of camera 2's wire tip) {:.3} mm", r.predicted);
    println!("  measured  (camera 1)                             {:.3} mm", r.measured);
    println!("  estimated (EKF)                                  {:.3} mm", r.estimated);
    println!("manipulability along the path: min {:.3}", summary.manipulability_min);
    if summary.near_singularity {
        println!("warning: the path passes near a singularity (manipulability {:.4})", summary.manipulability_min);
    }
    println!("wrote {} and {}", args.out.join("simulation.csv").display(), json_path.display());
    Ok(())
}
