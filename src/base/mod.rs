//! The leaf layer: image grids, range checks, statistics, special functions, random numbers and the
//! named-column CSV reader. Nothing here imports another module of the crate.

pub mod check;
pub mod code;
pub mod grid;
pub mod rng;
pub mod special;
pub mod stats;
pub mod table;
