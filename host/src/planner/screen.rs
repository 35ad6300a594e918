//! Screening a planned task in the twin: its trajectory as twin states, the
//! grasp of each (free, at the cube, holding it), certified piece by piece,
//! and where the released cube lands.

use twinarm_shared::{Cube, Phase, Scene};

use crate::planner::{PlannedTask, TrajectoryPoint};
use crate::twin::{Certified, CertifyError, Grasp, HeldCube, MotionCollision, Twin, TwinError, TwinState};

/// What screening found.
#[derive(Clone, Debug, PartialEq)]
pub enum Screening {
    /// The whole task is certified; the cube lands at `placed`.
    Clear {
        /// The certification figures, both parts summed.
        certified: Certified,
        /// The cube where it was released (dropped flat).
        placed: Cube,
    },
    /// A collision, the first found along the trajectory.
    Collision {
        /// The collision (segment index within its part, s, pair).
        collision: MotionCollision,
        /// The phase of the task where it happened.
        phase: Phase,
    },
}

/// Why a task could not be screened (a fault of the plan, not a collision).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScreenError {
    /// The twin refused a state of the trajectory.
    #[error(transparent)]
    Twin(#[from] TwinError),
    /// The trajectory never holds the cube it is meant to pick.
    #[error("the trajectory never holds cube {0}")]
    NoGrasp(u8),
}

/// A held cube whose bottom is this close to the table still rests on it
/// (at the grasp): it is not checked against the table there.
const RESTING_GAP_M: f32 = 5e-4;

/// The grasp of each point before the release: free on the way to the cube,
/// at the cube while going down to it and closing, holding it from the close
/// (resting on the table while its bottom is within [`RESTING_GAP_M`] of it).
fn grasp_before_release(
    twin: &Twin,
    p: &TrajectoryPoint,
    held: &mut Option<HeldCube>,
    cube: u8,
) -> Result<Grasp, TwinError> {
    Ok(match (p.held_cube, p.phase) {
        (Some(_), _) => {
            let h = match held {
                Some(h) => *h,
                None => *held.insert(twin.attach_cube(&p.joints, cube)?),
            };
            let state = TwinState::new(p.joints, p.opening_m).with_grasp(Grasp::Holding(h));
            let bottom = twin
                .held_cube_pose(&state)?
                .map_or(f32::INFINITY, |pose| pose.t.z - twin.cell().cube_size_m[2] / 2.0);
            Grasp::Holding(HeldCube {
                resting: bottom <= RESTING_GAP_M,
                ..h
            })
        }
        (None, Phase::Grasp) => Grasp::AtCube(cube),
        (None, _) => Grasp::Free,
    })
}

/// Appends `state`. A change of grasp happens with the arm and the fingers
/// standing still: where the grasp changes, the fingers first move to the new
/// opening under the old grasp (closing on the cube), then the grasp changes
/// in place, then the arm moves. A cube lifted off the table stays "resting"
/// for the motion that lifts it and stops resting where that motion ends.
fn push(states: &mut Vec<TwinState>, state: TwinState) {
    if let Some(mut last) = states.last().copied()
        && last.grasp != state.grasp
    {
        let lifts_off =
            matches!((last.grasp, state.grasp), (Grasp::Holding(a), Grasp::Holding(b)) if a.resting && !b.resting);
        if lifts_off {
            states.push(state.with_grasp(last.grasp));
        } else {
            if last.opening_m != state.opening_m {
                last = last.with_opening(state.opening_m);
                states.push(last);
            }
            if last.joints != state.joints {
                states.push(last.with_grasp(state.grasp));
            }
        }
    }
    states.push(state);
}

/// Screens `task` (picking cube `cube`) in `twin`, whose scene is the one it
/// was planned in.
pub fn screen(twin: &Twin, task: &PlannedTask) -> Result<Screening, ScreenError> {
    let cube = task.plan.cube_id;
    let release = task.trajectory.iter().rposition(|p| p.held_cube == Some(cube));
    let (before, after) = match release {
        Some(r) => task.trajectory.split_at(r + 1),
        None => (&task.trajectory[..], &[][..]),
    };
    // part 1: up to the release, in the scene as planned
    let mut held = None;
    let mut states = Vec::with_capacity(before.len() + 4);
    let mut phases = Vec::with_capacity(before.len() + 4);
    for p in before {
        let g = grasp_before_release(twin, p, &mut held, cube)?;
        push(&mut states, TwinState::new(p.joints, p.opening_m).with_grasp(g));
        phases.resize(states.len(), p.phase);
    }
    let mut certified = match certify(twin, &states, &phases)? {
        Ok(c) => c,
        Err(hit) => return Ok(hit),
    };
    let Some(last) = states.last().copied() else {
        return Err(ScreenError::NoGrasp(cube));
    };
    let Some(pose) = twin.held_cube_pose(&last)? else {
        return Err(ScreenError::NoGrasp(cube));
    };
    let yaw = pose.r[(1, 0)].atan2(pose.r[(0, 0)]);
    let placed = Cube {
        id: cube,
        xy_m: [pose.t.x, pose.t.y],
        yaw_rad: yaw,
    };
    // part 2: from the release on, with the cube standing where it landed
    if !after.is_empty() {
        let mut scene: Scene = twin.scene().clone();
        if let Some(c) = scene.cubes.iter_mut().find(|c| c.id == cube) {
            *c = placed;
        }
        let placed_twin = twin.with_scene(&scene)?;
        let mut states = vec![TwinState::new(last.joints, last.opening_m).with_grasp(Grasp::AtCube(cube))];
        let mut phases = vec![Phase::Place];
        for p in after {
            states.push(TwinState::new(p.joints, p.opening_m).with_grasp(Grasp::AtCube(cube)));
            phases.push(p.phase);
        }
        match certify(&placed_twin, &states, &phases)? {
            Ok(c) => {
                certified.min_clearance_m = certified.min_clearance_m.min(c.min_clearance_m);
                certified.steps += c.steps;
                certified.exact_queries += c.exact_queries;
            }
            Err(hit) => return Ok(hit),
        }
    }
    Ok(Screening::Clear { certified, placed })
}

/// Certifies `states`; a collision comes back as `Err(Screening::Collision)`
/// with the phase of the motion's end point.
fn certify(twin: &Twin, states: &[TwinState], phases: &[Phase]) -> Result<Result<Certified, Screening>, ScreenError> {
    match twin.certify_path(states) {
        Ok(c) => Ok(Ok(c)),
        Err(CertifyError::Collision(collision)) => {
            let phase = phases
                .get(collision.segment + 1)
                .or(phases.last())
                .copied()
                .unwrap_or(Phase::Approach);
            Ok(Err(Screening::Collision { collision, phase }))
        }
        Err(CertifyError::Input(e)) => Err(e.into()),
    }
}
