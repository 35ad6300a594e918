//! The paper's experiment protocol (section 3.2): per group a scene of seven
//! cubes, seven tasks in sequence, each picking one cube and placing it at
//! the target; every placed cube is measured and then cleared from the place
//! area. A task whose path collides (or cannot be planned) is not executed:
//! the operator takes its cube away and the arm starts the next task from
//! where it stood.
//!
//! With perception or noise the planner works on the scene it was given, not
//! the truth: every path it certifies there is screened again in the true
//! scene (the true obstacles and cubes, the true cube held where the fingers
//! truly closed on it), and a path that hits the truth counts as a collision
//! ([`TaskRecord::truth_collided`]) and is not executed.

use core::ops::ControlFlow;
use std::time::Instant;

use serde::Serialize;
use twinarm_shared::{CellSpec, Cube, JointVector, Phase, RobotModel, Scene};

use super::noise::NoiseModel;
use super::perceived::{CameraPerception, true_placement};
pub use crate::planner::method::{FailureKind, MethodName};
use crate::planner::method::{MethodError, PlanMethod, RepairReport, TaskContext};
use crate::planner::screen::{ScreenError, Screening, screen};
use crate::planner::{HOME, IkMethod, PlannedTask};
use crate::scene_gen::{self, GenerateError, SceneMode};
use crate::twin::{Twin, TwinConfig, TwinError};

/// What to run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ExperimentConfig {
    /// The planning method.
    pub method: MethodName,
    /// Number of groups.
    pub groups: u64,
    /// Group `g` (1-based) uses scene seed `seed + g - 1`; with the default
    /// seed 1 these are the standard groups.
    pub seed: u64,
    /// Paper layout or random obstacles.
    pub scenes: SceneMode,
    /// Perception, grasp and repeatability errors (`--noise realistic`); none when `None`.
    pub noise: Option<NoiseModel>,
}

/// Where a task's cube pose came from, with the true cube.
#[derive(Clone, Copy, Debug)]
enum Sensed<'a> {
    /// The shipped cameras' rendered images.
    Cameras(&'a CameraPerception),
    /// The truth plus the noise model's errors.
    Noise(&'a NoiseModel),
}

/// One task's outcome.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskRecord {
    /// Group number, 1-based.
    pub group: u64,
    /// The cube's id.
    pub cube: u8,
    /// The path collided in the twin: in the scene it was planned in, or
    /// (certified there) in the true scene.
    pub collided: bool,
    /// With perception or noise: whether the path certified in the scene the
    /// planner saw hits the true scene (`None`: the planner saw the truth,
    /// or certified nothing).
    pub truth_collided: Option<bool>,
    /// The colliding pair (moving body, static body), when it collided.
    pub pair: Option<[String; 2]>,
    /// The task phase of the collision.
    pub collision_phase: Option<Phase>,
    /// Collision-free and placed within the success radius, without a retry.
    pub first_attempt_success: bool,
    /// Horizontal distance from the placed cube's centre to the target, mm.
    pub placing_error_mm: Option<f32>,
    /// Planning plus screening time, microseconds.
    pub plan_time_us: f64,
    /// Why the task was not planned, when it was not.
    pub failure: Option<String>,
    /// The kind of that failure.
    pub failure_kind: Option<FailureKind>,
    /// The tool had to tilt for some waypoint.
    pub tilted: bool,
    /// Joint-space path length, radians.
    pub path_length_rad: f32,
    /// The least certified clearance along the path, metres (collision-free tasks).
    pub min_clearance_m: Option<f32>,
    /// The adaptive method's repair (adaptive only).
    pub repair: Option<RepairReport>,
}

