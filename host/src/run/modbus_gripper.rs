//! The Modbus RTU gripper client ([`Gripper`]; a real gripper or the
//! emulator that speaks its protocol on a pseudo-terminal) as a
//! [`GripperDriver`].

use core::time::Duration;

use super::gripper_driver::GripperDriver;
use crate::gripper::{Gripper, GripperError, GripperStatus};

impl GripperDriver for Gripper {
    fn init(&mut self) -> Result<(), GripperError> {
        Gripper::init(self)
    }

    fn command_opening_m(&mut self, opening_m: f32) -> Result<(), GripperError> {
        Gripper::command_opening_m(self, opening_m)
    }

    fn close_fingers(&mut self) -> Result<(), GripperError> {
        Gripper::close_fingers(self)
    }

    fn wait_idle(&mut self, timeout: Duration) -> Result<GripperStatus, GripperError> {
        Gripper::wait_idle(self, timeout)
    }
}
