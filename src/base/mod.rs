//! The leaf layer: image grids, statistics, special functions, random numbers and the
//! named-column CSV reader. Nothing here imports another module of the crate.

pub mod grid;
pub mod rng;
pub mod special;
pub mod stats;
pub mod table;
