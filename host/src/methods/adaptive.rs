//! The paper's adaptive method (section 2.3, Fig. 2-3): plan with IK,
//! screen in the twin; if the path collides on the way to the cube, keep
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

use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::{
    CellSpec, GripperCommand, JointVector, Method, Phase, Plan, PlanSegment, RobotModel, Scene, SceneSnapshot, Segment,
    trajectory_digest,
};

use super::core_rollout::{CoreRollout, RolloutEnd, RolloutOutcome, run_core_rollout};
use crate::env::{EnvConfig, EnvError, TaskPool};
use crate::planner::grasp::{
    GRASPS, GraspChoice, OFF_CENTRE_GRASPS, grasp_looks_clear, pre_grasp_index, screen_from_pre_grasp,
};
use crate::planner::ik_method::{IkMethod, PlanError};
use crate::planner::method::{FailureKind, MethodError, MethodName, MethodPlan, PlanMethod, RepairReport, TaskContext};
use crate::planner::probe::move_looks_clear;
use crate::planner::screen::{ScreenError, Screening, screen};
use crate::planner::task::HOME;
use crate::planner::trajectory::{PlannedTask, TrajectoryPoint};
use crate::twin::{CertifyError, Grasp, Twin, TwinState};

/// Where along the IK approach move (fraction from the start) the policy
/// may take over (P1); the tries cycle over those whose IK prefix is
/// collision-free, in this order (the policy was trained from 0.6 .. 1),
/// those with `adaptive.approach_min_clearance_m` of clearance (where the
/// policy's training starts are) before the others.
const HANDOVER_FRACTIONS: [f32; 5] = [0.6, 0.45, 0.3, 0.15, 0.0];
/// Where along the straight joint line from HOME to the pre-grasp P1 may
/// also lie, when the task does not start at HOME: the approach policy's
/// training starts (`adaptive.approach_from` .. 1 of that line), reached
/// from the start by a certified joint move. Tried first.
const HOME_HANDOVER_FRACTIONS: [f32; 3] = [0.6, 0.75, 0.9];
/// Longest straight joint-space shortcut tried over the policy's steps.
const MAX_SHORTCUT: usize = 32;
/// Every this many policy steps the rollout tries to rejoin the IK path
/// (P4): a certified straight joint move from where the policy is to an IK
/// point past the collision ends the try.
const INTERCEPT_EVERY: usize = 4;

/// `items` with those whose clearance (`clearance_of`, metres) is at least
/// `need_m` first, each group kept in its order.
fn roomy_first<T, E>(
    items: Vec<T>,
    need_m: f32,
    mut clearance_of: impl FnMut(&T) -> Result<f32, E>,
) -> Result<Vec<T>, E> {
    let mut roomy = Vec::with_capacity(items.len());
    let mut tight = Vec::new();
    for item in items {
        if clearance_of(&item)? >= need_m {
            roomy.push(item);
        } else {
            tight.push(item);
        }
    }
    roomy.extend(tight);
    Ok(roomy)
}

/// The policy's repair of one grasp's IK plan, between its tries.
struct GraspRepair {
    /// The grasp.
    grasp: GraspChoice,
    /// Its IK plan.
    ik: PlannedTask,
    /// The trajectory indices where a rollout may rejoin the IK plan (P4).
    rejoins: [usize; 2],
    /// The index of the IK plan's close.
    close: usize,
    /// The scene as the core sees it, its goal the grasp point.
    snapshot: SceneSnapshot,
    /// The hand-over points (P1) whose move from the start is collision-free, in the order tried.
    handovers: Vec<Handover>,
    /// Tries made.
    tries: u32,
    /// How the failed tries ended.
    endings: Vec<String>,
    /// The least distance of the TCP from the grasp point over the tries, metres.
    closest_goal_m: f32,
}

/// A hand-over point P1.
#[derive(Clone, Copy, Debug)]
struct Handover {
    /// Its fraction of the line it lies on.
    fraction: f32,
    /// The line runs from HOME to the pre-grasp (else: the IK approach move, from the start).
    from_home: bool,
    /// Its joints.
    joints: JointVector,
}

