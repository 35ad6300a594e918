//! The paper's pure-RL method (section 3.2, Fig. 9 "RL"): the three
//! policies of the rl start take the arm from where it stands to the cube
//! (approach), close on it (grab) and carry it to the place target and let
//! go (place), one decision per step against the twin, with no IK at all.
//! Every step is shielded as in the adaptive repair
//! ([`super::rollout::shielded_step`]); a try that collides, times out,
//! drops the cube or leaves the joint limits is followed by another with
//! another seed (the first try greedy), up to a bound. The steps become a
//! plan whose every segment is marked [`Method::Policy`], and the whole path
//! is screened before it counts: an uncertified path is never executed.

use std::sync::Arc;

use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::{CellSpec, GripperCommand, JointVector, Method, Phase, RobotModel, Scene};

use super::rollout::{GRIPPER_OPEN, shielded_step};
use crate::env::{Curriculum, Env, EnvConfig, EnvError, EnvSpec, StartMode, TaskPool};
use crate::planner::builder::Builder;
use crate::planner::grasp::first_clear_grasp;
use crate::planner::ik_method::{IkMethod, PlanError};
use crate::planner::method::{FailureKind, MethodError, MethodName, MethodPlan, PlanMethod, RepairReport, TaskContext};
use crate::planner::screen::{ScreenError, Screening, screen};
use crate::planner::task::{HOME, TaskGeometry};
use crate::planner::trajectory::PlannedTask;
use crate::sampling::SplitMix64;
use crate::twin::Twin;

/// The curricula in the order the method runs them.
const LEGS: [Curriculum; 3] = [Curriculum::Approach, Curriculum::Grab, Curriculum::Place];

