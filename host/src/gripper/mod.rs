//! The gripper link: Modbus RTU over a serial port (115200 8N1), the register
//! map as one data table, a client with timeouts and retries, and an emulator
//! on a pseudo-terminal pair.

pub mod client;
pub mod crc;
pub mod emulator;
pub mod frame;
pub mod model;
pub mod registers;

pub use client::{Gripper, GripperConfig, GripperError, GripperStatus};
pub use emulator::SimGripper;
pub use registers::{CTEK_MAP, GripState};
