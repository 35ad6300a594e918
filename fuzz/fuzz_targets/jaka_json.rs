//! The JAKA protocol's JSON: a command as the emulator reads it, a reply and
//! a status message as the client reads them. Every decoded joint is finite
//! as the f32 radians it becomes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use twinarm_host::jaka::RobotStatus;
use twinarm_host::jaka::protocol::{Command, Reply};

fuzz_target!(|data: &[u8]| {
    let _ = Command::from_json(data);
    let _ = Reply::from_json(data);
    if let Ok(s) = RobotStatus::from_json(data) {
        assert!(s.joint_actual.is_finite() && s.joint_command.is_finite());
    }
});
