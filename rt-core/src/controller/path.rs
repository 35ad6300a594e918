//! The plan's trajectory points, generated one at a time: the path the host
//! certifies and the core regenerates. Independent of the servo period and of
//! anything measured: the same plan, snapshot and policies give the same
//! points, bit for bit, in the host's planner and in `twinarm-rt`.
//!
//! The points: the plan's start; per joint segment its waypoints; per gripper
//! command the joints standing still, then the command; per Cartesian segment
//! each warm-started fixed-budget CCD step's joints until converged; per
//! policy segment each decision's joints (the current joints plus -1/0/+1
//! degree per joint). Consecutive points are joined by straight lines in
//! joint space. [`twinarm_shared::trajectory_digest`] of the points is the
//! plan's digest.

use nalgebra::Vector3;
use twinarm_shared::{
    GripperCommand, JOINT_COUNT, JOINT_STEP_RAD, JointVector, Plan, PolicyCurriculum, PolicySegment, SceneSnapshot,
    Segment,
};

use super::fault::Fault;
use crate::ik::{IkSolver, IkState, PoseTarget};
use crate::observation::build_observation_at;
use crate::policy::{Int8Policy, Pcg32, greedy_action, sample_action};

/// The policies a controller runs, one per curriculum (index
/// [`PolicyCurriculum::index`]); `None` where none is loaded.
pub type Policies<'p> = [Option<&'p Int8Policy>; 3];

/// Work units: what a call of [`PathGenerator::next_item`] may cost, so
/// callers can bound the work per step.
pub mod cost {
    /// A waypoint, a gripper command or a segment boundary.
    pub const ITEM: u32 = 1;
    /// One int8 policy pass (about 3 us).
    pub const POLICY_PASS: u32 = 4;
    /// One fixed-budget CCD step.
    pub const IK_STEP: u32 = 16;
    /// The dearest call.
    pub const MAX: u32 = IK_STEP;
}

/// One item of the path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PathItem {
    /// A trajectory point: go there in a straight joint-space line.
    Point(JointVector),
    /// Command the gripper, standing still (the point before it is where).
    Gripper(GripperCommand),
    /// Segment `index` is complete.
    SegmentEnd(u16),
    /// The plan is complete.
    End,
}

/// Where the generation stands inside a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Stage {
    /// The start point is still to come.
    Start,
    /// Inside segment `segment`, `index` items into it.
    In,
    /// A hold point, then the gripper command, come next.
    GripperHold(GripperCommand),
    /// A gripper command follows the hold point just given.
    GripperNext(GripperCommand),
    /// The segment is over: its end marker comes next.
    EndOfSegment,
    /// Every segment done: only `End` from now on.
    Finished,
}

/// Generates a plan's path item by item. Cheap to copy (the plan is borrowed
/// at each call), so a second generator can run ahead to verify.
#[derive(Clone, Copy, Debug)]
pub struct PathGenerator {
    stage: Stage,
    segment: u16,
    index: u32,
    q: JointVector,
    gripper_closed: bool,
    ik: IkState,
    rng: Pcg32,
    ended: bool,
}

impl PathGenerator {
    /// A generator at the start of `plan`, with the gripper closed or not.
    pub fn new(plan: &Plan, gripper_closed: bool) -> Self {
        Self {
            stage: Stage::Start,
            segment: 0,
            index: 0,
            q: plan.start,
            gripper_closed,
            ik: IkState::new(plan.start),
            rng: Pcg32::new(0, 0),
            ended: false,
        }
    }

    /// The segment being generated (the plan's length once finished).
    pub fn segment(&self) -> u16 {
        self.segment
    }

    /// The last point given.
    pub fn joints(&self) -> &JointVector {
        &self.q
    }

    /// The gripper state after the last command given.
    pub fn gripper_closed(&self) -> bool {
        self.gripper_closed
    }

    /// True once `End` has been given.
    pub fn finished(&self) -> bool {
        self.ended
    }

    fn enter(&mut self, plan: &Plan) {
        self.index = 0;
        match plan.segments.get(usize::from(self.segment)).map(|s| &s.segment) {
            Some(Segment::Cartesian { .. }) => self.ik = IkState::new(self.q),
            Some(Segment::Policy(p)) => self.rng = Pcg32::new(p.seed, u64::from(self.segment)),
            _ => {}
        }
    }

    /// The next item. Bounded work: at most one CCD step or one policy pass
    /// ([`cost`] says how much). Errors are the faults of the path itself
    /// (a policy leaving the limits, a budget spent); after one, the
    /// generator stays where it was.
    pub fn next_item(
        &mut self,
        plan: &Plan,
        snapshot: &SceneSnapshot,
        solver: &IkSolver,
        policies: &Policies<'_>,
    ) -> Result<(PathItem, u32), Fault> {
        match self.stage {
            Stage::Start => {
                self.stage = if plan.segments.is_empty() {
                    Stage::Finished
                } else {
                    Stage::In
                };
                self.segment = 0;
                self.enter(plan);
                Ok((PathItem::Point(self.q), cost::ITEM))
            }
            Stage::GripperHold(c) => {
                self.stage = Stage::GripperNext(c);
                Ok((PathItem::Point(self.q), cost::ITEM))
            }
            Stage::GripperNext(c) => {
                self.gripper_closed = c == GripperCommand::Close;
                self.stage = Stage::EndOfSegment;
                Ok((PathItem::Gripper(c), cost::ITEM))
            }
            Stage::EndOfSegment => self.next_item_after_segment(plan),
            Stage::Finished => {
                self.ended = true;
                Ok((PathItem::End, cost::ITEM))
            }
            Stage::In => self.in_segment(plan, snapshot, solver, policies),
        }
    }

