//! `estimation::observations::read_observations_from` (`OBS.csv`) on arbitrary bytes: no
//! panic, an error names the file; observations read run through the EKF with the default
//! parameters to finite estimates.
#![no_main]

use std::path::Path;

use beadscope::estimation::ekf::EkfParams;
use beadscope::estimation::observations::{filter_observations, read_observations_from};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = Path::new(beadscope_fuzz::SOURCE);
    let obs = match read_observations_from(beadscope_fuzz::reader(data), path) {
        Ok(obs) => obs,
        Err(e) => return beadscope_fuzz::assert_names(&e, path),
    };
    assert!(obs.windows(2).all(|w| w[0].t_s < w[1].t_s), "times do not increase");
    for e in filter_observations(&obs, &EkfParams::default()) {
        let values = [e.t_s, e.x_mm, e.y_mm, e.theta_rad, e.p_xx, e.p_yy, e.p_tt];
        assert!(values.iter().all(|v| v.is_finite()), "{e:?}");
    }
});
