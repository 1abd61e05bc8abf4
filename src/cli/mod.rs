//! Arguments (clap derive) and the commands they run. Nothing here is part of the library.

mod batch;
mod calibrate;
mod check;
mod compare;
mod demo;
mod estimate;
mod fk;
mod geometry;
mod inspect;
mod measure;
mod plan_next;
mod report;
mod synth;
mod watch;

use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};

/// Bead width, centerline and placement from passive-vision recordings of wire arc
/// additive manufacturing (WAAM).
#[derive(Parser, Debug)]
#[command(name = "beadscope", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Measure bead width and centerline in a recording (a frame folder, a video, a ROS 1 bag
    /// or an MCAP file); writes OUT/width.csv, beads.csv (and placement.csv with joints).
    Measure(MeasureArgs),
    /// List what an input holds: a folder's frames, a video's stream, a bag's topics.
    Inspect(InspectArgs),
    /// Follow a folder the camera writes into: measure each frame once it is complete,
    /// append its row to OUT/width.csv and print it.
    Watch(watch::WatchArgs),
    /// Print a complete default config with comments.
    Config,
    /// Render a synthetic recording with ground truth (frames, config.toml, truth.csv).
    Synth(SynthArgs),
    /// Render a recording, measure it and compare with the truth.
    Demo(DemoArgs),
    /// Forward kinematics: print the tool0 pose and manipulability as JSON.
    Fk(FkArgs),
    /// Run the placement EKF over observations: OBS.csv in, EST.csv out.
    Ekf(EkfArgs),
    /// Simulate a deposition with an independent wire feeder and two cameras (section 6.4).
    Simulate(SimulateArgs),
    /// Bead cross-section models (chapter 3): area, model heights, step-over; JSON.
    Geometry(GeometryArgs),
    /// Compare vision widths with macrograph cuts; writes comparison.csv beside width.csv.
    Compare(CompareArgs),
    /// Fit the width correction (scale, offset) of vision widths to reference widths
    /// (macrograph cuts, a gauge) and print its [calibration] table.
    Calibrate(CalibrateArgs),
    /// Judge a run's outputs against a [spec] (the run's config's, or --spec): a verdict per
    /// bead and for the layer; exit 0 in spec, 1 out of spec, 3 outputs incomplete.
    Check(check::CheckArgs),
    /// One self-contained HTML report of a measured folder (plots also as SVG and PNG).
    Report(ReportArgs),
    /// Plan the next pass of a layer from a measured bead: its centerline offset by the
    /// optimum step-over of its width; writes OUT/next_path.csv.
    PlanNext(plan_next::PlanNextArgs),
    /// Measure every recording under ROOT (a folder with beadscope.toml beside its frames,
    /// video or bag), in parallel; writes OUT_ROOT/<recording>/ and OUT_ROOT/batch.csv.
    Batch(batch::BatchArgs),
}