/// Why the experiment could not run.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The planner given is not the one the method names.
    #[error("method {0:?} is not available here: give the planner of that method")]
    MethodNotAvailable(MethodName),
    /// A scene could not be generated.
    #[error("group {group}: {source}")]
    Scene {
        /// The group.
        group: u64,
        /// Why.
        source: GenerateError,
    },
    /// The twin refused the model, cell or a scene.
    #[error("twin: {0}")]
    Twin(#[from] TwinError),
    /// The robot model was refused.
    #[error("robot model: {0}")]
    Model(#[from] twinarm_shared::ModelError),
    /// A planned trajectory could not be screened (a planner fault).
    #[error("group {group}, cube {cube}: {source}")]
    Screen {
        /// The group.
        group: u64,
        /// The cube.
        cube: u8,
        /// Why.
        source: ScreenError,
    },
}

/// Runs the experiment; `progress(done, total)` is called after each task.
pub fn run(
    model: &RobotModel,
    cell: &CellSpec,
    config: &ExperimentConfig,
    progress: impl FnMut(u64, u64),
) -> Result<Vec<TaskRecord>, ExperimentError> {
    if config.method != MethodName::Ik {
        return Err(ExperimentError::MethodNotAvailable(config.method));
    }
    run_with(model, cell, config, &IkMethod::new(model, cell)?, None, progress)
}

/// Runs the experiment with `planner` (which must be the one `config.method`
/// names), with the scenes and placements from the cameras when
/// `perception` is given ([`CameraPerception`]).
pub fn run_with(
    model: &RobotModel,
    cell: &CellSpec,
    config: &ExperimentConfig,
    planner: &dyn PlanMethod,
    perception: Option<&CameraPerception>,
    progress: impl FnMut(u64, u64),
) -> Result<Vec<TaskRecord>, ExperimentError> {
    run_observed(model, cell, config, planner, perception, progress, |_| {})
}

/// One task as it was run, for a recording: the scene it was planned in,
/// the plan and its screening (when there was a plan) and its record.
#[derive(Debug)]
pub struct TaskObservation<'a> {
    /// The scene as the planner saw it.
    pub scene: &'a Scene,
    /// Where the arm stood when the task was planned.
    pub start: JointVector,
    /// The plan, when one was made.
    pub planned: Option<&'a PlannedTask>,
    /// What screening found, when the plan was screened.
    pub screening: Option<&'a Screening>,
    /// The task's record.
    pub record: &'a TaskRecord,
}

