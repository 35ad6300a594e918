//! Types shared by the twinarm host and its real-time core.
//!
//! Everything here is `no_std`, allocation-free and `Copy`: joint vectors,
//! poses, and the robot model (joint origins, limits, collision boxes and
//! the tool), with the JAKA Zu3 built in as a `const`.
//!
//! ```
//! use twinarm_shared::{JAKA_ZU3, JointVector};
//!
//! # fn main() -> Result<(), twinarm_shared::ModelError> {
//! JAKA_ZU3.validate()?;
//! let home = JointVector::ZERO;
//! assert!(JAKA_ZU3.within_limits(&home));
//! # Ok(())
//! # }
//! ```
#![cfg_attr(not(test), no_std)]
#![cfg_attr(
    test,
    allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::approx_constant)
)]

mod cell;
#[cfg(feature = "wire")]
pub mod ipc;
mod jaka_zu3;
mod joints;
mod motion_limits;
mod plan;
mod policy_io;
mod pose;
mod robot_model;
mod scene;

pub use cell::{
    BlockProblem, CellError, CellSpec, GripperSpec, MAX_OBSTACLE_BLOCKS, ObstacleBlock, ObstacleBlocks, PAPER_CELL,
    Rect,
};
pub use jaka_zu3::JAKA_ZU3;
pub use joints::{JOINT_COUNT, JointVector};
pub use motion_limits::{JAKA_ZU3_MOTION_LIMITS, MotionLimits, MotionLimitsError};
pub use plan::{
    GripperCommand, MAX_SEGMENTS, MAX_WAYPOINTS, Method, Phase, Plan, PlanSegment, PolicyCurriculum, PolicySegment,
    Segment, TrajectoryDigest, trajectory_digest,
};
pub use policy_io::{
    ACT_DIM, CLEARANCE_CAP_M, CLEARANCE_FLOOR_M, GRIPPER_CHOICES, HIDDEN, JOINT_CHOICES, JOINT_STEP_RAD,
    OBS_CLEARANCES, OBS_CUBES, OBS_DIM, OBS_OBSTACLE_FIELDS, OBS_OBSTACLES, OBS_REL_CAP_M, RELEASE_GAP_M,
    SNAPSHOT_CUBES, SNAPSHOT_OBSTACLES, SceneSnapshot,
};
pub use pose::Pose;
pub use robot_model::{
    JointSpec, LINK_COUNT, LinkBox, MAX_FOLLOWING_ERROR_RAD, ModelError, ModelField, Origin, RobotModel, ServoSpec,
    ToolSpec,
};
pub use scene::{Cube, Footprint, MAX_CUBES, MAX_OBSTACLES, Obstacle, Scene, SceneError, SceneItem};
