//! Builds a plan and its joint trajectory segment by segment, each segment
//! marked with the method that made it; joint segments longer than a
//! plan segment holds are split.

use twinarm_shared::{
    GripperCommand, JointVector, MAX_WAYPOINTS, Method, Phase, Plan, PlanSegment, Segment, trajectory_digest,
};

use super::ik_method::PlanError;
use super::trajectory::{PlannedTask, TrajectoryPoint};

/// A plan under construction.
pub(crate) struct Builder {
    pub(crate) plan: Plan,
    pub(crate) trajectory: Vec<TrajectoryPoint>,
    pub(crate) opening_m: f32,
    pub(crate) held: Option<u8>,
    pub(crate) tilted: bool,
    pub(crate) method: Method,
}

impl Builder {
    /// An empty plan for `cube_id` from `start`, fingers `opening_m` apart.
    pub(crate) fn new(cube_id: u8, start: JointVector, opening_m: f32, method: Method) -> Self {
        Self {
            plan: Plan {
                cube_id,
                start,
                segments: heapless::Vec::new(),
                trajectory_digest: 0,
            },
            trajectory: vec![TrajectoryPoint {
                joints: start,
                opening_m,
                held_cube: None,
                phase: Phase::Approach,
            }],
            opening_m,
            held: None,
            tilted: false,
            method,
        }
    }

    /// The joints where the trajectory stands.
    pub(crate) fn last(&self) -> JointVector {
        self.trajectory.last().map_or(self.plan.start, |p| p.joints)
    }

    fn push(&mut self, segment: Segment, phase: Phase) -> Result<(), PlanError> {
        self.plan
            .segments
            .push(PlanSegment {
                segment,
                made_by: self.method,
                phase,
            })
            .map_err(|_| PlanError::TooManySegments)
    }

    /// Joint moves through `waypoints` (split into segments of at most
    /// [`MAX_WAYPOINTS`]).
    pub(crate) fn joints(&mut self, waypoints: &[JointVector], phase: Phase) -> Result<(), PlanError> {
        for chunk in waypoints.chunks(MAX_WAYPOINTS) {
            let mut v = heapless::Vec::new();
            for q in chunk {
                v.push(*q).map_err(|_| PlanError::TooManyWaypoints)?;
                self.trajectory.push(TrajectoryPoint {
                    joints: *q,
                    opening_m: self.opening_m,
                    held_cube: self.held,
                    phase,
                });
            }
            self.push(Segment::Joint { waypoints: v }, phase)?;
        }
        Ok(())
    }

    /// A gripper command, standing still: the fingers go to `opening_m`
    /// holding `held`.
    pub(crate) fn gripper(
        &mut self,
        command: GripperCommand,
        opening_m: f32,
        held: Option<u8>,
        phase: Phase,
    ) -> Result<(), PlanError> {
        self.opening_m = opening_m;
        self.held = held;
        let q = self.last();
        self.trajectory.push(TrajectoryPoint {
            joints: q,
            opening_m,
            held_cube: held,
            phase,
        });
        self.push(Segment::Gripper { command }, phase)
    }

    /// The finished plan, its digest set.
    pub(crate) fn finish(mut self) -> PlannedTask {
        self.plan.trajectory_digest = trajectory_digest(self.trajectory.iter().map(|p| p.joints));
        PlannedTask {
            plan: self.plan,
            trajectory: self.trajectory,
            tilted: self.tilted,
        }
    }
}
