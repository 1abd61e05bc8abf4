//! `estimation::wire::WireAngles::from_reader` (`time_s,wire_angle_deg`) on arbitrary bytes:
//! no panic, an error names the file; a series read gives finite angles inside its span.
#![no_main]

use std::path::Path;

use beadscope::estimation::wire::WireAngles;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = Path::new(beadscope_fuzz::SOURCE);
    let angles = match WireAngles::from_reader(beadscope_fuzz::reader(data), path) {
        Ok(angles) => angles,
        Err(e) => return beadscope_fuzz::assert_names(&e, path),
    };
    for t in [f64::NAN, -1e300, 0.0, 0.5, 1.0, 1e3, 1e300] {
        if let Some(a) = angles.angle_at(t) {
            assert!(a.is_finite(), "angle at {t}: {a}");
        }
    }
});
