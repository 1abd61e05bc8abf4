//! `layer::bead_geometry::MeasuredProfile::read_csv_from` (the `geometry` command's
//! `--profile`, `x_mm,y_mm`) on arbitrary bytes: no panic, an error names the file; a profile
//! read has a finite width, height and area, none negative.
#![no_main]

use std::path::Path;

use beadscope::layer::bead_geometry::MeasuredProfile;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = Path::new(beadscope_fuzz::SOURCE);
    match MeasuredProfile::read_csv_from(beadscope_fuzz::reader(data), path) {
        Ok(p) => {
            for v in [p.width_mm, p.height_mm, p.area_mm2] {
                assert!(v.is_finite() && v >= 0.0, "{p:?}");
            }
        }
        Err(e) => beadscope_fuzz::assert_names(&e, path),
    }
});