/// [`run_with`], calling `observe` with every task once it is done.
pub fn run_observed(
    model: &RobotModel,
    cell: &CellSpec,
    config: &ExperimentConfig,
    planner: &dyn PlanMethod,
    perception: Option<&CameraPerception>,
    progress: impl FnMut(u64, u64),
    observe: impl FnMut(TaskObservation<'_>),
) -> Result<Vec<TaskRecord>, ExperimentError> {
    run_executing(
        model,
        cell,
        config,
        planner,
        perception,
        progress,
        &mut |_, _, _| ControlFlow::Continue(()),
        observe,
    )
}

/// What [`run_executing`] hands the executor for every certified task: the
/// group, the scene the task was planned in, and the planned task. The
/// executor returns [`ControlFlow::Break`] to end the experiment there (it
/// keeps its own reason); the records so far are returned.
pub type Executor<'a> = dyn FnMut(u64, &Scene, &PlannedTask) -> ControlFlow<()> + 'a;

/// As [`run_observed`], calling `execute` with every certified task before
/// the next task is planned (the next task starts where the certified one
/// ends), and `observe` once the task is done.
#[allow(clippy::too_many_arguments)]
pub fn run_executing(
    model: &RobotModel,
    cell: &CellSpec,
    config: &ExperimentConfig,
    planner: &dyn PlanMethod,
    perception: Option<&CameraPerception>,
    mut progress: impl FnMut(u64, u64),
    execute: &mut Executor<'_>,
    mut observe: impl FnMut(TaskObservation<'_>),
) -> Result<Vec<TaskRecord>, ExperimentError> {
    if planner.name() != config.method {
        return Err(ExperimentError::MethodNotAvailable(config.method));
    }
    let total = config.groups * u64::from(cell.cubes_per_group);
    let mut records = Vec::with_capacity(usize::try_from(total).unwrap_or(0));
    let mut done = 0;
    for group in 1..=config.groups {
        let seed = config.seed.wrapping_add(group - 1);
        let mut scene = scene_gen::generate(cell, seed, config.scenes)
            .map_err(|source| ExperimentError::Scene { group, source })?;
        let twin_config = TwinConfig::default();
        let mut joints = HOME;
        let ids: Vec<u8> = scene.cubes.iter().map(|c| c.id).collect();
        // what the planner works on: the truth, or what the front camera saw
        let sensed = match (perception, config.noise.as_ref()) {
            (Some(p), _) => Some(Sensed::Cameras(p)),
            (None, Some(n)) => Some(Sensed::Noise(n)),
            (None, None) => None,
        };
        let mut seen = match sensed {
            Some(Sensed::Cameras(p)) => p.scene(group, &scene),
            Some(Sensed::Noise(n)) => n.perceive(group, &scene),
            None => scene.clone(),
        };
        for cube in ids {
            let camera = sensed.and_then(|p| scene.cube(cube).map(|truth| (p, *truth)));
            let (record, flow) = if seen.cube(cube).is_some() {
                run_task(
                    model,
                    cell,
                    planner,
                    &seen,
                    sensed.map(|_| &scene),
                    twin_config,
                    group,
                    cube,
                    &mut joints,
                    camera,
                    execute,
                    &mut observe,
                )?
            } else {
                let r = not_perceived(group, cube);
                observe(TaskObservation {
                    scene: &seen,
                    start: joints,
                    planned: None,
                    screening: None,
                    record: &r,
                });
                (r, ControlFlow::Continue(()))
            };
            records.push(record);
            if flow.is_break() {
                return Ok(records);
            }
            // measured (or failed): the cube leaves the table
            scene.cubes.retain(|c| c.id != cube);
            seen.cubes.retain(|c| c.id != cube);
            done += 1;
            progress(done, total);
        }
    }
    Ok(records)
}

fn not_perceived(group: u64, cube: u8) -> TaskRecord {
    TaskRecord {
        group,
        cube,
        collided: false,
        truth_collided: None,
        pair: None,
        collision_phase: None,
        first_attempt_success: false,
        placing_error_mm: None,
        plan_time_us: 0.0,
        failure: Some("the front camera did not see the cube".into()),
        failure_kind: Some(FailureKind::NotSeen),
        tilted: false,
        path_length_rad: 0.0,
        min_clearance_m: None,
        repair: None,
    }
}

#[allow(clippy::too_many_arguments)]
fn run_task(
    model: &RobotModel,
    cell: &CellSpec,
    planner: &dyn PlanMethod,
    scene: &Scene,
    truth: Option<&Scene>,
    twin_config: TwinConfig,
    group: u64,
    cube: u8,
    joints: &mut JointVector,
    camera: Option<(Sensed<'_>, Cube)>,
    execute: &mut Executor<'_>,
    observe: &mut impl FnMut(TaskObservation<'_>),
) -> Result<(TaskRecord, ControlFlow<()>), ExperimentError> {
    let mut record = TaskRecord {
        group,
        cube,
        collided: false,
        truth_collided: None,
        pair: None,
        collision_phase: None,
        first_attempt_success: false,
        placing_error_mm: None,
        plan_time_us: 0.0,
        failure: None,
        failure_kind: None,
        tilted: false,
        path_length_rad: 0.0,
        min_clearance_m: None,
        repair: None,
    };
    let twin = Twin::new(model, cell, scene, twin_config)?;
    let t0 = Instant::now();
    let outcome = planner.plan_task(&TaskContext {
        scene,
        twin: &twin,
        cube,
        start: joints,
    });
    record.plan_time_us = t0.elapsed().as_secs_f64() * 1e6;
    let plan = match outcome {
        Ok(plan) => plan,
        Err(MethodError::Screen(source)) => return Err(ExperimentError::Screen { group, cube, source }),
        Err(MethodError::Failed { kind, message }) => {
            record.failure = Some(message);
            record.failure_kind = Some(kind);
            observe(TaskObservation {
                scene,
                start: *joints,
                planned: None,
                screening: None,
                record: &record,
            });
            return Ok((record, ControlFlow::Continue(())));
        }
    };
    record.repair = plan.repair;
    let planned = plan.planned;
    let screened = Some(plan.screening);
    let mut flow = ControlFlow::Continue(());
    record.tilted = planned.tilted;
    record.path_length_rad = planned.path_length_rad();
    // certified in the scene the planner saw: screened again in the truth
    let truth_hit = match (&screened, truth) {
        (Some(Screening::Clear { .. }), Some(truth)) => {
            let verdict = check_in_truth(model, cell, truth, twin_config, &planned)
                .map_err(|source| ExperimentError::Screen { group, cube, source })?;
            record.truth_collided = Some(verdict.is_some());
            verdict
        }
        _ => None,
    };
    match (&screened, truth_hit) {
        (Some(Screening::Clear { .. }), Some(Screening::Collision { collision, phase })) => {
            record.collided = true;
            record.pair = Some([collision.pair.0.to_string(), collision.pair.1.to_string()]);
            record.collision_phase = Some(phase);
        }
        (Some(Screening::Clear { certified, placed }), _) => {
            let [tx, ty] = cell.place_xy_m;
            // with cameras, the rear camera measures where the real cube landed
            let measured = match (camera, scene.cube(cube)) {
                (Some((Sensed::Cameras(p), truth)), Some(seen)) => {
                    p.measure_placed(group, &true_placement(placed, &truth, seen))
                }
                (Some((Sensed::Noise(n), truth)), Some(seen)) => {
                    Some(n.land(group, &true_placement(placed, &truth, seen)))
                }
                _ => Some(placed.xy_m),
            };
            if let Some(xy) = measured {
                let err_m = ((xy[0] - tx).powi(2) + (xy[1] - ty).powi(2)).sqrt();
                record.placing_error_mm = Some(err_m * 1e3);
                record.first_attempt_success = err_m <= cell.place_success_radius_m;
            } else {
                record.failure = Some("the rear camera did not see the placed cube".into());
                record.failure_kind = Some(FailureKind::NotSeen);
            }
            record.min_clearance_m = Some(certified.min_clearance_m);
            flow = execute(group, scene, &planned);
            if let Some(last) = planned.trajectory.last() {
                *joints = last.joints;
            }
        }
        (Some(Screening::Collision { collision, phase }), _) => {
            record.collided = true;
            record.pair = Some([collision.pair.0.to_string(), collision.pair.1.to_string()]);
            record.collision_phase = Some(*phase);
        }
        (None, _) => {}
    }
    observe(TaskObservation {
        scene,
        start: planned.plan.start,
        planned: Some(&planned),
        screening: screened.as_ref(),
        record: &record,
    });
    Ok((record, flow))
}

/// Screens `planned` (certified in the scene the planner saw) in the true
/// scene `truth`: the collision it finds there, if any.
fn check_in_truth(
    model: &RobotModel,
    cell: &CellSpec,
    truth: &Scene,
    twin_config: TwinConfig,
    planned: &PlannedTask,
) -> Result<Option<Screening>, ScreenError> {
    let twin = Twin::new(model, cell, truth, twin_config).map_err(ScreenError::Twin)?;
    Ok(match screen(&twin, planned)? {
        hit @ Screening::Collision { .. } => Some(hit),
        Screening::Clear { .. } => None,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use twinarm_shared::{JAKA_ZU3, Obstacle, PAPER_CELL};

    use super::*;
    use crate::experiment::Summary;
    use crate::plan_stack::on_plan_stack;

    /// Cube 0 planned in `seen` by the IK method, checked against `truth`.
    fn task(seen: &Scene, truth: &Scene) -> TaskRecord {
        let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        let mut joints = HOME;
        let (record, _) = run_task(
            &JAKA_ZU3,
            &PAPER_CELL,
            &ik,
            seen,
            Some(truth),
            TwinConfig::default(),
            1,
            0,
            &mut joints,
            None,
            &mut |_, _, _| ControlFlow::Continue(()),
            &mut |_| {},
        )
        .unwrap();
        record
    }

    #[test]
    fn a_path_certified_on_the_seen_scene_that_hits_the_truth_counts_as_a_collision() {
        on_plan_stack(|| {
            let mut seen = Scene::default();
            seen.cubes
                .push(Cube {
                    id: 0,
                    xy_m: [0.05, 0.42],
                    yaw_rad: 0.1,
                })
                .unwrap();
            // the truth has an obstacle on the place target, which the planner did not see
            let mut truth = seen.clone();
            truth.obstacles.push(Obstacle::at(PAPER_CELL.place_xy_m, 0.0)).unwrap();
            let clear = task(&seen, &seen);
            assert_eq!(clear.truth_collided, Some(false));
            assert!(!clear.collided && clear.first_attempt_success, "{clear:?}");
            let hit = task(&seen, &truth);
            assert_eq!(hit.truth_collided, Some(true));
            assert!(hit.collided && !hit.first_attempt_success, "{hit:?}");
            assert!(hit.placing_error_mm.is_none());
            let pair = hit.pair.clone().unwrap();
            assert!(pair[1].contains("obstacle"), "{pair:?}");
            let s = Summary::of(MethodName::Ik, &[clear, hit]);
            assert_eq!(s.truth_collisions, Some(1));
            assert_eq!(s.collision_avoidance_pct, 50.0);
            assert_eq!(s.first_attempt_success_pct, 50.0);
        })
        .unwrap();
    }
}
