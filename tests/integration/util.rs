//! Helpers shared by the integration tests.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use assert_cmd::Command;
use beadscope::recording::WidthRow;
use beadscope::synth::deposition::{write_deposition, DepositionOutput, DepositionParams, DepositionScene};
use beadscope::synth::TruthRow;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The beadscope binary.
pub fn beadscope() -> Command {
    Command::cargo_bin("beadscope").expect("binary built")
}

/// Rows of a width.csv.
pub fn read_width(path: &Path) -> Vec<WidthRow> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    r.deserialize().map(|row| row.expect("width.csv row")).collect()
}

/// Rows of a placement.csv.
pub fn read_placement(path: &Path) -> Vec<beadscope::kinematics::placement::PlacementRow> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    r.deserialize().map(|row| row.expect("placement.csv row")).collect()
}

/// Rows of a truth.csv.
pub fn read_truth(path: &Path) -> Vec<TruthRow> {
    #[derive(serde::Deserialize)]
    struct T {
        frame: usize,
        file: String,
        time_s: f64,
        measurable: u8,
        width_mm: f64,
        width_px: f64,
        center_u: f64,
        center_v: f64,
        #[serde(default)]
        bead: usize,
        #[serde(default)]
        previous_side: String,
    }
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    r.deserialize::<T>()
        .map(|t| {
            let t = t.expect("truth row");
            TruthRow {
                frame: t.frame,
                file: t.file,
                time_s: t.time_s,
                measurable: t.measurable,
                width_mm: t.width_mm,
                width_px: t.width_px,
                center_u: t.center_u,
                center_v: t.center_v,
                bead: t.bead,
                previous_side: t.previous_side,
            }
        })
        .collect()
}

/// Renders a recording with the binary into `dir`.
pub fn synth(dir: &Path, args: &[&str]) {
    beadscope().arg("synth").arg(dir).args(args).assert().success();
}

/// Runs `beadscope measure` on the recording synth wrote into `dir`, output in `dir/out`.
pub fn measure(dir: &Path, extra: &[&str]) -> assert_cmd::assert::Assert {
    measure_cmd(&dir.join("frames"), &dir.join("config.toml"), &dir.join("out")).args(extra).assert()
}

/// `beadscope measure FRAMES --config CONFIG --out OUT`, for more arguments and the assertion.
pub fn measure_cmd(frames: &Path, config: &Path, out: &Path) -> Command {
    let mut cmd = beadscope();
    cmd.arg("measure").arg(frames).arg("--config").arg(config).arg("--out").arg(out);
    cmd
}

/// `beadscope measure FRAMES --config CONFIG --joints JOINTS --out OUT`, for more arguments
/// and the assertion.
pub fn measure_with_joints(frames: &Path, config: &Path, joints: &Path, out: &Path) -> Command {
    let mut cmd = measure_cmd(frames, config, out);
    cmd.arg("--joints").arg(joints);
    cmd
}

/// `config` with `toml` appended (a table it does not have yet), written beside it as `name`.
pub fn config_with(config: &Path, name: &str, toml: &str) -> PathBuf {
    let text = std::fs::read_to_string(config).unwrap_or_else(|e| panic!("{}: {e}", config.display()));
    let path = config.with_file_name(name);
    std::fs::write(&path, format!("{text}\n{toml}")).unwrap();
    path
}

/// Renders a recording with `synth_args` into `dir` and measures it with the config synth
/// wrote; returns the output folder.
pub fn synth_and_measure(dir: &Path, synth_args: &[&str]) -> PathBuf {
    synth(dir, synth_args);
    synth_measured(dir)
}

/// Measures the recording synth wrote into `dir` (quietly); returns the output folder.
pub fn synth_measured(dir: &Path) -> PathBuf {
    measure(dir, &["-q"]).success();
    dir.join("out")
}

/// A recording rendered once per run of the tests and shared, read-only, by every test that
/// measures it: they write their outputs into folders of their own, never beside its frames.
struct Shared<T> {
    /// What was rendered.
    recording: T,
    /// Held until the tests exit, when the system releases it with the file.
    _lock: File,
}

/// An empty folder for the shared recording `name`: `target/tmp/shared-NAME`, emptied and
/// rendered again on every run, since the renderer may have changed since the last one. The
/// lock on `shared-NAME.lock` makes a second run of the tests at the same time wait instead
/// of rendering over frames this run is measuring.
pub fn shared_dir(name: &str) -> (PathBuf, File) {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let lock_path = tmp.join(format!("shared-{name}.lock"));
    let lock = File::create(&lock_path).unwrap_or_else(|e| panic!("{}: {e}", lock_path.display()));
    lock.lock().unwrap_or_else(|e| panic!("{}: {e}", lock_path.display()));
    let dir = tmp.join(format!("shared-{name}"));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    }
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    (dir, lock)
}

/// The straight robot deposition of [`DepositionParams::line`]: 80 mm at 10 mm/s filmed at
/// 12 frames/s, 96 ray-cast 1280×1024 frames with their joint log, planned path and truth.
/// The placement, EKF, macrograph and report tests all measure this one rendering.
pub fn line_deposition() -> &'static DepositionOutput {
    static LINE: OnceLock<Shared<DepositionOutput>> = OnceLock::new();
    &LINE
        .get_or_init(|| {
            let (dir, lock) = shared_dir("line-deposition");
            let scene = DepositionScene::new(DepositionParams::line()).expect("scene");
            Shared { recording: write_deposition(&scene, &dir).expect("rendered"), _lock: lock }
        })
        .recording
}
