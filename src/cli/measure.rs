//! `beadscope measure`.

use std::io::IsTerminal;

use anyhow::Context;
use beadscope::config::Config;
use beadscope::io::sink::csv::AtomicCsvSink;
use beadscope::io::sink::overlay::OverlayWriter;
use beadscope::io::sink::RowSink;
use beadscope::io::source::{FolderSource, FrameSource, FrameTiming};
use beadscope::kinematics::joints::{JointLog, JointUnit};
use beadscope::kinematics::placement::{PlacementModel, PlacementRow, Polyline};
use beadscope::kinematics::robot::{RobotChoice, RobotParams};
use beadscope::recording::{measure_recording, MeasureOptions, RunSummary, WidthRow};
use beadscope::vision::filter::MeasurementFilter;
use beadscope::vision::Pipeline;

use super::{JointUnitArg, MeasureArgs};

/// The robot, joint log and camera mounting of a recording with joints.
fn placement_model(
    args: &MeasureArgs,
    config: &Config,
    joints_path: &std::path::Path,
    pipeline: &Pipeline,
) -> anyhow::Result<PlacementModel> {
    let config_dir = args.config.parent().unwrap_or(std::path::Path::new("."));
    let needs_arm = "--joints needs the arm: --robot or [robot] in the config";
    let robot = match &args.robot {
        Some(r) => RobotParams::from(r.parse::<RobotChoice>().context(needs_arm)?),
        None => config.robot.clone(),
    };
    let chain = robot.chain(config_dir).context(needs_arm)?;
    let mut joint_params = config.joints.clone();
    if let Some(u) = args.joint_unit {
        joint_params.unit = Some(match u {
            JointUnitArg::Deg => JointUnit::Deg,
            JointUnitArg::Rad => JointUnit::Rad,
        });
    }
    let log = JointLog::read(joints_path, &joint_params, chain.dof())?;
    let [u, v] = config.measure.c0_px;
    Ok(PlacementModel::new(
        chain,
        log,
        pipeline.camera.clone(),
        &config.hand_eye,
        &config.tcp,
        &config.substrate,
        &config.placement,
        beadscope::base::grid::PointPx::new(u, v),
    )?)
}

