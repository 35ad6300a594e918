//! Which gripper an executor drives, and connecting it: the one place that
//! names the [`GripperDriver`] implementations (the Modbus RTU client,
//! [`Gripper`]; the emulated gripper, [`EmulatedGripper`]), above the trait
//! and them.

use super::emulated_gripper::EmulatedGripper;
use super::error::RunError;
use super::gripper_driver::GripperDriver;
use crate::gripper::{Gripper, GripperConfig};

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
