//! Which grasps of a cube the gripper can take. A square cube grips the
//! same at every quarter turn of yaw, but the gripper's palm (9 cm by 5 cm)
//! and fingers do not sit the same beside the obstacles: next to an
//! obstacle one turn may clear where another hits. A grasp is clear when
//! the IK plan from its pre-grasp on (the straight descent, the close, the
//! lift, transfer and place) is certified by the twin; a cube with no clear
//! grasp cannot be picked from above by any method.

use twinarm_shared::{JointVector, Phase, Scene};

use super::ik_method::IkMethod;
use super::trajectory::PlannedTask;
use crate::experiment::screen::{ScreenError, Screening, screen};
use crate::twin::Twin;

/// The grasps tried, in quarter turns of yaw from the cube's own (the IK
/// method's) grasp, in this order.
pub const GRASP_TURNS: [i8; 4] = [0, 1, -1, 2];

/// The index of `planned`'s pre-grasp: its last approach point.
pub fn pre_grasp_index(planned: &PlannedTask) -> usize {
    planned
        .trajectory
        .iter()
        .rposition(|p| p.phase == Phase::Approach)
        .unwrap_or(0)
}

/// Screens `planned` from its pre-grasp on: the part of an IK plan that a
/// repair of the approach span keeps.
pub fn screen_from_pre_grasp(twin: &Twin, planned: &PlannedTask) -> Result<Screening, ScreenError> {
    let tail = PlannedTask {
        plan: planned.plan.clone(),
        trajectory: planned.trajectory[pre_grasp_index(planned)..].to_vec(),
        tilted: planned.tilted,
    };
    screen(twin, &tail)
}

/// The IK plan of cube `cube` from `start` at the first grasp of
/// [`GRASP_TURNS`] that is clear from the pre-grasp on; `None` when no
/// grasp is clear (or none is in reach).
pub fn first_clear_grasp(
    ik: &IkMethod,
    twin: &Twin,
    scene: &Scene,
    cube: u8,
    start: &JointVector,
) -> Result<Option<PlannedTask>, ScreenError> {
    for turns in GRASP_TURNS {
        let Ok(planned) = ik.plan_grasp(scene, cube, start, turns) else {
            continue;
        };
        if let Screening::Clear { .. } = screen_from_pre_grasp(twin, &planned)? {
            return Ok(Some(planned));
        }
    }
    Ok(None)
}
