//! The learned methods, above the pipeline, the training environment and
//! the trainer: the adaptive method (the IK path, other grasps, then the
//! policy's repair of the colliding span), the pure-RL method (the three
//! curricula's policies chained), and the rollouts they run the policies in.

pub mod adaptive;
pub mod core_rollout;
pub mod rl_method;
pub mod rollout;

pub use crate::planner::method::RepairReport;
pub use adaptive::{AdaptiveError, AdaptiveMethod};
pub use rl_method::{RlError, RlMethod};