/// Arguments of `beadscope inspect`.
#[derive(clap::Args, Debug)]
pub struct InspectArgs {
    /// A frame folder, a video file, a ROS 1 bag or an MCAP file.
    #[arg(value_name = "INPUT")]
    pub input: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `beadscope report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The folder `beadscope measure --out` wrote (width.csv; beads.csv, placement.csv,
    /// layer.csv, comparison.csv and overlay/ when there).
    pub out_dir: PathBuf,
    /// The planned path (CSV x_mm,y_mm[,z_mm]) to draw under the placement.
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// A TOML file with a `[spec]` table (a config file will do) to judge the run by; without
    /// it, the spec of the config the run used (recorded in its run.json), if any.
    #[arg(long, value_name = "S.toml")]
    pub spec: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Arguments of `beadscope compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// A width.csv from `beadscope measure` (placement.csv beside it gives the distances).
    #[arg(long, value_name = "OUT_DIR/width.csv")]
    pub width: PathBuf,
    /// Macrograph cuts: section,width_mm and time_s or distance_mm.
    #[arg(long = "macro", value_name = "MACRO.csv")]
    pub macro_csv: PathBuf,
    /// Frames within this length around a cut are averaged, mm.
    #[arg(long, default_value_t = 2.0)]
    pub window_mm: f64,
    /// Travel speed for the distances when there is no placement.csv, mm/s.
    #[arg(long)]
    pub travel_speed_mm_s: Option<f64>,
    /// Print nothing but errors and warnings.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Arguments of `beadscope calibrate`.
#[derive(clap::Args, Debug)]
pub struct CalibrateArgs {
    /// A width.csv from `beadscope measure` (placement.csv beside it gives the distances).
    #[arg(long, value_name = "OUT_DIR/width.csv")]
    pub width: PathBuf,
    /// Reference widths: section,width_mm and time_s or distance_mm (macrograph cuts, or
    /// a gauge of known width filmed as a recording).
    #[arg(long = "macro", value_name = "MACRO.csv")]
    pub macro_csv: PathBuf,
    /// The correction fitted: offset (scale 1), scale (offset 0) or both.
    #[arg(long, value_enum, default_value_t = CalibrationModelArg::Affine)]
    pub model: CalibrationModelArg,
    /// Frames within this length around a cut are averaged, mm.
    #[arg(long, default_value_t = 2.0)]
    pub window_mm: f64,
    /// Travel speed for the distances when there is no placement.csv, mm/s.
    #[arg(long)]
    pub travel_speed_mm_s: Option<f64>,
    /// Standard uncertainty of every reference width, mm.
    #[arg(long, default_value_t = 0.01)]
    pub ref_u_mm: f64,
    /// Add (or replace) the [calibration] table in this config file, keeping the rest of it.
    #[arg(long, value_name = "CONFIG")]
    pub write: Option<PathBuf>,
    /// Print nothing but errors and warnings.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `calibrate --model`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrationModelArg {
    /// `width = uncalibrated + offset_mm`.
    Offset,
    /// `width = scale · uncalibrated`.
    Scale,
    /// `width = scale · uncalibrated + offset_mm`.
    Affine,
}

/// Arguments of `beadscope geometry`.
#[derive(clap::Args, Debug)]
pub struct GeometryArgs {
    /// Wire feed speed, m/min.
    #[arg(long)]
    pub wfs_m_min: f64,
    /// Travel speed, mm/s.
    #[arg(long)]
    pub ts_mm_s: f64,
    /// Wire diameter, mm.
    #[arg(long)]
    pub wire_mm: f64,
    /// Bead width, mm: the model heights and the step-over distances need it.
    #[arg(long)]
    pub width_mm: Option<f64>,
    /// Deposition efficiency, 0 to 1 (1: no material loss).
    #[arg(long, default_value_t = 1.0)]
    pub efficiency: f64,
    /// A measured cross-section, CSV x_mm,y_mm (height above the substrate): its width,
    /// height and area, and each model's error ER (eq. 3.12).
    #[arg(long, value_name = "PROFILE.csv")]
    pub profile: Option<PathBuf>,
}

/// `--integrator`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratorArg {
    /// Euler (eq. 5.9).
    Euler,
    /// Second-order Runge–Kutta (eq. 5.10).
    Rk2,
}

impl IntegratorArg {
    /// The library's integrator.
    pub fn to_lib(self) -> beadscope::estimation::unicycle::Integrator {
        match self {
            IntegratorArg::Euler => beadscope::estimation::unicycle::Integrator::Euler,
            IntegratorArg::Rk2 => beadscope::estimation::unicycle::Integrator::Rk2,
        }
    }
}

/// Arguments of `beadscope ekf`.
#[derive(clap::Args, Debug)]
pub struct EkfArgs {
    /// Observations: t_s,v_mm_s,omega_rad_s,z_x_mm,z_y_mm,z_theta_rad (empty z: not measured).
    #[arg(long, value_name = "OBS.csv")]
    pub input: PathBuf,
    /// Estimates: t_s,x_mm,y_mm,theta_rad,p_xx,p_yy,p_tt.
    #[arg(long, value_name = "EST.csv")]
    pub out: PathBuf,
    /// Unicycle discretisation (default: the config's, else rk2).
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// A config whose [ekf] table sets the covariances (a file with only [ekf] will do).
    #[arg(long, short)]
    pub config: Option<PathBuf>,
}

/// `--trajectory`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrajectoryArg {
    /// 100 mm straight.
    Linear,
    /// A half circle of radius 50 mm.
    Circular,
}

/// The simulation's defaults, which `simulate`'s flags start from.
fn simulation_defaults() -> beadscope::estimation::simulation::SimulationParams {
    use beadscope::estimation::{simulation::SimulationParams, simulation::Trajectory, unicycle::Integrator};
    SimulationParams::new(Trajectory::Linear, Integrator::Rk2, 1)
}

