//! The JAKA controller link: the TCP protocol (JSON commands on port 10001,
//! status stream on port 10000; degrees and millimetres only on the wire), a
//! blocking client, a status reader, and an emulator backed by the robot model.

pub mod client;
pub mod emulator;
pub mod error;
pub mod protocol;
pub mod sim_robot;
pub mod splitter;
pub mod status;
pub mod status_monitor;

pub use client::{JakaClient, RobotState, Timeouts};
pub use emulator::{SimController, SimControllerConfig};
pub use error::JakaError;
pub use status::{RobotStatus, StatusReader};
pub use status_monitor::StatusMonitor;
