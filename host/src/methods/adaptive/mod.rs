//! The paper's adaptive method (section 2.3, Fig. 2-3): plan with IK,
//! screen in the twin; if the path collides, first look for another grasp
//! whose whole IK path is clear (as the ik-grasps method does:
//! [`crate::planner::ik_grasps::first_certified_grasp`]); if none is and the
//! path collides on the way to the cube, keep
//! the IK path up to a hand-over point P1 before the collision (or, when
//! the task does not start at HOME, first try P1 on the line the policy was
//! trained on, from HOME to the pre-grasp, reached by a certified joint
//! move), let the trained approach policy take the arm from P1 to the cube, join it to the
//! IK grasp (P4) and carry on with the IK path from there. The rollouts run
//! through the real-time core's own path generator
//! ([`super::core_rollout`]: the core's int8 pass, observation and seeded
//! sampler, exactly what `twinarm-rt` runs for a policy segment), each
//! point screened in the twin as it comes. Shortcut the policy's one-degree
//! staircase where the twin certifies it, and certify the whole fused path
//! again. A try that collides, times out or leaves the joint limits is
//! followed by another with another seed (the first try is greedy), up to a
//! bound; when every try fails the task fails with the reason, and nothing
//! is executed.
//!
//! What is repaired: collisions in the approach phase (the IK method's
//! joint-space move to above the cube, where nearly all of its collisions
//! are). A collision in another phase is reported as not repairable yet.
//!
//! The parts: [`handover`] (the hand-over points P1 and the repairs readied
//! from them), [`repair`] (one try: the policy's rollout and the rejoin),
//! [`fusion`] (the fused plan, shortcut and certified as a whole).

mod fusion;
mod handover;
mod repair;

use handover::Handover;
use repair::GraspRepair;
use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::{
    CellSpec, GripperCommand, JointVector, Method, Phase, Plan, PlanSegment, RobotModel, Scene, SceneSnapshot, Segment,
    trajectory_digest,
};

use super::core_rollout::{CoreRollout, RolloutEnd, RolloutOutcome, run_core_rollout};
use crate::env::{EnvConfig, EnvError, TaskPool};
use crate::planner::grasp::{GRASPS, GraspChoice, OFF_CENTRE_GRASPS, pre_grasp_index, screen_from_pre_grasp};
use crate::planner::ik_grasps::first_certified_grasp;
use crate::planner::ik_method::{IkMethod, PlanError};
use crate::planner::method::{FailureKind, MethodError, MethodName, MethodPlan, PlanMethod, RepairReport, TaskContext};
use crate::planner::probe::move_looks_clear;
use crate::planner::screen::{ScreenError, Screening, screen};
use crate::planner::task::HOME;
use crate::planner::trajectory::{PlannedTask, TrajectoryPoint};
use crate::twin::{CertifyError, Grasp, Twin, TwinState};

/// Why the adaptive method gave no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AdaptiveError {
    /// The IK path could not be made at all.
    #[error(transparent)]
    Ik(#[from] PlanError),
    /// Screening failed (a fault of the plan, not a collision).
    #[error(transparent)]
    Screen(#[from] ScreenError),
    /// The collision is in a phase the policy does not repair.
    #[error("the IK path collides in the {phase:?} phase ({pair}); only approach-phase collisions are repaired")]
    NotRepairable {
        /// The phase.
        phase: Phase,
        /// The colliding pair.
        pair: String,
    },
    /// Every grasp of the cube collides from its pre-grasp on (the straight
    /// descent, the close or later): no repair of the approach span can help.
    #[error(
        "no clear grasp: at each of the {grasps} grasps tried (quarter turns of yaw, standard and high, centred and off-centre) the IK path from the pre-grasp on collides; the cube's own grasp hits {pair} in the {phase:?} phase"
    )]
    NoClearGrasp {
        /// Grasps tried.
        grasps: u32,
        /// The phase of the collision with the cube's own grasp.
        phase: Phase,
        /// Its colliding pair.
        pair: String,
    },
    /// Every try failed.
    #[error(
        "no collision-free repair of the approach span in {tries} tries at {grasps} grasp(s) (IK collided with {pair}); the closest a try got to the grasp point: {closest_mm:.0} mm; endings at the first grasp: {endings}"
    )]
    RepairFailed {
        /// Tries made, at every grasp repaired.
        tries: u32,
        /// Grasps whose approach span the policy tried to repair.
        grasps: u32,
        /// The pair the IK path hit.
        pair: String,
        /// The least distance of the TCP from the grasp point over every try, millimetres.
        closest_mm: f32,
        /// How the tries at the first grasp ended.
        endings: String,
    },
    /// No collision-free hand-over point on the IK approach move.
    #[error("no collision-free hand-over point on the IK approach move ({0})")]
    NoHandover(String),
    /// The environment refused (a bug or a bad scene).
    #[error("repair rollout: {0}")]
    Env(#[from] EnvError),
}

/// The adaptive planner: the IK method plus the approach policy.
#[derive(Debug)]
pub struct AdaptiveMethod {
    ik: IkMethod,
    policy: Box<Int8Policy>,
    model: RobotModel,
    cell: CellSpec,
    env: EnvConfig,
    tries: u32,
    seed: u64,
}