/// Runs a measurement and prints its summary.
pub fn run(args: &MeasureArgs) -> anyhow::Result<RunSummary> {
    if let Some(fps) = args.fps {
        anyhow::ensure!(fps > 0.0 && fps.is_finite(), "--fps {fps}: must be a positive number of frames per second");
    }
    if args.overlay == Some(0) {
        anyhow::bail!("--overlay 0: N must be at least 1 (every Nth frame)");
    }
    let config = Config::load(&args.config)?;
    let timing = match args.fps {
        Some(fps) => FrameTiming::Fps(fps),
        None => FrameTiming::TimestampsOr(55.0),
    };
    let mut source = FolderSource::open(&args.frames_dir, timing)?;
    let (w, h) = source.frame_size();
    let pipeline = Pipeline::new(&config.pipeline_params(), w, h).with_context(|| {
        format!("config {} does not fit the frames in {}", args.config.display(), args.frames_dir.display())
    })?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create output folder {}", args.out.display()))?;
    let overlay = match args.overlay {
        Some(n) => Some(OverlayWriter::new(&args.out.join("overlay"), n)?),
        None => None,
    };
    let placement = match &args.joints {
        Some(joints_path) => Some(placement_model(args, &config, joints_path, &pipeline)?),
        None => {
            anyhow::ensure!(
                args.robot.is_none() && args.path.is_none() && args.joint_unit.is_none(),
                "--robot, --path and --joint-unit need --joints"
            );
            None
        }
    };
    let planned_path = match &args.path {
        Some(p) => Some(Polyline::read_csv(p)?),
        None => None,
    };
    let wire_angles = match &args.wire_angle {
        Some(p) => Some(beadscope::estimation::wire::WireAngles::read(p)?),
        None => None,
    };
    let placement_path = args.out.join("placement.csv");
    let mut placement_sink = match &placement {
        Some(_) => Some(AtomicCsvSink::create(&placement_path)?),
        None => None,
    };
    let csv_path = args.out.join("width.csv");
    let mut sink = Box::new(AtomicCsvSink::create(&csv_path)?);
    let mut filter = MeasurementFilter::new(config.filter.clone());

    let total = source.len_hint().unwrap_or(0) as u64;
    let bar = if !args.quiet && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {pos}/{len} frames [{bar:40}] {per_sec} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let options = MeasureOptions {
        batch_size: 0,
        overlay: overlay.as_ref(),
        placement: placement.as_ref(),
        planned_path: planned_path.as_ref(),
        ekf: args.ekf.then_some(&config.ekf),
        wire_angles: wire_angles.as_ref(),
        layer: Some(&config.layer),
    };
    let summary = measure_recording(
        &mut source,
        &pipeline,
        &mut filter,
        sink.as_mut(),
        &options,
        placement_sink.as_mut().map(|s| s as &mut dyn RowSink<PlacementRow>),
        &mut |done| bar.set_position(done as u64),
    )?;
    bar.finish_and_clear();
    RowSink::<WidthRow>::finish(sink)?;
    if let Some(s) = placement_sink {
        RowSink::<PlacementRow>::finish(Box::new(s))?;
    }
    let beads_path = args.out.join("beads.csv");
    beadscope::io::sink::csv::write_all(&beads_path, &summary.beads)?;
    let layer_path = args.out.join("layer.csv");
    if placement.is_some() {
        beadscope::io::sink::csv::write_all(&layer_path, &summary.layer)?;
    }
    if !args.quiet {
        print_summary(&summary, &csv_path);
        if placement.is_some() {
            println!("wrote {}", placement_path.display());
        }
        if summary.beads.len() > 1 {
            println!("{} beads:", summary.beads.len());
            let auto = config.layer.previous_bead_side == beadscope::vision::previous_bead::PreviousBeadSide::Auto;
            for (b, side) in summary.beads.iter().zip(&summary.sides) {
                let w = b.steady_mean_mm.or(b.mean_width_mm).map_or("-".to_string(), |w| format!("{w:.3} mm"));
                let pattern = match (side.side, auto && b.bead >= 2) {
                    (None, false) => "W1".to_string(),
                    (Some(s), false) => format!("W2, earlier bead on the {}", s.code()),
                    (None, true) => {
                        format!("W1 (auto: no earlier bead in {} of {} frames)", side.agreeing, side.voting)
                    }
                    (Some(s), true) => format!(
                        "W2, earlier bead on the {} (auto: {} of {} frames)",
                        s.code(),
                        side.agreeing,
                        side.voting
                    ),
                };
                println!(
                    "  bead {}: {:.2}–{:.2} s, {} frames, {:.0} % valid, steady width {w}, {pattern}",
                    b.bead,
                    b.start_s,
                    b.end_s,
                    b.frames,
                    100.0 * b.valid_frac
                );
            }
        }
        println!("wrote {}", beads_path.display());
        for r in &summary.layer {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
            println!(
                "  step-over bead {} → {}: {} mm over {} frames ({} w; flat optimum {} mm, tangent {} mm)",
                r.previous_bead,
                r.bead,
                f(r.step_over_mm),
                r.n_frames,
                f(r.step_over_ratio),
                f(r.flat_optimum_mm),
                f(r.tangent_optimum_mm)
            );
        }
        if placement.is_some() {
            println!("wrote {}", layer_path.display());
        }
    }
    Ok(summary)
}

fn print_summary(s: &RunSummary, csv_path: &std::path::Path) {
    let share = 100.0 * s.valid as f64 / s.frames.max(1) as f64;
    println!("{} frames, {} valid ({share:.1} %)", s.frames, s.valid);
    for (name, half) in ["first half ", "second half"].iter().zip(&s.halves) {
        match (half.mean_mm, half.std_mm) {
            (Some(m), Some(sd)) => {
                println!("  {name}: filtered width {m:.3} ± {sd:.3} mm over {} valid frames", half.valid)
            }
            (Some(m), None) => println!("  {name}: filtered width {m:.3} mm over {} valid frame", half.valid),
            _ => println!("  {name}: no valid frames"),
        }
    }
    if !s.reasons.is_empty() {
        let list: Vec<String> = s.reasons.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!("  not valid: {}", list.join(", "));
    }
    println!("wrote {}", csv_path.display());
}
