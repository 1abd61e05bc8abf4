//! Errors of the layer models.

/// A measured cross-section that cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LayerError {
    /// Too few points above the substrate to have a width, a height and an area.
    #[error("a profile needs at least three points above the substrate")]
    TooFewProfilePoints,
}

/// A profile CSV (`x_mm,y_mm`, the `geometry` command's `--profile`) that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file, its header or a row cannot be read, or a cell is not a finite number: the
    /// file, row and column named.
    #[error(transparent)]
    Table(#[from] crate::base::table::TableError),
    /// The header lacks `x_mm` or `y_mm`.
    #[error("profile {}: needs columns x_mm,y_mm, has {has:?}", path.display())]
    Columns {
        /// The file.
        path: std::path::PathBuf,
        /// The header as written.
        has: Vec<String>,
    },
    /// The points do not make a cross-section.
    #[error("profile {}: {source}", path.display())]
    Unusable {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: LayerError,
    },
}
