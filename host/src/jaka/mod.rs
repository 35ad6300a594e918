//! The JAKA controller link: the TCP protocol (JSON commands on port 10001,
//! status stream on port 10000; degrees and millimetres only on the wire), a
//! blocking client, a status reader, and an emulator backed by the robot model.
//!
//! ```
//! use twinarm_host::jaka::{JakaClient, SimController, SimControllerConfig, Timeouts};
//! use twinarm_shared::{JAKA_ZU3, JointVector};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let sim = SimController::spawn(SimControllerConfig::loopback(0, 0))?;
//! let robot = JakaClient::connect(sim.command_addr(), Timeouts::default(), JAKA_ZU3)?;
//! robot.power_on()?;
//! robot.enable()?;
//! robot.enter_servo()?;
//! robot.servo_j(&JointVector::from_rad([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]))?;
//! robot.stop()?;
//! assert!(robot.state()?.enabled);
//! assert!(robot.joints()?.rad[0] <= 0.01);
//! # Ok(())
//! # }
//! ```

pub mod client;
pub mod clocked_robot;
pub mod cycle_thread;
pub mod emulator;
pub mod error;
pub mod joints_tap;
pub mod loose_json;
pub mod protocol;
pub mod servo_cycle;
pub mod sim_robot;
pub mod splitter;
pub mod spsc;
pub mod status;
pub mod status_monitor;
pub mod status_slot;

pub use client::{JakaClient, RobotState, Timeouts};
pub use clocked_robot::ClockedRobot;
pub use emulator::{SimController, SimControllerConfig};
pub use error::JakaError;
pub use joints_tap::JointsTap;
pub use servo_cycle::LateCycles;
pub use status::{RobotStatus, ServoTiming, StatusReader};
pub use status_monitor::{StatusMonitor, StatusPoller};
