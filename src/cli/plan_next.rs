//! `beadscope plan-next`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use beadscope::base::table::read_rows;
use beadscope::config::spec::SpecParams;
use beadscope::config::Config;
use beadscope::io::sink::set::{InputStamp, Manifest};
use beadscope::kinematics::joints::JointLog;
use beadscope::kinematics::placement::PlacementRow;
use beadscope::layer::bead_geometry::OverlapModel;
use beadscope::quality::plan::{plan_next, tcp_path, Deposition, NextPass, PassSide, PlanInputs, PlanParams};
use beadscope::quality::PlanError;
use beadscope::recording::WidthRow;

use super::JointUnitArg;

/// The name of the planned path in a run's set.
const NEXT_PATH: &str = "next_path.csv";

/// `--model`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelArg {
    /// Flat overlapping model (Xiong): step-over 0.667 w.
    Flat,
    /// Tangent overlapping model (Ding): step-over 0.738 w.
    Tangent,
}

/// `--side`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PassSideArg {
    /// Left of the bead looking along its travel from above (the substrate normal's side).
    Left,
    /// Right of it.
    Right,
}

/// Arguments of `beadscope plan-next`.
#[derive(clap::Args, Debug)]
pub struct PlanNextArgs {
    /// The folder `beadscope measure --joints` wrote (width.csv, placement.csv, run.json).
    #[arg(value_name = "OUT")]
    pub out_dir: PathBuf,
    /// The joint log the run was placed with: bead K's TCP path orders and orients it.
    #[arg(long, value_name = "JOINTS.csv")]
    pub joints: PathBuf,
    /// The overlapping model whose optimum step-over is planned.
    #[arg(long, value_enum, default_value_t = ModelArg::Flat)]
    pub model: ModelArg,
    /// The bead planned from, 1-based (default: the run's last bead).
    #[arg(long, value_name = "K")]
    pub bead: Option<usize>,
    /// The side of bead K the next pass goes to (default: away from the earlier beads; needed
    /// for a bead alone).
    #[arg(long, value_enum)]
    pub side: Option<PassSideArg>,
    /// Where the path is written (default: OUT/next_path.csv, added to the run's set).
    #[arg(long, value_name = "PATH.csv")]
    pub out: Option<PathBuf>,
    /// Print the plan as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Half-width of the centerline's smoothing along the travel, mm.
    #[arg(long, default_value_t = PlanParams::default().smoothing_mm)]
    pub smoothing_mm: f64,
    /// Length of the running median of the width along the travel, mm.
    #[arg(long, default_value_t = PlanParams::default().width_window_mm)]
    pub width_window_mm: f64,
    /// Wire feed speed, m/min: with --wire-mm, the deposited area (eq. 3.11) gives heights
    /// and overlap areas.
    #[arg(long, requires = "wire_mm")]
    pub wfs_m_min: Option<f64>,
    /// Wire diameter, mm.
    #[arg(long, requires = "wfs_m_min")]
    pub wire_mm: Option<f64>,
    /// Travel speed for eq. 3.11, mm/s (default: bead K's measured mean).
    #[arg(long, requires = "wfs_m_min")]
    pub ts_mm_s: Option<f64>,
    /// Deposition efficiency, 0 to 1.
    #[arg(long, default_value_t = 1.0)]
    pub efficiency: f64,
}

