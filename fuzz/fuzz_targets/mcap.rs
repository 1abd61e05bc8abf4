//! The MCAP reader on arbitrary bytes written to a scratch file: the catalog, every frame of
//! the image topic, the joint topic. No panic; every error names the file.
#![no_main]

use beadscope::io::source::InputKind;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| beadscope_fuzz::bag(InputKind::Mcap, "input.mcap", data));
