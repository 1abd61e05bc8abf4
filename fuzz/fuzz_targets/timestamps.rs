//! A frame folder's `timestamps.csv` reader on arbitrary bytes: no panic, an error names the
//! file, every time read is finite and within the bound.
#![no_main]

use std::path::Path;

use beadscope::io::source::folder::{read_timestamps_from, MAX_TIME_S};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("timestamps.csv");
    match read_timestamps_from(data, path) {
        Ok(times) => {
            for (file, &(t, row)) in &times {
                assert!(t.is_finite() && t.abs() <= MAX_TIME_S, "{file}: {t}");
                assert!(row >= 1, "{file}: row {row}");
            }
        }
        Err(e) => beadscope_fuzz::assert_names(&e, path),
    }
});