/// Plans the next pass, writes its path and prints the prediction.
pub fn run(args: &PlanNextArgs) -> anyhow::Result<()> {
    let params = plan_params(args)?;
    let out_dir = args.out_dir.as_path();
    let manifest = Manifest::open(out_dir)?;
    let width_path = manifest
        .trusted(out_dir, "width.csv")?
        .with_context(|| format!("{}: not in the run's set", out_dir.join("width.csv").display()))?;
    let placement_path = manifest.trusted(out_dir, "placement.csv")?.with_context(|| {
        format!(
            "{}: not in the run's set (measure with --joints places the beads)",
            out_dir.join("placement.csv").display()
        )
    })?;
    let width: Vec<WidthRow> = read_rows(&width_path)?;
    let placement: Vec<PlacementRow> = read_rows(&placement_path)?;
    anyhow::ensure!(
        placement.iter().any(|p| p.valid == 1),
        "{}: no valid row (no centerline point was placed)",
        placement_path.display()
    );
    let (config_path, config) = run_config(&manifest, out_dir)?;
    check_joints(&manifest, &args.joints);
    let robot = manifest.options.get("robot").map(String::as_str);
    let unit = match manifest.options.get("joint_unit").map(String::as_str) {
        Some("deg") => Some(JointUnitArg::Deg),
        Some("rad") => Some(JointUnitArg::Rad),
        _ => None,
    };
    let (chain, joint_params) = super::measure::arm_and_joint_params(&config_path, robot, unit, &config)?;
    let log = JointLog::read(&args.joints, &joint_params, chain.dof())?;
    let tcp = tcp_path(&chain, &log, &config.tcp);
    let up = nalgebra::Unit::new_normalize(nalgebra::Vector3::from(config.substrate.normal));
    let spec = spec_of(&manifest, &config);
    let params = PlanParams { width_nominal_mm: spec.width_nominal_mm, ..params };
    let plan =
        plan_next(&PlanInputs { width: &width, placement: &placement, tcp: &tcp, up }, &params).map_err(|e| {
            // The points a bead lacks are rows of placement.csv: the message names the file.
            match e {
                PlanError::TooFewPoints { .. } => anyhow::Error::new(e).context(placement_path.display().to_string()),
                e => anyhow::Error::new(e),
            }
        })?;
    let written = write_path(args, out_dir, &manifest, &plan)?;
    if let Some(l) = plan.layer_side {
        eprintln!(
            "warning: the layer grows to the {} of bead {}; planned to the {} as --side says",
            code(l),
            plan.bead,
            code(plan.side)
        );
    }
    if args.json {
        let mut v = serde_json::to_value(&plan)?;
        v["path_csv"] = serde_json::json!(written.display().to_string());
        v["path_points"] = serde_json::json!(plan.path.len());
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_plan(&plan, &written);
    }
    Ok(())
}

/// The flags as the library's params, each checked with a message naming it.
fn plan_params(args: &PlanNextArgs) -> anyhow::Result<PlanParams> {
    for (name, v) in [("--smoothing-mm", args.smoothing_mm), ("--width-window-mm", args.width_window_mm)] {
        anyhow::ensure!(v > 0.0 && v <= 1000.0, "{name} {v}: must be a positive length up to 1000 mm");
    }
    anyhow::ensure!(args.bead != Some(0), "--bead 0: beads are numbered from 1");
    for (name, v) in [("--wfs-m-min", args.wfs_m_min), ("--wire-mm", args.wire_mm), ("--ts-mm-s", args.ts_mm_s)] {
        if let Some(v) = v {
            anyhow::ensure!(v > 0.0 && v.is_finite(), "{name} {v}: must be a positive number");
        }
    }
    anyhow::ensure!(
        args.efficiency > 0.0 && args.efficiency <= 1.0,
        "--efficiency {}: must be in (0, 1]",
        args.efficiency
    );
    let deposition = args.wfs_m_min.zip(args.wire_mm).map(|(wfs_m_min, wire_mm)| Deposition {
        wfs_m_min,
        wire_mm,
        efficiency: args.efficiency,
        travel_speed_mm_s: args.ts_mm_s,
    });
    Ok(PlanParams {
        model: match args.model {
            ModelArg::Flat => OverlapModel::Flat,
            ModelArg::Tangent => OverlapModel::Tangent,
        },
        bead: args.bead,
        side: args.side.map(|s| match s {
            PassSideArg::Left => PassSide::Left,
            PassSideArg::Right => PassSide::Right,
        }),
        smoothing_mm: args.smoothing_mm,
        width_window_mm: args.width_window_mm,
        deposition,
        ..PlanParams::default()
    })
}

/// The config the run was measured with, as its manifest names it (a warning if it changed
/// since): its arm, TCP, substrate and spec.
fn run_config(manifest: &Manifest, out_dir: &Path) -> anyhow::Result<(PathBuf, Config)> {
    let stamp = manifest
        .inputs
        .iter()
        .find(|i| i.role == "config")
        .with_context(|| format!("{}: names no config", out_dir.join("run.json").display()))?;
    let path = PathBuf::from(&stamp.path);
    let config = Config::load(&path).with_context(|| format!("the run's config (run.json) {}", path.display()))?;
    if !stamp.unchanged() {
        eprintln!("warning: the run's config {} changed since the run", path.display());
    }
    Ok((path, config))
}

/// Warns when `joints` is not the log the run was placed with.
fn check_joints(manifest: &Manifest, joints: &Path) {
    let Some(recorded) = manifest.inputs.iter().find(|i| i.role == "joints") else { return };
    let same = InputStamp::of("joints", joints).is_ok_and(|now| {
        now.path == recorded.path || (now.bytes == recorded.bytes && now.mtime_unix_ns == recorded.mtime_unix_ns)
    });
    if !same {
        eprintln!("warning: {} is not the joint log the run was placed with ({})", joints.display(), recorded.path);
    }
}

