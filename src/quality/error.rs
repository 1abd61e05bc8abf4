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
