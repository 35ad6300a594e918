//! The tasks episodes are drawn from: scenes, their twins, and for every
//! reachable cube the IK method's path (the paper's baseline), whose points
//! the adaptive start hands over from.

use twinarm_shared::{CellSpec, Cube, JointVector, Phase, RobotModel, Scene, SceneSnapshot};

use crate::planner::{HOME, IkMethod, PlannedTask, TaskGeometry, TaskWaypoints, first_clear_grasp};
use crate::scene_gen::{self, SceneMode};
use crate::twin::{Twin, TwinConfig};

use super::config::ScenesConfig;
use super::env::EnvError;
use super::route::Route;

/// One pick-and-place task: a cube of a scene and its IK path from [`HOME`].
#[derive(Clone, Debug)]
pub struct Task {
    /// Index of the scene (and its twin) in the pool.
    pub scene: usize,
    /// The cube to pick.
    pub cube: Cube,
    /// The task's Cartesian waypoints.
    pub waypoints: TaskWaypoints,
    /// The IK path's pre-grasp joints (end of its approach move from HOME).
    pub q_pre: JointVector,
    /// The IK path down from the pre-grasp, the grasp last.
    pub descent: Vec<JointVector>,
    /// The IK path from the grasp up, across and down to the pre-place.
    pub transfer: Vec<JointVector>,
    /// The IK path from the pre-place down to the release, holding the cube.
    pub place_descent: Vec<JointVector>,
    /// The teacher's route to the grasp: the plan's start (HOME in a generated pool), the pre-grasp, the descent
    /// (the IK plan's joints; clear from the pre-grasp on).
    pub grasp_route: Route,
    /// The teacher's route to the release: the grasp, the transfer, the
    /// place descent (clear all the way, holding the cube).
    pub place_route: Route,
    /// The snapshot the policy sees, with the goal left at the grasp.
    pub snapshot: SceneSnapshot,
    /// Where the pure-RL method's chain starts this task after placing
    /// another cube of the scene: for every other task of the scene, its
    /// pool index (the arm stands at its release joints) and the teacher's
    /// route from there (straight up the other task's place descent to its
    /// pre-place, one joint-space move to this task's pre-grasp, its descent).
    pub after_release: Vec<ReleaseStart>,
}

/// A start of a task where another task of its scene released its cube.
#[derive(Clone, Debug)]
pub struct ReleaseStart {
    /// Pool index of the task whose release joints the arm stands at.
    pub released: usize,
    /// The teacher's route from there to this task's grasp.
    pub route: Route,
}

impl Task {
    /// The grasp joints (last of the descent).
    pub fn q_grasp(&self) -> JointVector {
        self.descent.last().copied().unwrap_or(self.q_pre)
    }

    /// The release joints (last of the place descent; the pre-place when it is empty).
    pub fn q_release(&self) -> JointVector {
        self.place_descent
            .last()
            .or(self.transfer.last())
            .copied()
            .unwrap_or_else(|| self.q_grasp())
    }
}

/// Scenes, their twins and their tasks; immutable and shared by every
/// environment (`Arc<TaskPool>`).
#[derive(Debug)]
pub struct TaskPool {
    twins: Vec<Twin>,
    tasks: Vec<Task>,
    blocked: usize,
    cell: CellSpec,
    geometry: TaskGeometry,
}