    fn in_segment(
        &mut self,
        plan: &Plan,
        snapshot: &SceneSnapshot,
        solver: &IkSolver,
        policies: &Policies<'_>,
    ) -> Result<(PathItem, u32), Fault> {
        let seg = self.segment;
        let Some(s) = plan.segments.get(usize::from(seg)) else {
            self.stage = Stage::Finished;
            self.ended = true;
            return Ok((PathItem::End, cost::ITEM));
        };
        match &s.segment {
            Segment::Joint { waypoints } => match waypoints.get(self.index as usize) {
                Some(q) => {
                    self.index += 1;
                    self.q = *q;
                    if self.index as usize >= waypoints.len() {
                        self.stage = Stage::EndOfSegment;
                    }
                    Ok((PathItem::Point(*q), cost::ITEM))
                }
                None => self.next_item_after_segment(plan),
            },
            Segment::Gripper { command } => {
                self.stage = Stage::GripperNext(*command);
                Ok((PathItem::Point(self.q), cost::ITEM))
            }
            Segment::Cartesian {
                position_m,
                yaw_rad,
                max_steps,
            } => {
                if self.index >= u32::from(*max_steps) {
                    return Err(Fault::CartesianNotReached { segment: seg });
                }
                let target = PoseTarget::tool_down(*position_m, *yaw_rad);
                let r = solver
                    .step_pose(&mut self.ik, &target)
                    .map_err(|_| Fault::CartesianGoalRefused { segment: seg })?;
                self.index += 1;
                self.q = r.joints;
                if r.converged {
                    self.stage = Stage::EndOfSegment;
                }
                Ok((PathItem::Point(self.q), cost::IK_STEP))
            }
            Segment::Policy(p) => self.policy_step(plan, p, seg, snapshot, solver, policies),
        }
    }

    fn policy_step(
        &mut self,
        plan: &Plan,
        p: &PolicySegment,
        seg: u16,
        snapshot: &SceneSnapshot,
        solver: &IkSolver,
        policies: &Policies<'_>,
    ) -> Result<(PathItem, u32), Fault> {
        let chain = solver.chain();
        let tcp = chain.tcp(&self.q);
        if p.curriculum == PolicyCurriculum::Approach && (tcp.t - Vector3::from(p.goal_m)).norm() <= p.tolerance_m {
            self.stage = Stage::EndOfSegment;
            return self.next_item_after_segment(plan);
        }
        if self.index >= p.max_steps {
            return Err(Fault::PolicyGoalNotReached { segment: seg });
        }
        let Some(policy) = policies[p.curriculum.index()] else {
            // load() refuses such a plan; a generator used without it stops here
            return Err(Fault::PolicyGoalNotReached { segment: seg });
        };
        let mut snap = *snapshot;
        snap.goal_m = p.goal_m;
        snap.goal_joints_rad = p.goal_joints_rad;
        let obs = build_observation_at(
            chain,
            &tcp,
            &self.q,
            self.gripper_closed,
            self.gripper_closed,
            false,
            &snap,
        );
        let logits = policy.forward(&obs);
        let action = if p.stochastic {
            sample_action(&logits, &mut self.rng)
        } else {
            greedy_action(&logits)
        };
        let mut q = self.q;
        for j in 0..JOINT_COUNT {
            q.rad[j] += f32::from(action.joint_steps[j]) * JOINT_STEP_RAD;
            if !(q.rad[j] >= chain.lower_rad()[j] && q.rad[j] <= chain.upper_rad()[j]) {
                return Err(Fault::PolicyJointLimit {
                    segment: seg,
                    joint: j as u8,
                });
            }
        }
        self.index += 1;
        self.q = q;
        let toggles = match p.curriculum {
            PolicyCurriculum::Approach => None,
            PolicyCurriculum::Grab => (action.gripper_close && !self.gripper_closed).then_some(GripperCommand::Close),
            PolicyCurriculum::Place => (!action.gripper_close && self.gripper_closed).then_some(GripperCommand::Open),
        };
        if let Some(c) = toggles {
            // the move first, then the gripper standing still there (as the training env)
            self.stage = Stage::GripperHold(c);
        }
        Ok((PathItem::Point(q), cost::POLICY_PASS))
    }

    /// The segment is over: its end marker, and the next segment entered.
    fn next_item_after_segment(&mut self, plan: &Plan) -> Result<(PathItem, u32), Fault> {
        let done = self.segment;
        self.segment = self.segment.saturating_add(1);
        if usize::from(self.segment) >= plan.segments.len() {
            self.stage = Stage::Finished;
        } else {
            self.stage = Stage::In;
            self.enter(plan);
        }
        Ok((PathItem::SegmentEnd(done), cost::ITEM))
    }
}
