//! `kinematics::placement::Polyline::read_csv_from` (a planned path) on arbitrary bytes: no
//! panic, an error names the file; a path read answers `nearest` and `deviation_mm` for
//! points on and off it.
#![no_main]

use std::path::Path;

use beadscope::kinematics::placement::Polyline;
use libfuzzer_sys::fuzz_target;
use nalgebra::{Point3, Unit, Vector3};

fuzz_target!(|data: &[u8]| {
    let path = Path::new(beadscope_fuzz::SOURCE);
    let line = match Polyline::read_csv_from(beadscope_fuzz::reader(data), path) {
        Ok(line) => line,
        Err(e) => return beadscope_fuzz::assert_names(&e, path),
    };
    let up = Unit::new_normalize(Vector3::z());
    for p in [Point3::origin(), Point3::new(1e6, -1e6, 3.0), Point3::new(f64::NAN, 0.0, 0.0)] {
        let _ = line.nearest(&p, None);
        let _ = line.nearest(&p, Some((0.0, 1.0)));
        let _ = line.deviation_mm(&p, &up, None);
    }
});
