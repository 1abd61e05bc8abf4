//! The leaf layer: image grids, range checks, reason codes, statistics, special functions,
//! random numbers, the named-column CSV reader and the choice between AVX2 and portable
//! kernels. Nothing here imports another module of the crate.

pub mod check;
pub mod code;
pub mod grid;
pub mod rng;
pub mod simd;
pub mod special;
pub mod stats;
pub mod table;