/// Arguments of `beadscope simulate`.
#[derive(clap::Args, Debug)]
pub struct SimulateArgs {
    /// The planned path.
    #[arg(long, value_enum, default_value_t = TrajectoryArg::Linear)]
    pub trajectory: TrajectoryArg,
    /// Unicycle discretisation.
    #[arg(long, value_enum, default_value_t = IntegratorArg::Rk2)]
    pub integrator: IntegratorArg,
    /// Seed of the wire deflection and the camera noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Travel speed, mm/s (1.66 to 16).
    #[arg(long, default_value_t = simulation_defaults().travel_speed_mm_s)]
    pub speed_mm_s: f64,
    /// Output folder: simulation.csv, summary.json.
    #[arg(long, short)]
    pub out: PathBuf,
}

/// Arguments of `beadscope measure`.
#[derive(clap::Args, Debug)]
#[command(group = clap::ArgGroup::new("joint_source").args(["joints", "joint_topic"]))]
pub struct MeasureArgs {
    /// The recording: a folder of .png/.tif frames (sorted by the number in their names), a
    /// video file (anything ffmpeg reads), a ROS 1 bag or a ROS 2 MCAP file, told apart by
    /// their content.
    #[arg(value_name = "INPUT")]
    pub input: PathBuf,
    /// Config file (TOML); `beadscope config` prints a complete one.
    #[arg(long, short)]
    pub config: PathBuf,
    /// Output folder; width.csv (and overlay/) go here.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Frame rate, frames/s; without it, times come from the input (timestamps.csv beside
    /// frames, else 55; a video's own timestamps; a bag's header stamps).
    #[arg(long)]
    pub fps: Option<f64>,
    /// The bag topic of the images (sensor_msgs/Image or CompressedImage); `beadscope
    /// inspect` lists a bag's topics.
    #[arg(long, value_name = "TOPIC")]
    pub image_topic: Option<String>,
    /// The bag topic of the joints (sensor_msgs/JointState): places every frame as --joints
    /// does, on the bag's clock.
    #[arg(long, value_name = "TOPIC", conflicts_with = "joints")]
    pub joint_topic: Option<String>,
    /// Write every Nth frame annotated into OUT/overlay/.
    #[arg(long, value_name = "N")]
    pub overlay: Option<usize>,
    /// No progress bar and no summary.
    #[arg(long, short)]
    pub quiet: bool,
    /// Joint log (plain `time_s,j1..` or `rostopic echo -p /joint_states`): places every
    /// frame in the robot's base frame, writes OUT/placement.csv.
    #[arg(long, value_name = "J.csv")]
    pub joints: Option<PathBuf>,
    /// The arm: kr90_r2700, kr90_r2900, hp20d, or a .urdf file (default: the config's [robot]).
    #[arg(long, value_name = "NAME|FILE.urdf")]
    pub robot: Option<String>,
    /// Unit of a plain joint log (overrides [joints] unit).
    #[arg(long, value_enum)]
    pub joint_unit: Option<JointUnitArg>,
    /// Planned path (CSV x_mm,y_mm[,z_mm], base frame) for deviation_mm; default: the TCP path.
    #[arg(long, value_name = "PATH.csv")]
    pub path: Option<PathBuf>,
    /// Run the placement EKF over the placed centerline: placement.csv gains est_x_mm, est_y_mm.
    #[arg(long, requires = "joint_source")]
    pub ekf: bool,
    /// Wire-angle series (CSV time_s,wire_angle_deg, the frames' clock): heading measurements for --ekf.
    #[arg(long, value_name = "W.csv", requires = "ekf")]
    pub wire_angle: Option<PathBuf>,
    /// Go on with the run a Ctrl-C or a kill interrupted in OUT (same input, config and
    /// options), from its saved rows: no frame is measured twice or lost.
    #[arg(long)]
    pub resume: bool,
}

/// `--joint-unit`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointUnitArg {
    /// Degrees.
    Deg,
    /// Radians.
    Rad,
}

