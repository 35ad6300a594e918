//! One interface for the planning methods: [`PlanMethod`], which the IK
//! method, the IK method with other grasps, the adaptive method and the pure-RL method implement, with the
//! task it plans ([`TaskContext`]), what it gives ([`MethodPlan`]) and why it
//! gives nothing ([`MethodError`]). The experiment, the page and the CLI
//! hold a `dyn PlanMethod` and never ask which method it is.

use serde::Serialize;
use twinarm_shared::{JointVector, Scene};

use super::grasp::GraspChoice;
use super::ik_method::IkMethod;
use super::screen::{ScreenError, Screening, screen};
use super::trajectory::PlannedTask;
use crate::twin::Twin;

/// The planning methods of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum MethodName {
    /// CCD inverse kinematics through the task's waypoints (the paper's baseline).
    Ik,
    /// The PPO policy from the home pose (the paper's pure-RL method).
    Rl,
    /// IK first, the colliding span re-planned by the policy (the paper's method).
    Adaptive,
    /// IK with the cube's other grasps, no policy (the ablation between IK and adaptive).
    #[serde(alias = "ik-grasps")]
    IkGrasps,
}

/// Why a task was not planned, by kind (the text is in [`TaskRecord::failure`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// A waypoint is out of the IK's reach (or the plan does not fit).
    Unreachable,
    /// No grasp of the cube is clear of the obstacles: no method can pick it from above.
    NoClearGrasp,
    /// The adaptive method found no collision-free repair.
    RepairFailed,
    /// The RL method's policies did not finish the task.
    PolicyFailed,
    /// A camera did not see the cube.
    NotSeen,
    /// No grasp's whole IK path is collision-free (the ik-grasps method, which has no policy to repair one).
    NoClearIkPath,
}

/// How the adaptive method did on one task.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RepairReport {
    /// The IK path collided and was repaired (or tried).
    pub needed: bool,
    /// Tries used (0 when no repair was needed).
    pub tries: u32,
    /// The fraction of the IK approach move where the policy took over
    /// (with `handover_from_home`: of the joint line from HOME to the pre-grasp).
    pub handover_fraction: Option<f32>,
    /// The policy took over on the joint line from HOME to the pre-grasp
    /// (where it was trained to), reached from the start by a joint move.
    pub handover_from_home: bool,
    /// Policy steps in the accepted try, before shortcutting.
    pub policy_steps: u32,
    /// Joint waypoints of the policy part after shortcutting.
    pub policy_waypoints: u32,
    /// The grasp used, in quarter turns of yaw from the IK method's (0: the same).
    pub grasp_turns: i8,
    /// The grasp used is the high one (the pads on the cube's top, the palm
    /// above the obstacles).
    pub grasp_high: bool,
    /// The pads' offset along the cube's faces, mm (0: centred; see
    /// [`crate::planner::grasp::OFF_CENTRE_MM`]).
    pub grasp_offset_mm: i8,
}

impl RepairReport {
    /// Another grasp's IK path, certified as planned.
    pub fn by_ik(grasp: GraspChoice) -> Self {
        Self {
            needed: true,
            grasp_turns: grasp.quarter_turns,
            grasp_high: grasp.high,
            grasp_offset_mm: grasp.offset_mm,
            ..Self::default()
        }
    }
}

/// One task to plan: cube `cube` of `scene` (whose twin is `twin`), the
/// arm standing at `start`.
#[derive(Clone, Copy, Debug)]
pub struct TaskContext<'a> {
    /// The scene the planner sees.
    pub scene: &'a Scene,
    /// Its twin, which screens every path.
    pub twin: &'a Twin,
    /// The cube to pick.
    pub cube: u8,
    /// Where the arm stands.
    pub start: &'a JointVector,
}

/// What a method planned: the task, how the twin screened it, and (for the
/// methods that go beyond the IK path) what that took.
#[derive(Clone, Debug)]
pub struct MethodPlan {
    /// The planned task.
    pub planned: PlannedTask,
    /// The twin's verdict on its whole trajectory.
    pub screening: Screening,
    /// The repair or policy figures (none for the IK method).
    pub repair: Option<RepairReport>,
}

/// Why a method gave no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MethodError {
    /// The twin could not screen a path (a fault of the plan, not a
    /// collision): the caller cannot go on with this task's result.
    #[error(transparent)]
    Screen(#[from] ScreenError),
    /// The method planned nothing for this task, by kind, with its reason.
    #[error("{message}")]
    Failed {
        /// The kind.
        kind: FailureKind,
        /// The method's own reason.
        message: String,
    },
}

impl MethodPlan {
    /// The plan of a method that went beyond the IK path, with its report.
    pub fn repaired((planned, screening, repair): (PlannedTask, Screening, RepairReport)) -> Self {
        Self {
            planned,
            screening,
            repair: Some(repair),
        }
    }
}

impl MethodError {
    /// A failure of `kind` with `e`'s text.
    pub fn failed(kind: FailureKind, e: &impl core::fmt::Display) -> Self {
        Self::Failed {
            kind,
            message: e.to_string(),
        }
    }
}

/// A planning method: plans one pick-and-place task and screens it in the twin.
pub trait PlanMethod: core::fmt::Debug + Send + Sync {
    /// Which method this is.
    fn name(&self) -> MethodName;

    /// Plans `task` and screens the result in `task.twin`.
    fn plan_task(&self, task: &TaskContext<'_>) -> Result<MethodPlan, MethodError>;

    /// The IK method this method plans with (its paths, its geometry).
    fn ik(&self) -> &IkMethod;

    /// Whether this method starts from the IK path and replaces it where it
    /// collides (the colliding IK path is then worth showing).
    fn repairs_ik_path(&self) -> bool {
        false
    }
}

impl PlanMethod for IkMethod {
    fn name(&self) -> MethodName {
        MethodName::Ik
    }

    fn plan_task(&self, task: &TaskContext<'_>) -> Result<MethodPlan, MethodError> {
        let planned = self
            .plan(task.scene, task.cube, task.start)
            .map_err(|e| MethodError::failed(FailureKind::Unreachable, &e))?;
        let screening = screen(task.twin, &planned)?;
        Ok(MethodPlan {
            planned,
            screening,
            repair: None,
        })
    }

    fn ik(&self) -> &IkMethod {
        self
    }
}
