//! `JointLog::from_reader` on the `rostopic echo -p /joint_states` layout: the first byte picks
//! the parameters; when its bit 5 (0x20) is set the layout's header is written before the rest,
//! so most inputs reach the rows.
#![no_main]

use libfuzzer_sys::fuzz_target;

const HEADER: &[u8] = b"%time,field.header.seq,field.header.stamp,field.header.frame_id,\
field.name0,field.name1,field.name2,field.name3,field.name4,field.name5,\
field.position0,field.position1,field.position2,field.position3,field.position4,field.position5\n";

fuzz_target!(|data: &[u8]| {
    let Some((&byte, rest)) = data.split_first() else { return };
    if byte & 0x20 != 0 {
        let mut body = HEADER.to_vec();
        body.extend_from_slice(rest);
        beadscope_fuzz::joint_log(byte, "joint_a", &body);
    } else {
        beadscope_fuzz::joint_log(byte, "joint_a", rest);
    }
});