/// Why the RL method gave no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RlError {
    /// No grasp of the cube is clear of the obstacles (or none is in reach).
    #[error("cube {0} has no clear grasp: every quarter turn of the gripper hits an obstacle or is out of reach")]
    NoClearGrasp(u8),
    /// The start pose is outside the limits or in collision.
    #[error("the start pose is outside the joint limits or in collision")]
    BadStart,
    /// Every try failed.
    #[error("no try of the policies finished the task in {tries} tries; endings: {endings}")]
    Failed {
        /// Tries made.
        tries: u32,
        /// How the tries ended, counted.
        endings: String,
    },
    /// The steps do not fit in a plan.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// Screening failed (a fault of the plan, not a collision).
    #[error(transparent)]
    Screen(#[from] ScreenError),
    /// The environment refused (a bug or a bad scene).
    #[error("rl rollout: {0}")]
    Env(#[from] EnvError),
}

/// The pure-RL planner: the approach, grab and place policies of the rl start.
#[derive(Debug)]
pub struct RlMethod {
    policies: [Box<Int8Policy>; 3],
    ik: IkMethod,
    model: RobotModel,
    cell: CellSpec,
    env: EnvConfig,
    tries: u32,
    seed: u64,
}

impl RlMethod {
    /// A planner with the `[approach, grab, place]` policies, up to `tries`
    /// rollouts a task.
    pub fn new(
        model: &RobotModel,
        cell: &CellSpec,
        policies: [Box<Int8Policy>; 3],
        env: EnvConfig,
        tries: u32,
        seed: u64,
    ) -> Result<Self, twinarm_shared::ModelError> {
        Ok(Self {
            policies,
            ik: IkMethod::new(model, cell)?,
            model: *model,
            cell: *cell,
            env,
            tries: tries.max(1),
            seed,
        })
    }

    /// Plans cube `cube` of `scene` from `start` with the policies alone,
    /// screened in `twin` (the scene's twin).
    pub fn plan(
        &self,
        scene: &Scene,
        twin: &Twin,
        cube: u8,
        start: &JointVector,
    ) -> Result<(PlannedTask, Screening, RepairReport), RlError> {
        // the task as the policies were trained on it: the cube's first clear grasp
        let Some(planned) = first_clear_grasp(&self.ik, twin, scene, cube, &HOME)? else {
            return Err(RlError::NoClearGrasp(cube));
        };
        let pool = Arc::new(TaskPool::for_plan(&self.model, &self.cell, scene, cube, &planned)?);
        let task = 0;
        let mut endings: Vec<String> = Vec::new();
        for k in 0..self.tries {
            let spec = EnvSpec {
                curriculum: Curriculum::Approach,
                start: StartMode::Rl,
                config: self.env,
            };
            let mut env = Env::new(Arc::clone(&pool), spec);
            // the shield refuses what screening would: fingers against the target cube on the approach leg
            env.count_fingers_at_target();
            let mut obs = match env.reset_at(task, *start) {
                Ok(o) => o,
                Err(EnvError::NoStart) => return Err(RlError::BadStart),
                Err(e) => return Err(e.into()),
            };
            let mut rng = SplitMix64::new(self.seed ^ u64::from(k).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let mut legs: Vec<Vec<JointVector>> = Vec::with_capacity(3);
            let mut failed = None;
            for (i, c) in LEGS.iter().enumerate() {
                if i > 0 {
                    obs = env.continue_as(*c)?;
                }
                let gripper = (*c == Curriculum::Approach).then_some(GRIPPER_OPEN);
                let mut path = Vec::new();
                loop {
                    let s = shielded_step(&mut env, &self.policies[i], &obs, k == 0, &mut rng, gripper)?;
                    obs = s.obs;
                    path.push(*env.joints());
                    if s.done {
                        if !s.info.success {
                            failed = Some(format!("{c:?}: {:?}", s.info.ending));
                        }
                        break;
                    }
                }
                legs.push(path);
                if failed.is_some() {
                    break;
                }
            }
            if let Some(f) = failed {
                endings.push(f);
                continue;
            }
            let planned = self.assemble(cube, start, &legs)?;
            match screen(twin, &planned)? {
                s @ Screening::Clear { .. } => {
                    let report = RepairReport {
                        needed: true,
                        tries: k + 1,
                        policy_steps: legs.iter().map(|l| l.len() as u32).sum(),
                        policy_waypoints: legs.iter().map(|l| l.len() as u32).sum(),
                        ..RepairReport::default()
                    };
                    return Ok((planned, s, report));
                }
                Screening::Collision { collision, phase } => endings.push(format!(
                    "path hit {} / {} in {phase:?}",
                    collision.pair.0, collision.pair.1
                )),
            }
        }
        Err(RlError::Failed {
            tries: self.tries,
            endings: count(endings),
        })
    }

    /// The plan of the three legs' steps: open, approach, grasp moves, close,
    /// carry, open.
    fn assemble(&self, cube: u8, start: &JointVector, legs: &[Vec<JointVector>]) -> Result<PlannedTask, PlanError> {
        let open = TaskGeometry::for_cell(&self.cell).approach_opening_m;
        let mut b = Builder::new(cube, *start, open, Method::Policy);
        b.gripper(GripperCommand::Open, open, None, Phase::Approach)?;
        let [approach, grab, place] = legs else {
            return Err(PlanError::TooManySegments);
        };
        b.joints(approach, Phase::Approach)?;
        b.joints(grab, Phase::Grasp)?;
        b.gripper(
            GripperCommand::Close,
            self.cell.cube_size_m[0],
            Some(cube),
            Phase::Grasp,
        )?;
        b.joints(place, Phase::Transfer)?;
        b.gripper(GripperCommand::Open, open, None, Phase::Place)?;
        Ok(b.finish())
    }
}

/// `endings` counted, most frequent first: "3 x Timeout, 1 x ...".
pub(crate) fn count(endings: Vec<String>) -> String {
    let mut counted: Vec<(String, u32)> = Vec::new();
    for e in endings {
        match counted.iter_mut().find(|(s, _)| *s == e) {
            Some(c) => c.1 += 1,
            None => counted.push((e, 1)),
        }
    }
    counted.sort_by_key(|c| core::cmp::Reverse(c.1));
    counted
        .iter()
        .map(|(e, n)| format!("{n} x {e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl PlanMethod for RlMethod {
    fn name(&self) -> MethodName {
        MethodName::Rl
    }

    fn plan_task(&self, task: &TaskContext<'_>) -> Result<MethodPlan, MethodError> {
        match self.plan(task.scene, task.twin, task.cube, task.start) {
            Ok(repaired) => Ok(MethodPlan::repaired(repaired)),
            Err(RlError::Screen(e)) => Err(MethodError::Screen(e)),
            Err(e @ RlError::NoClearGrasp(_)) => Err(MethodError::failed(FailureKind::NoClearGrasp, &e)),
            Err(e @ RlError::Plan(_)) => Err(MethodError::failed(FailureKind::Unreachable, &e)),
            Err(e) => Err(MethodError::failed(FailureKind::PolicyFailed, &e)),
        }
    }

    fn ik(&self) -> &IkMethod {
        &self.ik
    }
}
