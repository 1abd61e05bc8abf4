//! beadscope: bead width, centerline and placement from passive-vision recordings of wire
//! arc additive manufacturing.
//!
//! The library is the product; the `beadscope` binary is a thin shell over it.
//!
//! # Layers
//!
//! Each top-level module is one layer. A module imports only layers below its own, never one
//! above it, and no two layers import each other (`tests/integration/layering.rs` checks every
//! `crate::` path):
//!
//! | layer | what it holds |
//! |---|---|
//! | [`report`] | the HTML report and its plots |
//! | [`quality`] | a recording judged against references (macrograph cuts) |
//! | [`synth`] | synthetic recordings with ground truth, and their evaluation |
//! | [`recording`] | a whole recording through the pipeline, its CSV rows and output files |
//! | [`config`] | the TOML config: the one place that knows every table and builds each layer's params |
//! | [`io`] | frame sources (folder, video, ROS 1 bag, MCAP, watched folder) and row sinks (CSV written atomically, overlays) |
//! | [`layer`] | beads of a layer, step-over, the bead geometry models of chapter 3 |
//! | [`estimation`] | the unicycle EKF, pure pursuit and the two-camera simulation (section 5.1.4) |
//! | [`kinematics`] | robot models, joint logs and placement in the robot's frame (section 5.1.2) |
//! | [`vision`] | the pipeline of Figure 5.2, the camera model and the measurement filter |
//! | [`base`] | grids, range checks, reason codes, statistics, special functions, random numbers, CSV tables, AVX2 dispatch |
//!
//! Data flows upwards through the table: a [`io::source::FrameSource`] hands frames to
//! [`recording::measure_recording`], which runs [`vision::Pipeline`] on each (in parallel),
//! the measurement filter, the bead splitter and the placement in frame order, and writes
//! rows to [`io::sink::RowSink`]s.
#![deny(missing_docs)]

pub mod base;
pub mod config;
pub mod estimation;
pub mod io;
pub mod kinematics;
pub mod layer;
pub mod quality;
pub mod recording;
pub mod report;
pub mod synth;
pub mod vision;