/// Arguments of `beadscope fk`.
#[derive(clap::Args, Debug)]
pub struct FkArgs {
    /// The arm: kr90_r2700, kr90_r2900, hp20d, or a .urdf file.
    #[arg(long, value_name = "NAME|FILE.urdf")]
    pub robot: String,
    /// Joint angles in degrees, controller values, comma-separated (A1..A6).
    #[arg(long, value_name = "A1,A2,..", allow_hyphen_values = true, value_delimiter = ',', required = true)]
    pub joints_deg: Vec<f64>,
    /// URDF chain start.
    #[arg(long, default_value = "base_link")]
    pub base_link: String,
    /// URDF chain end.
    #[arg(long, default_value = "tool0")]
    pub tip_link: String,
}

/// Which camera `synth` imitates.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraArg {
    /// Xiris XVC-1000: 1280×1024, 8-bit.
    Xiris,
    /// NIT Tachyon 16k: 128×128, 14-bit in 16-bit PNG.
    Nit,
    /// A 640×480 8-bit video camera (the Xiris' optics, pixels binned 2×2: 0.111 mm/px).
    Vga,
}

/// Arguments of `beadscope synth`.
#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Output folder: frames/, config.toml, truth.csv (and joints.csv, path.csv with --path).
    pub out_dir: PathBuf,
    /// Render a whole deposition by a robot along this path, with its joint log (the
    /// camera rides on the flange; --camera, --frames, widths and travel flags do not apply).
    #[arg(long, value_enum)]
    pub path: Option<PathArg>,
    /// The arm for --path.
    #[arg(long, default_value = "kr90_r2700", requires = "path")]
    pub robot: String,
    /// With --path: the camera's mount shaking, px (standard deviation along each axis of the
    /// substrate plane); the joint log does not see it. 2.236 gives the dissertation's 5 px².
    #[arg(long, value_name = "PX", requires = "path", value_parser = non_negative_px)]
    pub camera_shake_px: Option<f64>,
    /// With --path: the camera's frame rate, frames/s (default 12).
    #[arg(long, value_name = "FPS", requires = "path", value_parser = path_fps)]
    pub path_fps: Option<f64>,
    /// With --path: plant a defect on every pass, KIND:FROM_MM:TO_MM:AMOUNT_MM along the path
    /// from the pass's start: `narrow` and `wide` change the width by the amount, `wander`
    /// moves the centerline left by it (negative: right); `fumes:FROM_MM:TO_MM` covers the
    /// measuring line with a dense cloud. Repeatable.
    #[arg(long, value_name = "KIND:FROM:TO:AMOUNT", requires = "path", value_parser = planted_defect)]
    pub defect: Vec<beadscope::synth::deposition::PlantedDefect>,
    #[command(flatten)]
    pub scene: SceneArgs,
}

/// A frame rate of 1 to 1000 frames/s.
fn path_fps(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && (1.0..=1000.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!("{v} is not 1 to 1000 frames/s")),
        Err(e) => Err(e.to_string()),
    }
}

/// `KIND:FROM_MM:TO_MM[:AMOUNT_MM]` of `synth --defect`.
fn planted_defect(text: &str) -> Result<beadscope::synth::deposition::PlantedDefect, String> {
    use beadscope::synth::deposition::{PlantedDefect, PlantedKind};
    let parts: Vec<&str> = text.split(':').collect();
    let kind = match parts.first().copied() {
        Some("narrow") => PlantedKind::Narrow,
        Some("wide") => PlantedKind::Wide,
        Some("wander") => PlantedKind::Wander,
        Some("fumes") => PlantedKind::Fumes,
        other => return Err(format!("{}: the kind is narrow, wide, wander or fumes", other.unwrap_or(""))),
    };
    let number = |i: usize, what: &str| -> Result<f64, String> {
        let cell = parts.get(i).ok_or(format!("{text}: needs {what} (KIND:FROM:TO[:AMOUNT])"))?;
        match cell.parse::<f64>() {
            Ok(v) if v.is_finite() && v.abs() <= 10_000.0 => Ok(v),
            _ => Err(format!("{text}: {what} `{cell}` is not a number within ±10000 mm")),
        }
    };
    let (from_mm, to_mm) = (number(1, "FROM")?, number(2, "TO")?);
    if from_mm >= to_mm {
        return Err(format!("{text}: FROM must be before TO"));
    }
    let amount_mm = match (kind, parts.len()) {
        (PlantedKind::Fumes, 3) => 0.0,
        (PlantedKind::Fumes, _) => return Err(format!("{text}: fumes takes no amount (fumes:FROM:TO)")),
        (_, 4) => number(3, "AMOUNT")?,
        _ => return Err(format!("{text}: {}:FROM:TO:AMOUNT", parts[0])),
    };
    if matches!(kind, PlantedKind::Narrow | PlantedKind::Wide) && amount_mm < 0.0 {
        return Err(format!("{text}: the amount is how much narrower or wider, 0 mm or more"));
    }
    Ok(PlantedDefect { kind, from_mm, to_mm, amount_mm })
}

