//! The gripper as the executor drives it: initialise, move the fingers to a
//! gap or close them, and wait until they stop. The trait knows nothing of
//! its implementations (the Modbus RTU client on a serial port,
//! `modbus_gripper`; the emulated gripper in this process,
//! `emulated_gripper`); [`super::gripper_link`], above them all, names them
//! and connects one. The gripper worker holds a `Box<dyn GripperDriver>` and
//! does not know which it drives.

use core::time::Duration;

use crate::gripper::{GripperError, GripperStatus};

/// A connected gripper.
pub trait GripperDriver: Send {
    /// Starts initialisation (the fingers home to open).
    fn init(&mut self) -> Result<(), GripperError>;
    /// Starts a motion to a gap of `opening_m` metres (refused outside the stroke).
    fn command_opening_m(&mut self, opening_m: f32) -> Result<(), GripperError>;
    /// Starts closing the fingers (they stop on an object: caught).
    fn close_fingers(&mut self) -> Result<(), GripperError>;
    /// Waits until the fingers stop, at most `timeout`, and reports where.
    fn wait_idle(&mut self, timeout: Duration) -> Result<GripperStatus, GripperError>;
}
