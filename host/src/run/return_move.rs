//! The certified move between tasks that do not join up: each group of the
//! experiment starts at the home pose, but the arm stands where the last
//! group's last task left it. The move is one straight joint-space line
//! (gripper open, nothing held), its path generated as the controller will
//! generate it, certified in the twin of the scene the next task runs in,
//! and sent like any plan; an uncertifiable move is refused, not sent.

use twinarm_rt_core::controller::{PathItem, certify};
use twinarm_rt_core::{Controller, ControllerConfig};
use twinarm_shared::{CellSpec, JointVector, Method, Phase, Plan, PlanSegment, RobotModel, SceneSnapshot, Segment};

use super::error::RunError;
use super::task_input::TaskInput;
use crate::twin::{CertifyError, Grasp, Twin, TwinState};

/// The move from `from` to `to` as a certified task for cube `cube_id`'s snapshot.
pub fn return_move(
    model: &RobotModel,
    cell: &CellSpec,
    twin: &Twin,
    snapshot: SceneSnapshot,
    cube_id: u8,
    from: JointVector,
    to: JointVector,
) -> Result<TaskInput, RunError> {
    let refuse = |problem: String| RunError::NotExecutable { cube: cube_id, problem };
    let mut waypoints = heapless::Vec::new();
    waypoints
        .push(to)
        .map_err(|_| refuse("no room for the waypoint".into()))?;
    let mut plan = Plan {
        cube_id,
        start: from,
        segments: heapless::Vec::new(),
        trajectory_digest: 0,
    };
    plan.segments
        .push(PlanSegment {
            segment: Segment::Joint { waypoints },
            made_by: Method::Ik,
            phase: Phase::Retreat,
        })
        .map_err(|_| refuse("no room for the segment".into()))?;
    let c = Controller::new(model, ControllerConfig::default(), [None; 3], from)
        .map_err(|e| refuse(format!("the move back: {e}")))?;
    let mut points = Vec::new();
    let summary = certify(&plan, &snapshot, c.solver(), &[None; 3], false, |item| {
        if let PathItem::Point(q) = item {
            points.push(*q);
        }
        true
    })
    .map_err(|e| refuse(format!("the move back: {e}")))?
    .ok_or_else(|| refuse("the move back was not generated".into()))?;
    let open = cell.gripper.max_opening_m;
    let states: Vec<TwinState> = points
        .iter()
        .map(|q| TwinState::new(*q, open).with_grasp(Grasp::Free))
        .collect();
    match twin.certify_path(&states) {
        Ok(_) => {}
        Err(CertifyError::Collision(c)) => {
            return Err(refuse(format!(
                "the move to the next task's start collides ({} / {})",
                c.pair.0, c.pair.1
            )));
        }
        Err(CertifyError::Input(e)) => return Err(refuse(format!("the move to the next task's start: {e}"))),
    }
    plan.trajectory_digest = summary.digest;
    Ok(TaskInput {
        plan,
        snapshot,
        certified: points,
    })
}

#[cfg(test)]
mod tests {
    use twinarm_shared::{JAKA_ZU3, PAPER_CELL, trajectory_digest};

    use super::*;
    use crate::planner::HOME;
    use crate::scene_gen::{self, SceneMode};
    use crate::twin::TwinConfig;

    #[test]
    fn a_move_home_from_above_the_place_area_is_certified_with_its_digest() {
        let scene = scene_gen::generate(&PAPER_CELL, 2, SceneMode::Paper).unwrap();
        let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
        let snapshot = crate::run::task_input::snapshot(&PAPER_CELL, &scene, scene.cubes[0].id).unwrap();
        let mut from = HOME;
        from.rad[0] = -1.5; // turned to face the place area behind the robot
        let t = return_move(&JAKA_ZU3, &PAPER_CELL, &twin, snapshot, 1, from, HOME).unwrap();
        assert_eq!(t.certified.first(), Some(&from));
        assert_eq!(t.certified.last(), Some(&HOME));
        assert_eq!(t.plan.trajectory_digest, trajectory_digest(t.certified.iter().copied()));
        // the upper arm pointing down into the table: refused
        let mut down = HOME;
        down.rad[1] = -1.4;
        down.rad[2] = 0.0;
        assert!(return_move(&JAKA_ZU3, &PAPER_CELL, &twin, snapshot, 1, HOME, down).is_err());
    }
}