/// A finite length of 0 px or more.
fn non_negative_px(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=100.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!("{v} is not 0 to 100 px")),
        Err(e) => Err(e.to_string()),
    }
}

/// `synth --path`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathArg {
    /// 80 mm straight, the torch turned 20° off the path.
    Line,
    /// A 105 mm arc of radius 60 mm, the torch turning with the path.
    Circle,
}

/// The synthetic scene's defaults (the Xiris camera), which `synth`'s and `demo`'s flags
/// start from.
fn scene_defaults() -> beadscope::synth::SynthParams {
    beadscope::synth::SynthParams::new(beadscope::synth::SynthCamera::Xiris)
}

/// What to render.
#[derive(clap::Args, Debug)]
pub struct SceneArgs {
    /// Camera to imitate.
    #[arg(long, value_enum, default_value_t = CameraArg::Xiris)]
    pub camera: CameraArg,
    /// Number of frames.
    #[arg(long, default_value_t = scene_defaults().frames)]
    pub frames: usize,
    /// Seed; the same seed renders the same recording.
    #[arg(long, default_value_t = scene_defaults().seed)]
    pub seed: u64,
    /// Frame rate, frames/s.
    #[arg(long, default_value_t = scene_defaults().fps)]
    pub fps: f64,
    /// Bead width before the wire-feed step, mm.
    #[arg(long, default_value_t = scene_defaults().width_mm)]
    pub width_mm: f64,
    /// Bead width after the step, mm (same as --width-mm for a constant bead).
    #[arg(long, default_value_t = scene_defaults().step_width_mm)]
    pub step_width_mm: f64,
    /// Centerline wander amplitude, mm.
    #[arg(long, default_value_t = scene_defaults().wander_mm)]
    pub wander_mm: f64,
    /// Travel direction in the image, degrees (90 = +v; the default is tilted 3°).
    #[arg(long, default_value_t = scene_defaults().travel_direction_deg)]
    pub travel_deg: f64,
    /// Share of frames that are short-circuit flashes.
    #[arg(long, default_value_t = scene_defaults().saturation_rate)]
    pub saturation_rate: f64,
    /// Leave out the earlier bead beside the current one.
    #[arg(long)]
    pub no_neighbour: bool,
    /// Leave out every noise source (a clean analytic recording).
    #[arg(long)]
    pub no_noise: bool,
    /// Beads of a layer, each --frames long (the first W1, the later ones W2 beside it).
    #[arg(long, default_value_t = 1)]
    pub beads: usize,
    /// Arc-off frames between beads.
    #[arg(long, default_value_t = 30)]
    pub gap_frames: usize,
    /// Layers of --beads beads each (a pad: every later layer lies on the earlier one).
    #[arg(long, default_value_t = 1)]
    pub layers: usize,
    /// Distance between adjacent beads' centerlines, share of --width-mm (layers: 0.667).
    #[arg(long)]
    pub step_over: Option<f64>,
    /// Where a layer's earlier beads lie, as seen moving along the travel direction.
    #[arg(long, value_enum, default_value_t = SideArg::Right)]
    pub previous_side: SideArg,
    /// One bead recorded on its own beside an earlier, still lit bead on --previous-side, at
    /// 0.667 w: the earlier bead's brightness over the substrate as a share of the current
    /// bead's, 0 to 1 (with its halo on the substrate and ripples on both beads).
    #[arg(long)]
    pub earlier_bead: Option<f64>,
    /// Edge profile: how the bead's brightness falls towards its toes, 0 (the flat dome) to 1
    /// (a half-round cap, √(1 − r²), as dark as the substrate at the toe).
    #[arg(long, default_value_t = 0.0)]
    pub edge_rounding: f64,
    /// Edge profile: the optics' blur of an edge, σ in px (default: the camera's own).
    #[arg(long)]
    pub edge_blur_px: Option<f64>,
    /// Edge profile: image lag, the share (0 to 1) of the previous frame left in each frame.
    #[arg(long, default_value_t = 0.0)]
    pub image_lag: f64,
    /// Look: the bead darker than its arc-lit surroundings (the scene's levels mirrored; the
    /// config says `polarity = "dark"`).
    #[arg(long)]
    pub dark: bool,
    /// Look: the share (0 to 1) of the bead's frames a fume plume crosses the ROI, in episodes
    /// of 20 frames; frames whose plume hides a true edge are not measurable in the truth.
    #[arg(long, default_value_t = 0.0)]
    pub plume: f64,
    /// Look: the contrast of the bead's right edge (seen along the travel), a share 0 to 1 of
    /// the bead's glow (1: both edges alike).
    #[arg(long, default_value_t = 1.0)]
    pub faint_edge: f64,
}

