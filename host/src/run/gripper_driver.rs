//! The gripper as the executor drives it: initialise, move the fingers to a
//! gap or close them, and wait until they stop. Two implementations: the
//! Modbus RTU client on a serial port ([`Gripper`]; a real gripper or the
//! emulator that speaks its protocol on a pseudo-terminal) and the emulated
//! gripper in this process ([`EmulatedGripper`]; the same register
//! semantics and finger motion, no port). The gripper worker holds a
//! `Box<dyn GripperDriver>` and does not know which it drives.

use core::time::Duration;

use super::emulated_gripper::EmulatedGripper;
use super::error::RunError;
use crate::gripper::{Gripper, GripperConfig, GripperError, GripperStatus};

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

/// Which gripper an executor drives.
#[derive(Clone, Debug)]
pub enum GripperLink {
    /// A gripper (or its protocol emulator) on this serial device.
    Modbus(String),
    /// The emulated gripper in this process (the handle stays with the caller).
    Emulated(EmulatedGripper),
}

impl GripperLink {
    /// Opens the link (nothing moves yet).
    pub fn connect(&self) -> Result<Box<dyn GripperDriver>, RunError> {
        Ok(match self {
            Self::Modbus(port) => {
                Box::new(
                    Gripper::open(port, GripperConfig::default()).map_err(|source| RunError::Gripper {
                        what: "opening the port",
                        source,
                    })?,
                )
            }
            Self::Emulated(g) => Box::new(g.clone()),
        })
    }

    /// The gripper's name for reports.
    pub fn name(&self) -> String {
        match self {
            Self::Modbus(port) => port.clone(),
            Self::Emulated(_) => "the emulated gripper (in process)".to_string(),
        }
    }
}
