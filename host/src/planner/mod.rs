//! Planning: the task's Cartesian waypoints, and the methods that turn them
//! into a [`twinarm_shared::Plan`] with its joint trajectory.

pub mod adaptive;
mod builder;
pub mod core_rollout;
pub mod grasp;
pub mod ik_method;
pub mod probe;
pub mod rl_method;
pub mod rollout;
pub mod task;
pub mod trajectory;

pub use adaptive::{AdaptiveError, AdaptiveMethod, RepairReport};
pub use grasp::{
    GRASP_TURNS, GRASPS, GraspChoice, first_clear_grasp, grasp_looks_clear, pre_grasp_index, screen_from_pre_grasp,
};
pub use ik_method::{IkMethod, PlanError};
pub use rl_method::{RlError, RlMethod};
pub use task::{HOME, TaskGeometry, TaskWaypoints};
pub use trajectory::{PlannedTask, TrajectoryPoint};
