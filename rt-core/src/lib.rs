//! The real-time core of twinarm, `no_std`, allocation-free and panic-free:
//! forward kinematics and CCD inverse kinematics of the arm, the policy's
//! observation and int8 forward pass, and the fixed-step controller that runs
//! plans at the servo period (binary `twinarm-rt`, feature `runtime`).
//!
//! ```
//! use twinarm_rt_core::{Chain, IkConfig, IkSolver, PoseTarget};
//! use twinarm_shared::{JAKA_ZU3, JointVector};
//!
//! # fn main() -> Result<(), twinarm_rt_core::IkError> {
//! let chain = Chain::new(&JAKA_ZU3)?;
//! let solver = IkSolver::new(chain, IkConfig::default());
//! let target = PoseTarget::tool_down([0.1, 0.45, 0.05], 0.3);
//! let result = solver.solve_pose(&target, &JointVector::ZERO)?;
//! assert!(result.converged);
//! let tcp = chain.forward(&result.joints).tcp.t;
//! assert!((tcp - nalgebra::Vector3::new(0.1, 0.45, 0.05)).norm() < 1e-4);
//! # Ok(())
//! # }
//! ```
#![cfg_attr(not(test), no_std)]
#![cfg_attr(
    test,
    allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::approx_constant)
)]

mod ccd;
mod clearance;
pub mod controller;
mod error;
mod ik;
mod kinematics;
mod observation;
pub mod policy;
mod yaw;

pub use clearance::{
    box_signed_distance_m, clearance_points_tcp, clearances_m, observed_opening_m, turned_box_signed_distance_m,
};
pub use controller::{
    Command, ConfigError, Controller, ControllerConfig, Fault, LoadError, StaleMeasurements, State, Status, StepInput,
    StepOutput,
};
pub use error::IkError;
pub use ik::{IkConfig, IkResult, IkSolver, IkState, MAX_TARGET_DISTANCE_M, PoseTarget};
pub use kinematics::{Chain, Frames, Iso};
pub use observation::{
    OBS_CLEARANCE, OBS_COLLIDED, OBS_CUBES_REL, OBS_GOAL_JOINTS, OBS_GOAL_REL, OBS_GRIPPER_CLOSED, OBS_GRIPPER_ROT,
    OBS_HOLDING, OBS_JOINTS, OBS_OBSTACLES_REL, OBS_PLACE, OBS_TARGET, OBS_TARGET_ROT, OBS_TCP, build_observation,
    build_observation_at,
};
pub use yaw::{cube_yaw_nearest_rad, tool_yaw_and_tilt_rad, wrap_pi};
