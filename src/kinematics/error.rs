//! Errors of the robot models, the joint logs and the planned paths.

use std::path::PathBuf;

use crate::base::table::TableError;

/// A robot model that cannot be built or evaluated.
#[derive(Debug, thiserror::Error)]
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
    #[error("URDF {path}: {source}")]
    Urdf {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the link or joint.
        source: UrdfError,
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

/// A URDF that cannot be read, or whose chain between the two links cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file cannot be read.
    #[error("cannot read: {source}")]
    Read {
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not URDF XML.
    #[error("not a URDF: {source}")]
    Parse {
        /// The URDF parser's error.
        source: urdf_rs::UrdfError,
    },
    /// The base or the tip link is not in the file.
    #[error("no {role} `{name}` (links: {})", known.join(", "))]
    MissingLink {
        /// `base link` or `tip link`.
        role: &'static str,
        /// The link asked for.
        name: String,
        /// The links the file has, sorted.
        known: Vec<String>,
    },
    /// A link that is the child of two joints.
    #[error("link `{link}` is the child of more than one joint: the joints form a loop")]
    TwoParents {
        /// The link.
        link: String,
    },
    /// Joints that lead back to where they started.
    #[error("the joints form a loop through link `{link}`")]
    Loop {
        /// A link on the loop.
        link: String,
    },
    /// The tip is not reached walking down from the base.
    #[error("tip link `{tip}` is not below base link `{base}` (`{top}` has no parent joint)")]
    NotBelow {
        /// The tip link.
        tip: String,
        /// The base link.
        base: String,
        /// Where the walk up from the tip ended.
        top: String,
    },
    /// A revolute joint with a zero or NaN axis.
    #[error("joint `{joint}` has a zero axis")]
    ZeroAxis {
        /// The joint.
        joint: String,
    },
    /// A prismatic, planar or floating joint between the links.
    #[error("joint `{joint}` is {kind}: only fixed, revolute and continuous joints are supported")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type as the parser names it (`Prismatic`, …).
        kind: String,
    },
}

/// A planned path (`--path`) that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum PlannedPathError {
    /// The file, a row or a cell.
    #[error(transparent)]
    Table(#[from] TableError),
    /// No `x_mm` or `y_mm` column.
    #[error("path {path}: needs columns x_mm,y_mm[,z_mm], has {has:?}")]
    Columns {
        /// The file.
        path: PathBuf,
        /// The header as written.
        has: Vec<String>,
    },
    /// Fewer than two points.
    #[error("path {path}: needs at least two points")]
    TooFewPoints {
        /// The file.
        path: PathBuf,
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
