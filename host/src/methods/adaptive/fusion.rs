//! Fusing a successful try into one plan: the IK prefix, the policy's
//! steps shortcut where the twin certifies it, the IK path from the rejoin
//! point, certified again as a whole.

use super::*;

/// Longest straight joint-space shortcut tried over the policy's steps.
pub(super) const MAX_SHORTCUT: usize = 32;

impl AdaptiveMethod {
    /// The fused plan: IK to P1, the policy's path (shortcut), a joint move
    /// back onto the IK path at trajectory point `rejoin` (P4: the
    /// pre-grasp, a point of the descent, or the grasp), then the IK plan
    /// from there on.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn fuse(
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
pub(super) fn shortcut(twin: &Twin, p1: JointVector, path: &[JointVector], open: f32, cube: u8) -> Vec<JointVector> {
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
