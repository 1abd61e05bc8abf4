//! `beadscope measure`.

use anyhow::Context;
use beadscope::config::Config;
use beadscope::io::sink::set::{fnv1a64, InputStamp, RunInfo};
use beadscope::io::source::{self, InputKind, InputOptions};
use beadscope::kinematics::joints::{JointLog, JointParams, JointUnit};
use beadscope::kinematics::placement::{PlacementModel, Polyline};
use beadscope::kinematics::robot::{RobotChoice, RobotParams, SerialChain};
use beadscope::recording::folder::{measure_into_folder, FolderOutputs, FolderRun};
use beadscope::recording::RunSummary;
use beadscope::vision::previous_bead::PreviousBeadSide;
use beadscope::vision::Pipeline;

use super::{JointUnitArg, MeasureArgs};

/// Where a recording's joints come from.
enum JointInput<'a> {
    /// A joint log file (`--joints`).
    Log(&'a std::path::Path),
    /// A topic of the bag being measured (`--joint-topic`).
    Topic(&'a str),
}

/// The URDF file the arm comes from (`--robot FILE.urdf`, or the config's `[robot] urdf`,
/// relative to the config's folder), if it comes from one.
fn urdf_of(config_path: &std::path::Path, robot: Option<&str>, config: &Config) -> Option<std::path::PathBuf> {
    match robot {
        Some(r) => match r.parse::<RobotChoice>().ok()? {
            RobotChoice::Urdf(path) => Some(path),
            RobotChoice::Preset(_) => None,
        },
        None => {
            let path = config.robot.urdf.as_ref()?;
            let dir = config_path.parent().unwrap_or(std::path::Path::new("."));
            Some(if path.is_relative() { dir.join(path) } else { path.clone() })
        }
    }
}

/// The arm (`--robot` or the config's `[robot]`) and the `[joints]` settings with
/// `--joint-unit` applied: what any joint source needs.
pub(super) fn arm_and_joint_params(
    config_path: &std::path::Path,
    robot: Option<&str>,
    joint_unit: Option<JointUnitArg>,
    config: &Config,
) -> anyhow::Result<(SerialChain, JointParams)> {
    let config_dir = config_path.parent().unwrap_or(std::path::Path::new("."));
    let needs_arm = "joints need the arm: --robot or [robot] in the config";
    let robot = match robot {
        Some(r) => RobotParams::from(r.parse::<RobotChoice>().context(needs_arm)?),
        None => config.robot.clone(),
    };
    let chain = robot.chain(config_dir).context(needs_arm)?;
    let mut joint_params = config.joints.clone();
    if let Some(u) = joint_unit {
        joint_params.unit = Some(match u {
            JointUnitArg::Deg => JointUnit::Deg,
            JointUnitArg::Rad => JointUnit::Rad,
        });
    }
    Ok((chain, joint_params))
}

/// The placement of the frames: the arm, its joint log and the camera mounting of `config`.
pub(super) fn placement_from(
    chain: SerialChain,
    log: JointLog,
    config: &Config,
    pipeline: &Pipeline,
) -> anyhow::Result<PlacementModel> {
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

/// The robot, joint log and camera mounting of a recording with joints.
fn placement_model(
    args: &MeasureArgs,
    config: &Config,
    joints: JointInput<'_>,
    inputs: &InputOptions,
    pipeline: &Pipeline,
) -> anyhow::Result<PlacementModel> {
    let (chain, joint_params) = arm_and_joint_params(&args.config, args.robot.as_deref(), args.joint_unit, config)?;
    let log = match joints {
        JointInput::Log(path) => JointLog::read(path, &joint_params, chain.dof())?,
        JointInput::Topic(topic) => {
            let kind = InputKind::detect(&args.input)?;
            anyhow::ensure!(
                matches!(kind, InputKind::Ros1Bag | InputKind::Mcap),
                "--joint-topic {topic}: {} is a {}, not a bag; give its joints with --joints",
                args.input.display(),
                kind.name()
            );
            source::bag::joint_log(&args.input, kind, inputs, topic, &joint_params, &chain.joint_names())?
        }
    };
    placement_from(chain, log, config, pipeline)
}

/// Runs a measurement and prints its summary.
pub fn run(args: &MeasureArgs) -> anyhow::Result<RunSummary> {
    if let Some(fps) = args.fps {
        anyhow::ensure!(fps > 0.0 && fps.is_finite(), "--fps {fps}: must be a positive number of frames per second");
    }
    if args.overlay == Some(0) {
        anyhow::bail!("--overlay 0: N must be at least 1 (every Nth frame)");
    }
    anyhow::ensure!(
        args.fps.is_none() || args.joint_topic.is_none(),
        "--fps with --joint-topic: the joints keep the bag's clock while --fps would re-time the frames; \
         leave --fps out so both share the bag's stamps"
    );
    // The inputs stamped before any is read: a change while the run reads them makes the set
    // look older than its inputs, never newer.
    let info = run_info(args)?;
    let config = Config::load(&args.config)?;
    let inputs = InputOptions { fps: args.fps, image_topic: args.image_topic.clone(), ..InputOptions::default() };
    let mut source = source::open(&args.input, &inputs)?;
    let (w, h) = source.frame_size();
    let pipeline = Pipeline::new(&config.pipeline_params(), w, h).with_context(|| {
        format!("config {} does not fit the frames in {}", args.config.display(), args.input.display())
    })?;
    let joints = match (&args.joints, &args.joint_topic) {
        (Some(path), _) => Some(JointInput::Log(path)),
        (None, Some(topic)) => Some(JointInput::Topic(topic)),
        (None, None) => None,
    };
    let placement = match joints {
        Some(joints) => Some(placement_model(args, &config, joints, &inputs, &pipeline)?),
        None => {
            anyhow::ensure!(
                args.robot.is_none() && args.path.is_none() && args.joint_unit.is_none(),
                "--robot, --path and --joint-unit need --joints or --joint-topic"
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
    let stop = super::interrupt_flag()?;
    let total = source.len_hint().unwrap_or(0) as u64;
    let bar = super::progress_bar(total, args.quiet, "{spinner} {pos}/{len} frames [{bar:40}] {per_sec} eta {eta}");
    let run = FolderRun {
        overlay_every: args.overlay,
        placement: placement.as_ref(),
        planned_path: planned_path.as_ref(),
        ekf: args.ekf,
        wire_angles: wire_angles.as_ref(),
        resume: args.resume,
        stop: Some(stop.as_ref()),
    };
    let outputs = measure_into_folder(source.as_mut(), &pipeline, &config, &args.out, &run, info, &mut |done| {
        bar.set_position(done as u64)
    })
    .map_err(|e| match e {
        beadscope::recording::RunError::Interrupted { .. } => anyhow::Error::new(super::Interrupted(format!(
            "measuring {}: {e} (the run is kept in {})",
            args.input.display(),
            args.out.display()
        ))),
        beadscope::recording::RunError::Resume { .. } => anyhow::Error::new(e),
        e => anyhow::Error::new(super::RunFailed(format!("measuring {}: {e}", args.input.display()))),
    })?;
    bar.finish_and_clear();
    if !args.quiet {
        print_outputs(&outputs, &config);
    }
    warn(args, placement.as_ref(), &outputs.summary);
    Ok(outputs.summary)
}

/// What the run's manifest records of its inputs and options.
pub(super) fn run_info(args: &MeasureArgs) -> anyhow::Result<RunInfo> {
    let mut inputs = vec![InputStamp::of("recording", &args.input)?, InputStamp::of("config", &args.config)?];
    let optional = [("joints", &args.joints), ("path", &args.path), ("wire_angles", &args.wire_angle)];
    for (role, path) in optional {
        if let Some(p) = path {
            inputs.push(InputStamp::of(role, p)?);
        }
    }
    let config_bytes =
        std::fs::read(&args.config).with_context(|| format!("cannot read config {}", args.config.display()))?;
    let config = Config::load(&args.config)?;
    // The arm's URDF, when the frames are placed with one: a changed file changes the run.
    if args.joints.is_some() || args.joint_topic.is_some() {
        if let Some(urdf) = urdf_of(&args.config, args.robot.as_deref(), &config) {
            inputs.push(InputStamp::of("urdf", &urdf)?);
        }
    }
    let mut options = std::collections::BTreeMap::new();
    let mut put = |k: &str, v: Option<String>| {
        if let Some(v) = v {
            options.insert(k.to_string(), v);
        }
    };
    put("fps", args.fps.map(|f| f.to_string()));
    put("image_topic", args.image_topic.clone());
    put("joint_topic", args.joint_topic.clone());
    put("overlay", args.overlay.map(|n| n.to_string()));
    put("robot", args.robot.clone());
    put("joint_unit", args.joint_unit.map(|u| format!("{u:?}").to_lowercase()));
    put("ekf", args.ekf.then(|| "true".to_string()));
    // The width correction the run applies, so that `calibrate` can take it off again.
    options.extend(config.calibration.to_options());
    // The spec it judged by, so that `check` and `report` judge by the same.
    options.extend(config.spec.to_options());
    Ok(RunInfo {
        command: "measure".to_string(),
        inputs,
        config_fnv1a64: Some(format!("{:016x}", fnv1a64(&config_bytes))),
        options,
        summary: serde_json::Value::Null,
    })
}

/// Exit 1 when some frames could not be read.
pub(super) fn status(summary: &RunSummary) -> super::Status {
    if summary.unread_frames() > 0 {
        super::Status::SomeFailed
    } else {
        super::Status::AllGood
    }
}

/// Warnings on stderr, even with `--quiet`: unreadable frames, and the joint log's trouble
/// (its coverage of the recording, duplicates, a time column in milliseconds).
fn warn(args: &MeasureArgs, placement: Option<&PlacementModel>, summary: &RunSummary) {
    let bad = summary.unread_frames();
    if bad > 0 {
        eprintln!(
            "warning: {} of {} frames of {} could not be read (their rows in width.csv say why)",
            bad,
            summary.frames,
            args.input.display()
        );
    }
    let (Some(model), Some((first, last))) = (placement, summary.time_span_s) else { return };
    let outside = summary.joint_reasons.get("joints_outside_log").copied().unwrap_or(0);
    let log = args.joints.as_deref().map_or_else(|| "joint topic".to_string(), |p| p.display().to_string());
    for w in model.joints().warnings(first, last, outside) {
        eprintln!("warning: joint log {log}: {w}");
    }
}

/// The summary, the beads and the step-over, and the files written.
fn print_outputs(outputs: &FolderOutputs, config: &Config) {
    let summary = &outputs.summary;
    if !config.calibration.is_identity() {
        println!("{}", config.calibration.summary());
    }
    print_summary(summary, &outputs.width_csv);
    if let Some(path) = &outputs.placement_csv {
        println!("wrote {}", path.display());
    }
    if summary.beads.len() > 1 {
        print_beads(summary, config.layer.previous_bead_side == PreviousBeadSide::Auto);
    }
    println!("wrote {}", outputs.beads_csv.display());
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
    if let Some(path) = &outputs.layer_csv {
        println!("wrote {}", path.display());
    }
    if let Some(findings) = &outputs.spec {
        print_spec(findings, &outputs.width_csv);
    }
}

/// The verdict against `[spec]` in one line, and where the segments are.
fn print_spec(findings: &beadscope::recording::defects::SpecFindings, width_csv: &std::path::Path) {
    println!("{}", super::check::verdict_line(findings));
    for key in &findings.unchecked {
        eprintln!("warning: spec.{key} not checked: it needs placement (measure --joints)");
    }
    println!("wrote {}", width_csv.with_file_name("defects.csv").display());
}

/// One line per bead: its span, valid share, steady width and pattern (W1 or W2, and with
/// `auto` the frames' vote).
fn print_beads(summary: &RunSummary, auto: bool) {
    println!("{} beads:", summary.beads.len());
    for (b, side) in summary.beads.iter().zip(&summary.sides) {
        let w = b.steady_mean_mm.or(b.mean_width_mm).map_or("-".to_string(), |w| format!("{w:.3} mm"));
        let pattern = match (side.side, auto && b.bead >= 2) {
            (None, false) => "W1".to_string(),
            (Some(s), false) => format!("W2, earlier bead on the {}", s.code()),
            (None, true) => format!("W1 (auto: no earlier bead in {} of {} frames)", side.agreeing, side.voting),
            (Some(s), true) => {
                format!("W2, earlier bead on the {} (auto: {} of {} frames)", s.code(), side.agreeing, side.voting)
            }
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
    if !s.joint_reasons.is_empty() {
        let list: Vec<String> = s.joint_reasons.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!("  without joints (placement.csv): {}", list.join(", "));
    }
    println!("wrote {}", csv_path.display());
}