/// How a successful rollout ended.
struct Rollout {
    /// The joints of every policy step.
    path: Vec<JointVector>,
    /// The IK trajectory index the policy rejoins (P4).
    rejoin: usize,
}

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
        for grasp in GRASPS.into_iter().skip(1) {
            let Some((planned, screened)) = self.ik_grasp(scene, twin, cube, start, grasp, &mut grasps)? else {
                continue;
            };
            if let Screening::Clear { .. } = screened {
                return Ok((planned, screened, RepairReport::by_ik(grasp)));
            }
            candidates.push((grasp, planned, screened));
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
        for grasp in OFF_CENTRE_GRASPS {
            let Some((planned, screened)) = self.ik_grasp(scene, twin, cube, start, grasp, &mut grasps)? else {
                continue;
            };
            if let Screening::Clear { .. } = screened {
                let mut report = RepairReport::by_ik(grasp);
                report.tries = tries;
                return Ok((planned, screened, report));
            }
            off_centre.push((grasp, planned, screened));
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

    /// The repairs of `candidates` (grasps whose IK path collides) that can
    /// be tried; why the others cannot goes to `first_error` (the most
    /// specific reason kept). Screening and environment faults end the plan.
    #[allow(clippy::too_many_arguments)]
    fn prepare_repairs(
        &self,
        scene: &Scene,
        twin: &Twin,
        cube: u8,
        start: &JointVector,
        candidates: Vec<(GraspChoice, PlannedTask, Screening)>,
        pair: &str,
        first_error: &mut Option<AdaptiveError>,
    ) -> Result<Vec<GraspRepair>, AdaptiveError> {
        let mut repairs = Vec::new();
        for (grasp, candidate, _) in candidates {
            match self.prepare_repair(scene, twin, cube, start, candidate, grasp, pair) {
                Ok(r) => repairs.push(r),
                Err(e @ (AdaptiveError::Screen(_) | AdaptiveError::Env(_))) => return Err(e),
                Err(e) => {
                    // a missing hand-over point says more than a blocked grasp
                    let better = !matches!(e, AdaptiveError::NoClearGrasp { .. })
                        && matches!(first_error, Some(AdaptiveError::NoClearGrasp { .. }));
                    if first_error.is_none() || better {
                        *first_error = Some(e);
                    }
                }
            }
        }
        Ok(repairs)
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

    /// The IK plan of `grasp` of cube `cube` from `start`, screened in
    /// `twin`; `None` when the grasp is out of reach or blocked at the cube
    /// itself (a cheap look first: [`grasp_looks_clear`]). `counted` counts
    /// the grasps tried (those in reach).
    fn ik_grasp(
        &self,
        scene: &Scene,
        twin: &Twin,
        cube: u8,
        start: &JointVector,
        grasp: GraspChoice,
        counted: &mut u32,
    ) -> Result<Option<(PlannedTask, Screening)>, AdaptiveError> {
        match grasp_looks_clear(&self.ik, twin, scene, cube, start, grasp)? {
            None => return Ok(None), // out of reach, or the cell has no high grasp
            Some(looks_clear) => {
                *counted += 1;
                if !looks_clear {
                    return Ok(None);
                }
            }
        }
        let Ok(planned) = self.ik.plan_grasp(scene, cube, start, grasp) else {
            return Ok(None);
        };
        let screened = screen(twin, &planned)?;
        Ok(Some((planned, screened)))
    }

    /// Readies the policy's repair of the IK plan `ik` (colliding in its
    /// approach span) that grips the cube as `grasp` says: its part from the
    /// pre-grasp on must be clear ([`AdaptiveError::NoClearGrasp`]) and its
    /// approach move must have a collision-free hand-over point.
    #[allow(clippy::too_many_arguments)]
    fn prepare_repair(
        &self,
        scene: &Scene,
        twin: &Twin,
        cube: u8,
        start: &JointVector,
        ik: PlannedTask,
        grasp: GraspChoice,
        ik_pair: &str,
    ) -> Result<GraspRepair, AdaptiveError> {
        if let Screening::Collision { collision, phase } = screen_from_pre_grasp(twin, &ik)? {
            return Err(AdaptiveError::NoClearGrasp {
                grasps: 1,
                phase,
                pair: format!("{} / {}", collision.pair.0, collision.pair.1),
            });
        }
        // the IK approach: start -> (open) -> q_pre; the descent starts at the first Grasp point
        let q_pre = ik
            .trajectory
            .iter()
            .rfind(|p| p.phase == Phase::Approach)
            .map_or(*start, |p| p.joints);
        let open = self.ik.geometry().approach_opening_m;
        let lerp = |from: &JointVector, u: f32| {
            let mut q = *from;
            for (v, (a, b)) in q.rad.iter_mut().zip(from.rad.iter().zip(q_pre.rad.iter())) {
                *v = a + (b - a) * u;
            }
            q
        };
        let free = |q: JointVector| TwinState::new(q, open).with_grasp(Grasp::Free);
        let home_line: &[f32] = if *start != HOME { &HOME_HANDOVER_FRACTIONS } else { &[] };
        let candidates = home_line
            .iter()
            .map(|&u| Handover {
                fraction: u,
                from_home: true,
                joints: lerp(&HOME, u),
            })
            .chain(HANDOVER_FRACTIONS.iter().map(|&u| Handover {
                fraction: u,
                from_home: false,
                joints: lerp(start, u),
            }));
        let mut handovers = Vec::new();
        for h in candidates {
            match twin.certify_path(&[free(*start), free(h.joints)]) {
                Ok(_) => handovers.push(h),
                Err(CertifyError::Collision(_)) => {}
                Err(CertifyError::Input(e)) => return Err(ScreenError::from(e).into()),
            }
        }
        if handovers.is_empty() {
            return Err(AdaptiveError::NoHandover(ik_pair.to_string()));
        }
        // those with room to move first (the policy's training starts have it), in order
        let need = self.env.adaptive.approach_min_clearance_m;
        let handovers = roomy_first(handovers, need, |h| {
            twin.check_within(&free(h.joints), need)
                .map(|c| c.clearance_m)
                .map_err(ScreenError::from)
        })?;
        let pool = TaskPool::for_plan(&self.model, &self.cell, scene, cube, &ik)?;
        // P4 candidates: the IK pre-grasp and its descent, up to the grasp
        let q_pre_at = pre_grasp_index(&ik);
        let close = ik
            .trajectory
            .iter()
            .position(|p| p.held_cube == Some(cube))
            .ok_or(ScreenError::NoGrasp(cube))?;
        Ok(GraspRepair {
            grasp,
            rejoins: [q_pre_at, (q_pre_at + close) / 2],
            close,
            ik,
            snapshot: pool.tasks()[0].snapshot,
            handovers,
            tries: 0,
            endings: Vec::new(),
            closest_goal_m: f32::INFINITY,
        })
    }

    /// One more try of repair `r`: a rollout from its next hand-over point,
    /// fused and screened; `None` when the try failed (its ending recorded).
    fn try_repair(
        &self,
        r: &mut GraspRepair,
        twin: &Twin,
        start: &JointVector,
    ) -> Result<Option<(PlannedTask, Screening, RepairReport)>, AdaptiveError> {
        let open = self.ik.geometry().approach_opening_m;
        let free = |q: JointVector| TwinState::new(q, open).with_grasp(Grasp::Free);
        let (ik, rejoins, close) = (&r.ik, r.rejoins, r.close);
        let rejoin_at = |q: &JointVector| -> Option<usize> {
            rejoins.iter().copied().find(|&j| {
                let to = ik.trajectory[j].joints;
                j < close
                    && move_looks_clear(twin, q, &to, open, Grasp::Free)
                    && twin.certify_path(&[free(*q), free(to)]).is_ok()
            })
        };
        let k = r.tries;
        r.tries += 1;
        // the tries cycle over the collision-free hand-over points, latest first
        let h = r.handovers[k as usize % r.handovers.len()];
        let (u, p1) = (h.fraction, h.joints);
        let Some(Rollout { path, rejoin }) = self.rollout(
            twin,
            &r.snapshot,
            ik.plan.cube_id,
            p1,
            k / r.handovers.len() as u32,
            close - 1,
            &rejoin_at,
            &mut r.endings,
            &mut r.closest_goal_m,
        )?
        else {
            return Ok(None);
        };
        let (planned, waypoints) = self.fuse(ik, start, p1, &path, rejoin, twin, open)?;
        let screened = screen(twin, &planned)?;
        if let Screening::Collision { collision, phase } = screened {
            r.endings.push(format!(
                "fused path hit {} / {} in {phase:?}",
                collision.pair.0, collision.pair.1
            ));
            return Ok(None);
        }
        Ok(Some((
            planned,
            screened,
            RepairReport {
                needed: true,
                tries: k + 1,
                handover_fraction: Some(u),
                handover_from_home: h.from_home,
                policy_steps: path.len() as u32,
                policy_waypoints: waypoints,
                grasp_turns: r.grasp.quarter_turns,
                grasp_high: r.grasp.high,
                grasp_offset_mm: r.grasp.offset_mm,
            },
        )))
    }

    /// One rollout of the approach policy from `p1` through the core's path
    /// generator ([`run_core_rollout`]; try `k`: the first greedy, the rest
    /// sampled with their own seeds), ended by reaching the cube (rejoining
    /// the IK path at its grasp, `grasp_at`) or by `rejoin_at` finding a
    /// certified move back onto the IK path; `None` (with the ending
    /// recorded) when it failed.
    #[allow(clippy::too_many_arguments)]
    fn rollout(
        &self,
        twin: &Twin,
        snapshot: &SceneSnapshot,
        cube: u8,
        p1: JointVector,
        k: u32,
        grasp_at: usize,
        rejoin_at: &dyn Fn(&JointVector) -> Option<usize>,
        endings: &mut Vec<String>,
        closest_goal_m: &mut f32,
    ) -> Result<Option<Rollout>, AdaptiveError> {
        let spec = CoreRollout {
            start: p1,
            snapshot: *snapshot,
            cube,
            opening_m: self.ik.geometry().approach_opening_m,
            goal_m: snapshot.goal_m,
            goal_joints_rad: snapshot.goal_joints_rad,
            tolerance_m: self.env.grab.distance_m,
            max_steps: self.env.approach.max_steps,
            seed: self.seed ^ u64::from(k).wrapping_mul(0x9E37_79B9_7F4A_7C15),
            stochastic: k != 0,
        };
        let RolloutOutcome {
            points: path,
            end,
            closest_goal_m: closest,
        } = run_core_rollout(self.ik.solver(), &self.policy, twin, &spec, INTERCEPT_EVERY, rejoin_at)
            .map_err(ScreenError::from)?;
        *closest_goal_m = closest_goal_m.min(closest);
        let rejoin = match end {
            RolloutEnd::Reached => grasp_at,
            RolloutEnd::Rejoined(j) => j,
            other => {
                endings.push(format!("{other:?}"));
                return Ok(None);
            }
        };
        if path.is_empty() {
            endings.push("no policy step".into());
            return Ok(None);
        }
        Ok(Some(Rollout { path, rejoin }))
    }

    /// The fused plan: IK to P1, the policy's path (shortcut), a joint move
    /// back onto the IK path at trajectory point `rejoin` (P4: the
    /// pre-grasp, a point of the descent, or the grasp), then the IK plan
    /// from there on.
    #[allow(clippy::too_many_arguments)]
    fn fuse(
        &self,
        ik: &PlannedTask,
        start: &JointVector,
        p1: JointVector,
        path: &[JointVector],
        rejoin: usize,
        twin: &Twin,
        open: f32,
    ) -> Result<(PlannedTask, u32), AdaptiveError> {
        let cube = ik.plan.cube_id;
        let close = ik
            .trajectory
            .iter()
            .position(|p| p.held_cube == Some(cube))
            .ok_or(ScreenError::NoGrasp(cube))?;
        let close_segment = ik
            .plan
            .segments
            .iter()
            .position(|s| {
                matches!(
                    s.segment,
                    Segment::Gripper {
                        command: GripperCommand::Close
                    }
                )
            })
            .ok_or(ScreenError::NoGrasp(cube))?;
        if rejoin >= close {
            return Err(ScreenError::NoGrasp(cube).into());
        }
        let policy = shortcut(twin, p1, path, open, cube);
        let mut plan = Plan {
            cube_id: cube,
            start: *start,
            segments: heapless::Vec::new(),
            trajectory_digest: 0,
        };
        let too_many = |_| AdaptiveError::Ik(PlanError::TooManySegments);
        let point = |q: JointVector, phase: Phase| TrajectoryPoint {
            joints: q,
            opening_m: open,
            held_cube: None,
            phase,
        };
        let mut trajectory = vec![point(*start, Phase::Approach), point(*start, Phase::Approach)];
        plan.segments
            .push(PlanSegment {
                segment: Segment::Gripper {
                    command: GripperCommand::Open,
                },
                made_by: Method::Ik,
                phase: Phase::Approach,
            })
            .map_err(too_many)?;
        let mut joint_segment = |qs: &[JointVector], by: Method, phase: Phase, plan: &mut Plan| {
            let mut v = heapless::Vec::new();
            for q in qs {
                v.push(*q).map_err(|_| AdaptiveError::Ik(PlanError::TooManyWaypoints))?;
                trajectory.push(point(*q, phase));
            }
            plan.segments
                .push(PlanSegment {
                    segment: Segment::Joint { waypoints: v },
                    made_by: by,
                    phase,
                })
                .map_err(too_many)
        };
        if p1 != *start {
            joint_segment(&[p1], Method::Ik, Phase::Approach, &mut plan)?;
        }
        // the policy's moves close in on the cube (finger contact with it allowed, as in training)
        for chunk in policy.chunks(twinarm_shared::MAX_WAYPOINTS) {
            joint_segment(chunk, Method::Policy, Phase::Grasp, &mut plan)?;
        }
        // back onto the IK path at P4, then the rest of its descent
        let tail: Vec<JointVector> = ik.trajectory[rejoin..close].iter().map(|p| p.joints).collect();
        for chunk in tail.chunks(twinarm_shared::MAX_WAYPOINTS) {
            joint_segment(chunk, Method::Ik, Phase::Grasp, &mut plan)?;
        }
        for s in &ik.plan.segments[close_segment..] {
            plan.segments.push(s.clone()).map_err(too_many)?;
        }
        trajectory.extend_from_slice(&ik.trajectory[close..]);
        plan.trajectory_digest = trajectory_digest(trajectory.iter().map(|p| p.joints));
        Ok((
            PlannedTask {
                plan,
                trajectory,
                tilted: ik.tilted,
            },
            policy.len() as u32,
        ))
    }
}

/// The policy's path with straight joint-space shortcuts wherever the twin
/// certifies them (longest first, up to [`MAX_SHORTCUT`] steps), from `p1`;
/// finger contact with the target cube is allowed, as in the rollout.
fn shortcut(twin: &Twin, p1: JointVector, path: &[JointVector], open: f32, cube: u8) -> Vec<JointVector> {
    let free = |q: JointVector| TwinState::new(q, open).with_grasp(Grasp::AtCube(cube));
    let mut out = Vec::new();
    let mut here = p1;
    let mut i = 0usize; // path[..i] is covered
    while i < path.len() {
        let mut next = i; // take at least one step
        let mut span = MAX_SHORTCUT.min(path.len() - i);
        while span > 1 {
            let j = i + span - 1;
            if move_looks_clear(twin, &here, &path[j], open, Grasp::AtCube(cube))
                && twin.certify_path(&[free(here), free(path[j])]).is_ok()
            {
                next = j;
                break;
            }
            span /= 2;
        }
        here = path[next];
        out.push(here);
        i = next + 1;
    }
    out
}

impl PlanMethod for AdaptiveMethod {
    fn name(&self) -> MethodName {
        MethodName::Adaptive
    }

    fn plan_task(&self, task: &TaskContext<'_>) -> Result<MethodPlan, MethodError> {
        match self.plan(task.scene, task.twin, task.cube, task.start) {
            Ok((planned, screening, repair)) => Ok(MethodPlan {
                planned,
                screening,
                repair: Some(repair),
            }),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_over_points_with_room_come_first_each_group_in_order() {
        // (name, clearance m): the planner's order is the fractions', then roomy before tight
        let items = vec![
            ("0.6", 0.004),
            ("0.45", 0.02),
            ("0.3", 0.01),
            ("0.15", 0.0),
            ("0.0", 0.05),
        ];
        let got = roomy_first(items, 0.01, |h| Ok::<f32, ()>(h.1)).unwrap();
        let names: Vec<&str> = got.iter().map(|h| h.0).collect();
        assert_eq!(names, ["0.45", "0.3", "0.0", "0.6", "0.15"]);
    }

    #[test]
    fn a_failed_clearance_query_is_passed_on() {
        let items = vec![1, 2, 3];
        let got = roomy_first(items, 0.01, |&i| if i == 2 { Err("twin refused") } else { Ok(1.0) });
        assert_eq!(got, Err("twin refused"));
    }
}
