//! Which arm an executor drives, and connecting it: the one place that
//! names the [`ArmDriver`] implementations (the JAKA controller,
//! [`JakaArm`]; the emulated arm, [`EmulatedArm`]), above the trait and them.

use twinarm_shared::RobotModel;

use super::arm_driver::ArmDriver;
use super::emulated_arm::EmulatedArm;
use super::error::RunError;
use super::jaka_arm::{JakaArm, RobotAddrs};

/// Which arm an executor drives.
#[derive(Clone, Debug)]
pub enum ArmLink {
    /// A JAKA controller (or its protocol emulator) at these addresses.
    Jaka(RobotAddrs),
    /// The emulated arm in this process (the handle stays with the caller,
    /// who may read its joints).
    Emulated(EmulatedArm),
}

impl ArmLink {
    /// Connects, powers on and enables the arm (no motion).
    pub fn connect(&self, model: &RobotModel) -> Result<Box<dyn ArmDriver>, RunError> {
        Ok(match self {
            Self::Jaka(addrs) => Box::new(JakaArm::connect(*addrs, model)?),
            Self::Emulated(arm) => Box::new(arm.connect()?),
        })
    }

    /// The arm's name for reports.
    pub fn name(&self) -> String {
        match self {
            Self::Jaka(addrs) => format!("JAKA controller at {}", addrs.command),
            Self::Emulated(_) => "the emulated arm (in process)".to_string(),
        }
    }
}
