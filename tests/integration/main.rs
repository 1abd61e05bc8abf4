//! Integration tests: the real binary (assert_cmd) and the library against references.

mod accuracy;
mod bad_input;
mod bags;
mod batch;
mod calibrate;
mod cli;
mod compressed_video;
mod earlier_bead;
mod edges;
mod estimation;
mod filter;
mod golden;
mod layering;
mod layers;
mod opencv;
mod placement;
mod plan_next;
mod properties;
mod report;
mod resume;
mod spec;
mod util;
mod video;
mod watch;
