//! Errors of the layer models.

/// A measured cross-section that cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LayerError {
    /// Too few points above the substrate to have a width, a height and an area.
    #[error("a profile needs at least three points above the substrate")]
    TooFewProfilePoints,
}