/// A side of the bead, as seen moving along the travel direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SideArg {
    /// The `+n` side.
    Left,
    /// The `−n` side.
    Right,
}

impl SideArg {
    /// The library's side.
    pub fn to_lib(self) -> beadscope::vision::previous_bead::BeadSide {
        match self {
            SideArg::Left => beadscope::vision::previous_bead::BeadSide::Left,
            SideArg::Right => beadscope::vision::previous_bead::BeadSide::Right,
        }
    }
}

/// Arguments of `beadscope demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Keep the recording and results here instead of a temporary folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Measure without sub-pixel edges (the dissertation's pipeline), for comparison.
    #[arg(long)]
    pub no_subpixel: bool,
    /// Measure with the bead's toe fitted to the profile across the edge as the edge
    /// (`[subpixel] edge = "toe"`) instead of the gradient maximum.
    #[arg(long, conflicts_with = "no_subpixel")]
    pub toe_edges: bool,
    /// Encode the rendered frames into an H.264 MP4 at this constant rate factor (ffmpeg's
    /// libx264, yuv420p, at the recording's frame rate; 0 to 51, 23 is ffmpeg's default) and
    /// measure the video instead of the frames; frames pair with the truth by index.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=51))]
    pub crf: Option<u8>,
    /// Measure with this `[measure] min_local_contrast` (0 to 1; 0 leaves the check out).
    #[arg(long)]
    pub min_local_contrast: Option<f64>,
    #[command(flatten)]
    pub scene: SceneArgs,
}

impl SceneArgs {
    /// The library's scene description.
    pub fn to_params(&self) -> anyhow::Result<beadscope::synth::SynthParams> {
        use beadscope::synth::{SynthCamera, SynthParams};
        anyhow::ensure!(self.frames > 0, "--frames must be at least 1");
        anyhow::ensure!(self.fps > 0.0, "--fps must be positive");
        anyhow::ensure!(self.width_mm > 0.5 && self.step_width_mm > 0.5, "bead widths must be more than 0.5 mm");
        anyhow::ensure!((0.0..=1.0).contains(&self.saturation_rate), "--saturation-rate must be 0 to 1");
        let mut p = SynthParams::new(match self.camera {
            CameraArg::Xiris => SynthCamera::Xiris,
            CameraArg::Nit => SynthCamera::Nit,
            CameraArg::Vga => SynthCamera::Vga,
        });
        p.frames = self.frames;
        p.seed = self.seed;
        p.fps = self.fps;
        p.width_mm = self.width_mm;
        p.step_width_mm = self.step_width_mm;
        p.wander_mm = self.wander_mm;
        p.travel_direction_deg = self.travel_deg;
        p.saturation_rate = self.saturation_rate;
        p.neighbour = !self.no_neighbour;
        p.noise = !self.no_noise;
        anyhow::ensure!(self.beads >= 1, "--beads must be at least 1");
        anyhow::ensure!(self.layers >= 1, "--layers must be at least 1");
        if self.beads * self.layers > 1 {
            // A layer: the earlier bead warm beside the current one (W2), arc off between beads.
            p = p.into_layer(self.beads, self.layers);
            p.gap_frames = self.gap_frames;
            p.previous_side = self.previous_side.to_lib();
        }
        if let Some(share) = self.earlier_bead {
            anyhow::ensure!(
                self.beads * self.layers == 1,
                "--earlier-bead renders a single bead (no --beads, --layers)"
            );
            anyhow::ensure!(
                share > 0.0 && share <= 1.5,
                "--earlier-bead must be in (0, 1.5] (a share of the brightness)"
            );
            p = p.beside_earlier_bead(share, self.previous_side.to_lib());
        }
        anyhow::ensure!((0.0..=1.0).contains(&self.edge_rounding), "--edge-rounding must be 0 to 1");
        anyhow::ensure!((0.0..1.0).contains(&self.image_lag), "--image-lag must be 0 to less than 1");
        if let Some(b) = self.edge_blur_px {
            anyhow::ensure!(b > 0.0 && b <= 10.0, "--edge-blur-px must be in (0, 10]");
        }
        p.edge = beadscope::synth::SynthEdge {
            rounding: self.edge_rounding,
            blur_px: self.edge_blur_px,
            lag: self.image_lag,
        };
        anyhow::ensure!((0.0..=1.0).contains(&self.plume), "--plume must be 0 to 1");
        anyhow::ensure!(
            self.faint_edge > 0.0 && self.faint_edge <= 1.0,
            "--faint-edge must be in (0, 1] (a share of the contrast)"
        );
        anyhow::ensure!(
            self.faint_edge == 1.0 || self.edge_rounding == 0.0,
            "--faint-edge does not combine with --edge-rounding"
        );
        p.look = beadscope::synth::SynthLook { dark: self.dark, plume: self.plume, faint_edge: self.faint_edge };
        if let Some(so) = self.step_over {
            anyhow::ensure!(so > 0.0 && so <= 2.0, "--step-over must be in (0, 2] (a share of the width)");
            p.step_over = so;
        }
        Ok(p)
    }
}