impl AdaptiveMethod {
    /// A planner with the approach `policy`, up to `tries` rollouts a task.
    pub fn new(
        model: &RobotModel,
        cell: &CellSpec,
        policy: Box<Int8Policy>,
        env: EnvConfig,
        tries: u32,
        seed: u64,
    ) -> Result<Self, twinarm_shared::ModelError> {
        Ok(Self {
            ik: IkMethod::new(model, cell)?,
            policy,
            model: *model,
            cell: *cell,
            env,
            tries: tries.max(1),
            seed,
        })
    }

    /// The IK method underneath.
    pub fn ik(&self) -> &IkMethod {
        &self.ik
    }

    /// Plans cube `cube` of `scene` from `start`, screened in `twin` (the
    /// scene's twin): the IK plan when it is clear, else the repaired one.
    pub fn plan(
        &self,
        scene: &Scene,
        twin: &Twin,
        cube: u8,
        start: &JointVector,
    ) -> Result<(PlannedTask, Screening, RepairReport), AdaptiveError> {
        let ik = self.ik.plan(scene, cube, start)?;
        let screened = screen(twin, &ik)?;
        let Screening::Collision { collision, phase } = screened else {
            return Ok((ik, screened, RepairReport::default()));
        };
        let pair = format!("{} / {}", collision.pair.0, collision.pair.1);
        // 1. the cube's other grasps (quarter turns, the high grasp) by IK
        // alone: the first whose whole IK path the twin certifies
        let mut grasps = 1;
        let mut candidates = vec![(GraspChoice::STANDARD, ik, Screening::Collision { collision, phase })];
        let found = first_certified_grasp(
            &self.ik,
            twin,
            scene,
            cube,
            start,
            &GRASPS[1..],
            &mut grasps,
            &mut candidates,
        )?;
        if let Some((grasp, planned, screened)) = found {
            return Ok((planned, screened, RepairReport::by_ik(grasp)));
        }
        // 2. the policy repairs the approach span: the grasps whose IK path
        // is clear from the pre-grasp on, a try at each in turn (so the
        // first repair found is the cheapest), up to the bound at each
        let mut first_error: Option<AdaptiveError> = None;
        let mut tries = 0;
        let mut repairs = self.prepare_repairs(scene, twin, cube, start, candidates, &pair, &mut first_error)?;
        if let Some(done) = self.run_tries(&mut repairs, twin, start, &mut tries)? {
            return Ok(done);
        }
        // 3. the last resort: the pads slid along the cube's faces (a
        // centred grasp, even the policy's, is the better grip), by IK
        // alone, then repaired as above
        let mut off_centre = Vec::new();
        let found = first_certified_grasp(
            &self.ik,
            twin,
            scene,
            cube,
            start,
            &OFF_CENTRE_GRASPS,
            &mut grasps,
            &mut off_centre,
        )?;
        if let Some((grasp, planned, screened)) = found {
            let mut report = RepairReport::by_ik(grasp);
            report.tries = tries;
            return Ok((planned, screened, report));
        }
        let mut more = self.prepare_repairs(scene, twin, cube, start, off_centre, &pair, &mut first_error)?;
        if let Some(done) = self.run_tries(&mut more, twin, start, &mut tries)? {
            return Ok(done);
        }
        repairs.extend(more);
        if let Some(first) = repairs.first() {
            return Err(AdaptiveError::RepairFailed {
                tries,
                grasps: repairs.len() as u32,
                pair,
                closest_mm: repairs.iter().map(|r| r.closest_goal_m).fold(f32::INFINITY, f32::min) * 1e3,
                endings: super::rl_method::count(first.endings.clone()),
            });
        }
        Err(match first_error {
            Some(AdaptiveError::NoClearGrasp { phase, pair, .. }) => {
                AdaptiveError::NoClearGrasp { grasps, phase, pair }
            }
            Some(e) => e,
            None => AdaptiveError::NotRepairable { phase, pair },
        })
    }

    /// Tries the repairs in turn, a try at each per round, up to the
    /// configured bound of rounds; `tries` counts every try.
    fn run_tries(
        &self,
        repairs: &mut [GraspRepair],
        twin: &Twin,
        start: &JointVector,
        tries: &mut u32,
    ) -> Result<Option<(PlannedTask, Screening, RepairReport)>, AdaptiveError> {
        if repairs.is_empty() {
            return Ok(None);
        }
        for _ in 0..self.tries {
            for r in repairs.iter_mut() {
                *tries += 1;
                if let Some((planned, screened, mut report)) = self.try_repair(r, twin, start)? {
                    report.tries = *tries;
                    return Ok(Some((planned, screened, report)));
                }
            }
        }
        Ok(None)
    }
}

impl PlanMethod for AdaptiveMethod {
    fn name(&self) -> MethodName {
        MethodName::Adaptive
    }

    fn plan_task(&self, task: &TaskContext<'_>) -> Result<MethodPlan, MethodError> {
        match self.plan(task.scene, task.twin, task.cube, task.start) {
            Ok(repaired) => Ok(MethodPlan::repaired(repaired)),
            Err(AdaptiveError::Screen(e)) => Err(MethodError::Screen(e)),
            Err(e @ AdaptiveError::Ik(_)) => Err(MethodError::failed(FailureKind::Unreachable, &e)),
            Err(e @ AdaptiveError::NoClearGrasp { .. }) => Err(MethodError::failed(FailureKind::NoClearGrasp, &e)),
            Err(e) => Err(MethodError::failed(FailureKind::RepairFailed, &e)),
        }
    }

    fn ik(&self) -> &IkMethod {
        &self.ik
    }

    fn repairs_ik_path(&self) -> bool {
        true
    }
}
