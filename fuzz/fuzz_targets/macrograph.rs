//! `quality::macrograph::read_macro_from` (`MACRO.csv`) on arbitrary bytes: no panic, an error
//! names the file, every cut read has a finite width.
#![no_main]

use std::path::Path;

use beadscope::quality::macrograph::{read_macro_from, CutPosition};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = Path::new(beadscope_fuzz::SOURCE);
    match read_macro_from(beadscope_fuzz::reader(data), path) {
        Ok(cuts) => {
            for cut in cuts {
                let at = match cut.at {
                    CutPosition::Distance(d) | CutPosition::Time(d) => d,
                };
                assert!(cut.width_mm.is_finite() && at.is_finite(), "{cut:?}");
            }
        }
        Err(e) => beadscope_fuzz::assert_names(&e, path),
    }
});
