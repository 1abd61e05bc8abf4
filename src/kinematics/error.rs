//! Errors of the robot models and the joint logs.

use std::path::PathBuf;

/// A robot model that cannot be built or evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// Not one of the presets.
    #[error("unknown robot `{name}`: presets are kr90_r2700, kr90_r2900, hp20d (or give a .urdf file or a [[robot.dh]] table)")]
    UnknownPreset {
        /// The name given.
        name: String,
    },
    /// None or several of `preset`, `urdf`, `dh`.
    #[error("[robot] needs exactly one of `preset`, `urdf` or `dh` ({given} given), or --robot")]
    Ambiguous {
        /// How many were given.
        given: usize,
    },
    /// A URDF that cannot be used.
    #[error("URDF {path}: {message}")]
    Urdf {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the link or joint.
        message: String,
    },
    /// Not one angle per joint.
    #[error("robot `{model}` has {expected} joints, {got} angles given")]
    JointCount {
        /// Model name.
        model: String,
        /// Joints of the model.
        expected: usize,
        /// Angles given.
        got: usize,
    },
    /// A pose along a path the arm does not reach (inverse kinematics found no solution).
    #[error("{model} cannot reach target {target} of the path at ({:.3}, {:.3}, {:.3}) mm", point_mm[0], point_mm[1], point_mm[2])]
    Unreachable {
        /// Model name.
        model: String,
        /// 0-based index of the target along the path.
        target: usize,
        /// The target's flange position, base frame, mm.
        point_mm: [f64; 3],
    },
    /// A NaN or infinite joint angle.
    #[error("joint {index} is {value}")]
    NonFiniteJoint {
        /// 1-based joint index.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// A joint log that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum JointLogError {
    /// The file could not be opened or read.
    #[error("cannot read joint log {path}: {source}")]
    Read {
        /// The log.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A header, row or cell that does not parse.
    #[error("joint log {path}, {place}: {message}")]
    Parse {
        /// The log.
        path: PathBuf,
        /// `header` or `row N` (1-based data row, the header not counted) and the column.
        place: String,
        /// What is wrong.
        message: String,
    },
    /// A plain log without a declared unit.
    #[error("joint log {path}: the unit of the plain `time_s,j1,…` layout is not given: pass --joint-unit deg|rad or set [joints] unit")]
    UnitMissing {
        /// The log.
        path: PathBuf,
    },
    /// Configured joint names the log does not have.
    #[error("joint log {path}: no joint named {missing:?} (the log has {present:?})")]
    UnknownNames {
        /// The log.
        path: PathBuf,
        /// Names not found.
        missing: Vec<String>,
        /// Names the log has.
        present: Vec<String>,
    },
    /// Fewer joint columns than the robot has joints.
    #[error("joint log {path}: {found} joints, the robot has {needed}")]
    TooFewJoints {
        /// The log.
        path: PathBuf,
        /// Joints in the log.
        found: usize,
        /// Joints the robot needs.
        needed: usize,
    },
    /// No usable sample.
    #[error("joint log {path} holds no sample with a finite time and joints")]
    Empty {
        /// The log.
        path: PathBuf,
    },
}
