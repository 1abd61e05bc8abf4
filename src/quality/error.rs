//! Errors of the quality layer: a reference table that cannot be used.

use std::path::PathBuf;

use crate::base::table::TableError;

/// A macrograph table (`MACRO.csv`) that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum QualityError {
    /// The file, a row or a cell.
    #[error(transparent)]
    Table(#[from] TableError),
    /// No `section` or `width_mm` column.
    #[error("{path}: needs columns section,width_mm and time_s or distance_mm, has {has:?}")]
    MacroColumns {
        /// The file.
        path: PathBuf,
        /// The header as written.
        has: Vec<String>,
    },
    /// Neither a `time_s` nor a `distance_mm` column.
    #[error("{path}: needs a time_s or a distance_mm column")]
    MacroPositionColumn {
        /// The file.
        path: PathBuf,
    },
    /// A cut with neither a time nor a distance.
    #[error("{path}, row {row}: neither time_s nor distance_mm given")]
    CutWithoutPosition {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
    },
}

/// A next pass that cannot be planned from a run's rows.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// `width.csv` has no bead (every frame arc-off or unmeasured).
    #[error("the run has no bead (width.csv's bead column is 0 on every frame)")]
    NoBeads,
    /// The bead asked for is not in the run.
    #[error("bead {bead} is not in the run (its beads: {beads:?})")]
    NoSuchBead {
        /// The bead asked for.
        bead: usize,
        /// The run's beads.
        beads: Vec<usize>,
    },
    /// The joint log has no TCP motion over the bead's frames.
    #[error("bead {bead}: the joint log gives no TCP path from {start_s:.3} s to {end_s:.3} s")]
    NoTcpPath {
        /// The bead.
        bead: usize,
        /// Its first frame's time, s.
        start_s: f64,
        /// Its last frame's time, s.
        end_s: f64,
    },
    /// Fewer than three placed centerline points along the bead's TCP path.
    #[error("bead {bead}: {points} placed centerline point(s) along its TCP path (valid placement.csv rows), at least 3 needed")]
    TooFewPoints {
        /// The bead.
        bead: usize,
        /// Its usable points.
        points: usize,
    },
    /// No other bead says which side the next pass goes to.
    #[error(
        "bead {bead} has no neighbour in the run to tell which side the next pass goes to: give --side left|right"
    )]
    NeedsSide {
        /// The bead.
        bead: usize,
    },
    /// The earlier beads lie on both sides of the bead.
    #[error("bead {bead}: earlier beads lie on both sides of it: give --side left|right")]
    BeadsOnBothSides {
        /// The bead.
        bead: usize,
    },
}