/// The spec the run recorded in its manifest, else its config's.
fn spec_of(manifest: &Manifest, config: &Config) -> SpecParams {
    let recorded = manifest.options.iter().any(|(k, _)| k.starts_with("spec."));
    let from_manifest = SpecParams::from_options(&manifest.options);
    match (recorded, from_manifest) {
        (true, Some(spec)) => spec,
        _ => config.spec,
    }
}

/// Writes the path: into the run's set by default, else to `--out`; returns where.
fn write_path(args: &PlanNextArgs, out_dir: &Path, manifest: &Manifest, plan: &NextPass) -> anyhow::Result<PathBuf> {
    let default = out_dir.join(NEXT_PATH);
    let failed = |e: beadscope::io::SinkError| anyhow::Error::new(super::RunFailed(format!("writing the path: {e}")));
    // Where --out lands, whatever way it is written (`OUT/./next_path.csv`, a link to OUT).
    let resolved = |p: &Path| -> Option<PathBuf> {
        let parent = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        Some(parent.canonicalize().ok()?.join(p.file_name()?))
    };
    let in_set = |p: &Path| -> Option<String> {
        let (p, out) = (resolved(p)?, out_dir.canonicalize().ok()?);
        let name = p.file_name()?.to_string_lossy().into_owned();
        (p.parent()? == out).then_some(name)
    };
    match &args.out {
        Some(path) if in_set(path).as_deref() != Some(NEXT_PATH) => {
            if let Some(name) = in_set(path).filter(|n| manifest.entry(n).is_some() || n == "run.json") {
                anyhow::bail!("--out {}: {name} is a file of the run's set; give another name", path.display());
            }
            beadscope::io::sink::csv::write_all(path, &plan.path).map_err(failed)?;
            Ok(path.clone())
        }
        _ => {
            manifest
                .amend(out_dir, |staging| {
                    beadscope::io::sink::csv::write_all(&staging.path(NEXT_PATH), &plan.path)?;
                    staging.add(NEXT_PATH, Some(plan.path.len() as u64))
                })
                .map_err(failed)?;
            Ok(default)
        }
    }
}

fn code(side: PassSide) -> &'static str {
    match side {
        PassSide::Left => "left",
        PassSide::Right => "right",
    }
}

/// The plan as text.
fn print_plan(plan: &NextPass, written: &Path) {
    use beadscope::quality::plan::SideSource;
    let model = match plan.model {
        OverlapModel::Flat => "flat",
        OverlapModel::Tangent => "tangent",
    };
    let why = match plan.side_from {
        SideSource::Given => "as given",
        SideSource::EarlierBeads => "away from the earlier beads",
        SideSource::LaterBeads => "towards the later beads",
    };
    let f = |v: Option<f64>, unit: &str| v.map_or("-".to_string(), |v| format!("{v:.3} {unit}"));
    println!(
        "next pass after bead {}: to the {} ({why}), {} model, {} placed points ({} beyond the TCP path left out)",
        plan.bead,
        code(plan.side),
        model,
        plan.points,
        plan.points_beyond
    );
    println!(
        "  mean width {:.3} mm, mean step-over {:.3} mm ({:.3} w)",
        plan.mean_width_mm, plan.mean_step_over_mm, plan.overlap.step_over_ratio
    );
    let o = &plan.overlap;
    println!(
        "  flat model: overlap {:.1} % of a bead's cross-section{}",
        100.0 * o.overlap_share,
        match (o.overlap_mm2, o.valley_mm2, o.bead_height_mm) {
            (Some(a), Some(v), Some(h)) =>
                format!(", {a:.3} mm² against a valley of {v:.3} mm² (bead height {h:.3} mm)"),
            _ => String::new(),
        }
    );
    let l = &plan.layer;
    println!(
        "  layer of {} bead(s): width {:.3} mm{}, height {}; with the next pass: width {:.3} mm, height {}",
        l.beads,
        l.width_mm,
        l.step_over_mm.map_or(String::new(), |d| format!(" (step-over {d:.3} mm)")),
        f(l.height_mm, "mm"),
        l.width_after_mm,
        f(l.height_after_mm, "mm")
    );
    if let Some(d) = &l.design {
        println!(
            "  design (nominal {:.3} mm, step-over {:.3} mm): width {:.3} mm, with the next pass {:.3} mm, height {}",
            d.width_nominal_mm,
            d.step_over_mm,
            d.width_mm,
            d.width_after_mm,
            f(d.height_mm, "mm")
        );
    }
    println!("wrote {} ({} points)", written.display(), plan.path.len());
}
