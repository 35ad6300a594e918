//! Execution on the robot: certified plans go to `twinarm-rt` over
//! iceoryx2, the core's setpoints go to the JAKA controller (`servo_j` each
//! servo period), the measured joints come back from the status stream to
//! the core, the gripper runs over Modbus on gripper segments, and the
//! executed joints are held against the certified trajectory.
//!
//! ```text
//!  Executor::execute --plan--> relay thread --chunks, ticks--> twinarm-rt (child process)
//!                               |   ^                               |
//!                      servo_j  v   | status stream     setpoints, status, faults
//!                          JAKA controller             <------------'
//!                               gripper worker (Modbus RTU)
//! ```
//!
//! Any fault (the core's, a link's, a lost core, a refused plan) ends in a
//! controlled stop and a [`RunError`] that names what failed.

pub mod arm;
pub mod arm_driver;
pub mod arm_link;
pub mod bounds;
pub mod core_link;
pub mod core_process;
pub mod deviation;
pub mod emulated_arm;
pub mod emulated_gripper;
pub mod error;
pub mod executor;
pub mod gripper_driver;
pub mod gripper_link;
pub mod gripper_worker;
pub mod jaka_arm;
pub(crate) mod live_forward;
pub mod modbus_gripper;
pub mod relay;
pub mod return_move;
pub mod sim_cell;
pub mod stop;
pub mod task_input;
pub mod thread_priority;
pub mod world_link;
pub mod world_tasks;

pub use arm_driver::ArmDriver;
pub use arm_link::ArmLink;
pub use core_process::{CoreProcess, CoreReport, locate};
pub use emulated_arm::EmulatedArm;
pub use emulated_gripper::EmulatedGripper;
pub use error::RunError;
pub use executor::{Executor, ExecutorConfig, RunStats};
pub use gripper_driver::GripperDriver;
pub use gripper_link::GripperLink;
pub use gripper_worker::MissedGrip;
pub use jaka_arm::{JakaArm, RobotAddrs};
pub use relay::{LeftServo, LiveStep, RelayStats, SETTLE_RAD, SETTLE_WITHIN, TaskExecution};
pub use sim_cell::{CellArm, CellGripper, SimCell, SimCellConfig};
pub use stop::StopHandle;
pub use task_input::TaskInput;
pub use world_link::{WorldClient, WorldServer};
pub use world_tasks::WorldTasks;