impl TaskPool {
    /// `config.count` paper-mode scenes from seed `config.first_seed` on,
    /// then `config.cluttered` cluttered scenes from the same seed on.
    pub fn generate(model: &RobotModel, cell: &CellSpec, config: &ScenesConfig) -> Result<Self, EnvError> {
        let paper = (0..u64::from(config.count)).map(|k| (k, SceneMode::Paper));
        let cluttered = (0..u64::from(config.cluttered)).map(|k| (k, SceneMode::Cluttered));
        let scenes = paper
            .chain(cluttered)
            .map(|(k, mode)| scene_gen::generate(cell, config.first_seed.wrapping_add(k), mode))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| EnvError::Scenes(e.to_string()))?;
        Self::from_scenes(model, cell, &scenes)
    }

    /// The tasks of `scenes`: every cube the IK method can plan from HOME
    /// with a clear grasp (see [`crate::planner::grasp`]), at the first
    /// clear grasp of [`GRASP_TURNS`].
    pub fn from_scenes(model: &RobotModel, cell: &CellSpec, scenes: &[Scene]) -> Result<Self, EnvError> {
        let ik = IkMethod::new(model, cell).map_err(|e| EnvError::Scenes(e.to_string()))?;
        let geometry = *ik.geometry();
        let mut twins = Vec::with_capacity(scenes.len());
        let mut tasks = Vec::new();
        let mut blocked = 0;
        for (k, scene) in scenes.iter().enumerate() {
            let first_of_scene = tasks.len();
            twins.push(
                Twin::new(model, cell, scene, TwinConfig::default()).map_err(|e| EnvError::Scenes(e.to_string()))?,
            );
            let twin = &twins[k];
            for cube in &scene.cubes {
                // the first grasp whose IK plan is clear from the pre-grasp on;
                // a cube with none cannot be picked from above at all
                let clear = first_clear_grasp(&ik, twin, scene, cube.id, &HOME)
                    .map_err(|e| EnvError::Scenes(format!("screening cube {}: {e}", cube.id)))?;
                let planned = match clear {
                    Some(p) => p,
                    None => {
                        blocked += 1;
                        continue;
                    }
                };
                if let Some(task) = task_of_plan(k, scene, cube, &planned, cell, &geometry) {
                    tasks.push(task);
                }
            }
            link_release_starts(&mut tasks[first_of_scene..], first_of_scene);
        }
        if tasks.is_empty() {
            return Err(EnvError::Scenes("no cube of the scenes can be planned by IK".into()));
        }
        Ok(Self {
            twins,
            tasks,
            blocked,
            cell: *cell,
            geometry,
        })
    }

    /// One task: picking cube `cube` of `scene` along the IK plan
    /// `planned` (the adaptive method's repair rollouts start on it).
    pub fn for_plan(
        model: &RobotModel,
        cell: &CellSpec,
        scene: &Scene,
        cube: u8,
        planned: &PlannedTask,
    ) -> Result<Self, EnvError> {
        let geometry = TaskGeometry::for_cell(cell);
        let twin = Twin::new(model, cell, scene, TwinConfig::default()).map_err(|e| EnvError::Scenes(e.to_string()))?;
        let c = scene
            .cube(cube)
            .ok_or_else(|| EnvError::Scenes(format!("cube {cube} is not in the scene")))?;
        let task = task_of_plan(0, scene, c, planned, cell, &geometry).ok_or_else(|| {
            EnvError::Scenes(format!("the plan for cube {cube} has no approach, descent or transfer"))
        })?;
        Ok(Self {
            twins: vec![twin],
            tasks: vec![task],
            blocked: 0,
            cell: *cell,
            geometry,
        })
    }

    /// The tasks.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// Cubes of the scenes left out because no grasp of theirs is clear
    /// (every quarter turn's descent or grasp hits an obstacle).
    pub fn blocked(&self) -> usize {
        self.blocked
    }

    /// The twin of task `task`'s scene.
    pub fn twin(&self, task: &Task) -> &Twin {
        &self.twins[task.scene]
    }

    /// The cell.
    pub fn cell(&self) -> &CellSpec {
        &self.cell
    }

    /// The task geometry (openings, heights).
    pub fn geometry(&self) -> &TaskGeometry {
        &self.geometry
    }
}

/// Fills every task's [`Task::after_release`] from the other tasks of its
/// scene (`scene_tasks`, the first at pool index `first`).
fn link_release_starts(scene_tasks: &mut [Task], first: usize) {
    // the way up from each release: its place descent backwards to the pre-place
    let lifts: Vec<Vec<JointVector>> = scene_tasks
        .iter()
        .map(|u| {
            let mut up: Vec<JointVector> = u.place_descent.iter().rev().copied().collect();
            up.extend(u.transfer.last().copied());
            up
        })
        .collect();
    for (i, t) in scene_tasks.iter_mut().enumerate() {
        t.after_release = lifts
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(j, up)| {
                let mut via = up.clone();
                via.push(t.q_pre);
                via.extend_from_slice(&t.descent);
                ReleaseStart {
                    released: first + j,
                    route: Route::through(&via),
                }
            })
            .collect();
    }
}

/// The task of picking `cube` of `scene` (scene index `k`) along the IK
/// plan `planned`; `None` when the plan has no approach, descent or transfer.
fn task_of_plan(
    k: usize,
    scene: &Scene,
    cube: &Cube,
    planned: &PlannedTask,
    cell: &CellSpec,
    geometry: &TaskGeometry,
) -> Option<Task> {
    let t = &planned.trajectory;
    let q_pre = t.iter().rev().find(|p| p.phase == Phase::Approach).map(|p| p.joints)?;
    let descent: Vec<JointVector> = t
        .iter()
        .filter(|p| p.phase == Phase::Grasp && p.held_cube.is_none())
        .map(|p| p.joints)
        .collect();
    let transfer: Vec<JointVector> = t
        .iter()
        .filter(|p| p.phase == Phase::Transfer)
        .map(|p| p.joints)
        .collect();
    let place_descent: Vec<JointVector> = t
        .iter()
        .filter(|p| p.phase == Phase::Place && p.held_cube.is_some())
        .map(|p| p.joints)
        .collect();
    if descent.is_empty() || transfer.is_empty() {
        return None;
    }
    let q_grasp = descent.last().copied().unwrap_or(q_pre);
    let mut via = vec![planned.plan.start, q_pre];
    via.extend_from_slice(&descent);
    let grasp_route = Route::through(&via);
    let mut via = vec![q_grasp];
    via.extend_from_slice(&transfer);
    via.extend_from_slice(&place_descent);
    let place_route = Route::through(&via);
    let waypoints = TaskWaypoints::new(cell, geometry, cube);
    let snapshot = SceneSnapshot {
        goal_joints_rad: q_grasp.rad,
        ..SceneSnapshot::for_cube(cell, scene, cube, geometry.grasp_z_m)
    };
    Some(Task {
        scene: k,
        cube: *cube,
        waypoints,
        q_pre,
        descent,
        transfer,
        place_descent,
        grasp_route,
        place_route,
        snapshot,
        after_release: Vec::new(),
    })
}
