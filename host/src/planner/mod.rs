//! Planning: the task's Cartesian waypoints, and the methods that turn them
//! into a [`twinarm_shared::Plan`] with its joint trajectory.

pub mod adaptive;
pub mod ik_method;
pub mod task;
pub mod trajectory;

pub use adaptive::{AdaptiveError, AdaptiveMethod, RepairReport};
pub use ik_method::{IkMethod, PlanError};
pub use task::{HOME, TaskGeometry, TaskWaypoints};
pub use trajectory::{PlannedTask, TrajectoryPoint};
