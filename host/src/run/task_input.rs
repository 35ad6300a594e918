//! A certified planned task as the core takes it: the plan itself (the
//! planner already built the `shared::Plan` the controller runs), the scene
//! snapshot of its cube, and the certified joint trajectory the execution is
//! compared with. A plan whose digest is not its trajectory's is refused here,
//! before anything is sent.

use twinarm_shared::{CellSpec, JointVector, Plan, Scene, SceneSnapshot, trajectory_digest};

use super::error::RunError;
use crate::planner::{PlannedTask, TaskGeometry};

/// What the executor sends and checks for one task.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskInput {
    /// The plan.
    pub plan: Plan,
    /// The scene snapshot of the plan's cube.
    pub snapshot: SceneSnapshot,
    /// The certified trajectory's joints, in order.
    pub certified: Vec<JointVector>,
}

/// The snapshot of cube `cube` of `scene`: target, place, obstacles, grasp goal.
pub fn snapshot(cell: &CellSpec, scene: &Scene, cube: u8) -> Result<SceneSnapshot, RunError> {
    let c = scene.cube(cube).ok_or_else(|| RunError::NotExecutable {
        cube,
        problem: "the cube is not in the scene".into(),
    })?;
    Ok(SceneSnapshot::for_cube(
        cell,
        scene,
        c,
        TaskGeometry::for_cell(cell).grasp_z_m,
    ))
}

impl TaskInput {
    /// The input of `planned` (a task the twin certified) in `scene`.
    pub fn new(cell: &CellSpec, scene: &Scene, planned: &PlannedTask) -> Result<Self, RunError> {
        let cube = planned.plan.cube_id;
        let certified: Vec<JointVector> = planned.trajectory.iter().map(|p| p.joints).collect();
        if certified.is_empty() || planned.plan.segments.is_empty() {
            return Err(RunError::NotExecutable {
                cube,
                problem: "the plan is empty".into(),
            });
        }
        let digest = trajectory_digest(certified.iter().copied());
        if digest != planned.plan.trajectory_digest {
            return Err(RunError::NotExecutable {
                cube,
                problem: format!(
                    "the plan's digest {:#018x} is not its certified trajectory's {digest:#018x}",
                    planned.plan.trajectory_digest
                ),
            });
        }
        Ok(Self {
            plan: planned.plan.clone(),
            snapshot: snapshot(cell, scene, cube)?,
            certified,
        })
    }
}

#[cfg(test)]
mod tests {
    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    use super::*;
    use crate::planner::{HOME, IkMethod};
    use crate::scene_gen::{self, SceneMode};

    #[test]
    fn a_planned_task_becomes_its_plan_and_a_plan_with_another_digest_is_refused() {
        let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
        let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        let cube = scene.cubes[0].id;
        let planned = ik.plan(&scene, cube, &HOME).unwrap();
        let input = TaskInput::new(&PAPER_CELL, &scene, &planned).unwrap();
        assert_eq!(input.plan, planned.plan);
        assert_eq!(input.certified.len(), planned.trajectory.len());
        let c = scene.cube(cube).unwrap();
        assert_eq!(input.snapshot.target_m[..2], c.xy_m);
        let mut lied = planned.clone();
        lied.plan.trajectory_digest ^= 1;
        let e = TaskInput::new(&PAPER_CELL, &scene, &lied).unwrap_err();
        assert!(e.to_string().contains("not its certified trajectory"), "{e}");
        assert!(snapshot(&PAPER_CELL, &scene, 200).is_err());
    }
}
