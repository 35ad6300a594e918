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
use crate::planner::screen::{ScreenError, Screening, screen};
use crate::twin::{Grasp, Twin, TwinState};

/// The grasps tried, in quarter turns of yaw from the cube's own (the IK
/// method's) grasp, in this order.
pub const GRASP_TURNS: [i8; 4] = [0, 1, -1, 2];

/// One way of gripping a cube: a quarter turn of yaw from its own, at the
/// standard height (the catch centre just above the cube's middle, where
/// the policies are trained to grab) or the high grasp (the pads on the
/// cube's top, the palm above the obstacles: [`crate::planner::TaskGeometry::high_grasp`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GraspChoice {
    /// Quarter turns of yaw from the cube's own.
    pub quarter_turns: i8,
    /// The high grasp.
    pub high: bool,
    /// How far the pads sit off the middle of the cube's faces, along the
    /// faces (the tool's y axis), millimetres; 0: centred. See
    /// [`OFF_CENTRE_MM`].
    pub offset_mm: i8,
}

impl GraspChoice {
    /// The IK method's own grasp.
    pub const STANDARD: Self = Self {
        quarter_turns: 0,
        high: false,
        offset_mm: 0,
    };

    /// At the standard height, `quarter_turns` from the cube's yaw.
    pub const fn turned(quarter_turns: i8) -> Self {
        Self {
            quarter_turns,
            high: false,
            offset_mm: 0,
        }
    }

    /// The pads' offset along the faces, metres.
    pub fn offset_m(&self) -> f32 {
        f32::from(self.offset_mm) * 1e-3
    }
}

/// The off-centre grasps' offsets, millimetres: the 2 cm pads slid along the
/// cube's 3 cm faces, stopping 1 mm short of the edge (chosen), so that a
/// pad beside an obstacle can keep clear of it where the centred pad hits.
/// The held cube then rides off the TCP by as much, and the place waypoints
/// are shifted so that its centre lands on the target.
pub const OFF_CENTRE_MM: [i8; 2] = [-4, 4];

/// Every grasp the adaptive method tries, in this order: the standard
/// height at each of [`GRASP_TURNS`], then the high grasp at each.
pub const GRASPS: [GraspChoice; 8] = {
    let mut out = [GraspChoice::STANDARD; 8];
    let mut k = 0;
    while k < 8 {
        out[k] = GraspChoice {
            quarter_turns: GRASP_TURNS[k % 4],
            high: k >= 4,
            offset_mm: 0,
        };
        k += 1;
    }
    out
};

/// The off-centre grasps, tried by IK alone after [`GRASPS`] (the policies
/// are trained on centred grasps, so none is repaired): each of [`GRASPS`]
/// at each of [`OFF_CENTRE_MM`].
pub const OFF_CENTRE_GRASPS: [GraspChoice; 16] = {
    let mut out = [GraspChoice::STANDARD; 16];
    let mut k = 0;
    while k < 16 {
        let g = GRASPS[k / 2];
        out[k] = GraspChoice {
            offset_mm: OFF_CENTRE_MM[k % 2],
            ..g
        };
        k += 1;
    }
    out
};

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
/// [`GRASP_TURNS`] at the standard height (the grasps the policies are
/// trained on) that is clear from the pre-grasp on; `None` when no such
/// grasp is clear (or none is in reach).
pub fn first_clear_grasp(
    ik: &IkMethod,
    twin: &Twin,
    scene: &Scene,
    cube: u8,
    start: &JointVector,
) -> Result<Option<PlannedTask>, ScreenError> {
    for turns in GRASP_TURNS {
        let Ok(planned) = ik.plan_grasp(scene, cube, start, GraspChoice::turned(turns)) else {
            continue;
        };
        if let Screening::Clear { .. } = screen_from_pre_grasp(twin, &planned)? {
            return Ok(Some(planned));
        }
    }
    Ok(None)
}

/// Whether grasp `grasp` of cube `cube` looks clear: the arm at the grasp,
/// fingers open around the cube, collides with nothing (finger contact with
/// the cube itself allowed); `None` when the grasp is out of reach (or the
/// cell has no high grasp).
/// About two IK solves and one check: a blocked grasp (most of them are
/// blocked at the cube itself) is skipped without planning and screening
/// its whole path; a clear look still needs the screening.
pub fn grasp_looks_clear(
    ik: &IkMethod,
    twin: &Twin,
    scene: &Scene,
    cube: u8,
    start: &JointVector,
    grasp: GraspChoice,
) -> Result<Option<bool>, ScreenError> {
    let Ok(q) = ik.grasp_joints(scene, cube, start, grasp) else {
        return Ok(None);
    };
    let Ok(open) = ik.geometry_of(grasp).map(|g| g.approach_opening_m) else {
        return Ok(None);
    };
    let state = TwinState::new(q, open).with_grasp(Grasp::AtCube(cube));
    Ok(Some(twin.collides(&state)?.is_none()))
}
