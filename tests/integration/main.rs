//! Integration tests: the real binary (assert_cmd) and the library against references.

mod accuracy;
mod bags;
mod cli;
mod edges;
mod estimation;
mod golden;
mod layering;
mod layers;
mod opencv;
mod placement;
mod report;
mod util;
mod video;
mod watch;
