//! The gripper link: Modbus RTU over a serial port (115200 8N1), the register
//! map as one data table, a client with timeouts and retries, and an emulator
//! on a pseudo-terminal pair.
//!
//! ```
//! use std::time::Duration;
//! use twinarm_host::gripper::{CTEK_MAP, GripState, Gripper, GripperConfig, SimGripper};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let sim = SimGripper::spawn(CTEK_MAP, 0.05)?;
//! sim.set_cube_width_m(Some(0.03));
//! let mut gripper = Gripper::open(sim.client_path(), GripperConfig::default())?;
//! gripper.init()?;
//! gripper.wait_idle(Duration::from_secs(5))?;
//! gripper.close_fingers()?;
//! let status = gripper.wait_idle(Duration::from_secs(5))?;
//! assert_eq!(status.state, GripState::Caught);
//! # Ok(())
//! # }
//! ```

pub mod client;
pub mod contact;
pub mod crc;
pub mod emulator;
pub mod frame;
pub mod model;
pub mod registers;
pub mod reply_reader;
pub mod request_buffer;

pub use client::{Gripper, GripperConfig, GripperError, GripperStatus};
pub use contact::FingerContact;
pub use emulator::SimGripper;
pub use registers::{CTEK_MAP, GripState};