/// How a command that did its work ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Everything was measured or done (exit 0).
    AllGood,
    /// Some frames could not be read, or some items not matched; the output says which (exit 1).
    SomeFailed,
}

pub use check::Incomplete;

/// A failure once work had begun (outputs being written): exit 1, not 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RunFailed(pub String);

/// Parses the command line and runs the command.
pub fn run() -> anyhow::Result<Status> {
    let cli = Cli::parse();
    let done = |r: anyhow::Result<()>| r.map(|()| Status::AllGood);
    match cli.command {
        Command::Measure(args) => measure::run(&args).map(|s| measure::status(&s)),
        Command::Compare(args) => compare::run(&args),
        Command::Calibrate(args) => done(calibrate::run(&args)),
        Command::Check(args) => check::run(&args),
        Command::Report(args) => done(report::run(&args)),
        Command::Batch(args) => batch::run(&args),
        Command::Watch(args) => watch::run(&args),
        command => done(run_other(command)),
    }
}

/// The commands whose success is all or nothing.
fn run_other(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Measure(_)
        | Command::Compare(_)
        | Command::Calibrate(_)
        | Command::Check(_)
        | Command::Report(_)
        | Command::Batch(_)
        | Command::Watch(_) => Ok(()),
        Command::Inspect(args) => inspect::run(&args),

        Command::Config => {
            print!("{}", beadscope::config::DEFAULT_CONFIG_TOML);
            Ok(())
        }
        Command::Synth(args) => synth::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Fk(args) => fk::run(&args),
        Command::Ekf(args) => estimate::run_ekf(&args),
        Command::Simulate(args) => estimate::run_simulate(&args),
        Command::Geometry(args) => geometry::run(&args),
        Command::PlanNext(args) => plan_next::run(&args),
    }
}

/// The process's interrupt flag, its handler installed on first use: the first Ctrl-C, SIGINT
/// or SIGTERM sets it, and the command stops cleanly (`watch` completes its files, `measure`
/// keeps its run to be resumed); a second one ends the process at once (exit 130).
pub fn interrupt_flag() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, OnceLock};
    static FLAG: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();
    let flag = FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let set = flag.clone();
        ctrlc::set_handler(move || {
            if set.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        })
        .map(|()| flag)
        .map_err(|e| format!("cannot catch Ctrl-C and SIGTERM: {e}"))
    });
    flag.clone().map_err(anyhow::Error::msg)
}

/// A run stopped by Ctrl-C, kept to be resumed: exit 130.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// The error and its causes on one line, each cause once: the library's errors already name
/// their source in their own message ("cannot read config X: <the I/O error>").
pub fn error_message(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

/// A progress bar drawn with `template` on a terminal, hidden otherwise or when `quiet`.
pub fn progress_bar(total: u64, quiet: bool, template: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}
