//! The planning pipeline's steps, below the training environment and the
//! learned methods: the task's Cartesian waypoints and geometry, the grasps,
//! the IK method that turns waypoints into a [`twinarm_shared::Plan`] with
//! its joint trajectory, the trajectory itself, and screening a planned task
//! in the twin (certification piece by piece). It imports the twin and the
//! leaves only.

pub(crate) mod builder;
pub mod grasp;
pub mod ik_grasps;
pub mod ik_method;
pub mod method;
pub mod probe;
pub mod screen;
pub mod task;
pub mod trajectory;

pub use grasp::{
    GRASP_TURNS, GRASPS, GraspChoice, first_clear_grasp, grasp_looks_clear, pre_grasp_index, screen_from_pre_grasp,
};
pub use ik_grasps::IkGraspsMethod;
pub use ik_method::{IkMethod, PlanError};
pub use method::{FailureKind, MethodError, MethodName, MethodPlan, PlanMethod, RepairReport, TaskContext};
pub use screen::{ScreenError, Screening, screen};
pub use task::{HOME, TaskGeometry, TaskWaypoints};
pub use trajectory::{PlannedTask, TrajectoryPoint};
