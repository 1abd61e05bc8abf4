//! `JointLog::from_reader` on the plain `time_s,j1,…` layout: the first byte picks the
//! parameters; when its bit 5 (0x20) is set the plain header is written before the rest, so most
//! inputs reach the rows.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&byte, rest)) = data.split_first() else { return };
    if byte & 0x20 != 0 {
        let mut body = b"time_s,j1,j2,j3,j4,j5,j6\n".to_vec();
        body.extend_from_slice(rest);
        beadscope_fuzz::joint_log(byte, "j", &body);
    } else {
        beadscope_fuzz::joint_log(byte, "j", rest);
    }
});
