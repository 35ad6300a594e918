//! A cube planned with a method in the scene in use: the plan recorded,
//! and kept as the last plan to execute when certified.

use std::time::Instant;

use serde_json::{Value, json};
use twinarm_shared::{JointVector, Plan};

use super::{App, Inner, lock};
use crate::experiment::MethodName;
use crate::planner::{PlanMethod, Screening, TaskContext};
use crate::record::{RecordedScreening, TaskMetrics};
use crate::run::TaskInput;
use crate::twin::{Twin, TwinConfig};

/// The last plan, ready to execute when certified.
#[derive(Debug, Clone)]
pub(super) struct LastPlan {
    pub(super) plan: Plan,
    pub(super) last_point: JointVector,
    pub(super) certified: bool,
    pub(super) cube: u8,
    pub(super) task: usize,
    /// What the executor runs (certified plans only), or why it cannot.
    pub(super) input: Result<Box<TaskInput>, String>,
}

impl App {
    pub(super) fn plan(&self, cube: u8, method: MethodName) -> Result<Value, String> {
        if self.executing() {
            return Err("a motion is running: plan once it has ended".into());
        }
        let scene = lock(&self.inner).scene.clone();
        if scene.cube(cube).is_none() {
            let ids: Vec<u8> = scene.cubes.iter().map(|c| c.id).collect();
            return Err(format!("unknown cube {cube}: the scene has cubes {ids:?}"));
        }
        let planner: &dyn PlanMethod = match method {
            MethodName::Ik => &self.ik,
            MethodName::IkGrasps => &self.ik_grasps,
            MethodName::Adaptive => self
                .adaptive
                .as_ref()
                .map_err(|e| format!("adaptive is not available: {e}"))?,
            MethodName::Rl => self.rl.as_ref().map_err(|e| format!("rl is not available: {e}"))?,
        };
        let start = self.link.measured().map_err(|e| format!("robot link: {e}"))?;
        let twin = Twin::new(&self.model, &self.cell, &scene, TwinConfig::default()).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let outcome = planner
            .plan_task(&TaskContext {
                scene: &scene,
                twin: &twin,
                cube,
                start: &start,
            })
            .map(|p| (p.planned, p.screening, p.repair))
            .map_err(|e| match method {
                MethodName::Rl => format!("rl: {e}"),
                _ => e.to_string(),
            });
        let plan_time_us = t0.elapsed().as_secs_f64() * 1e6;
        let mut inner = lock(&self.inner);
        let scene_index = inner.recorder.add_scene(None, &scene);
        let (task, last) = match outcome {
            Ok((planned, screening, repair)) => {
                let certified = matches!(screening, Screening::Clear { .. });
                let recorded = inner.recorder.screening(&screening);
                let metrics = TaskMetrics {
                    plan_time_us,
                    path_length_rad: planned.path_length_rad(),
                    tilted: planned.tilted,
                    first_attempt_success: matches!(&recorded, RecordedScreening::Certified { placing_error_mm, .. }
                        if *placing_error_mm <= self.cell.place_success_radius_m * 1e3),
                    placing_error_mm: match &recorded {
                        RecordedScreening::Certified { placing_error_mm, .. } => Some(*placing_error_mm),
                        _ => None,
                    },
                    repair_tries: repair.as_ref().map(|r| r.tries),
                    ..TaskMetrics::default()
                };
                let task = inner
                    .recorder
                    .add_task(scene_index, None, method, cube, Some(&planned), recorded, metrics);
                if repair.as_ref().is_some_and(|r| r.needed) {
                    inner.recorder.add_ik_collision(task, &self.ik, &scene, cube, &start);
                }
                let last_point = planned.trajectory.last().map_or(start, |p| p.joints);
                let input = if certified {
                    TaskInput::new(&self.cell, &scene, &planned)
                        .map(Box::new)
                        .map_err(|e| e.to_string())
                } else {
                    Err("the plan is not certified collision-free: it is never executed".into())
                };
                (
                    task,
                    Some(LastPlan {
                        plan: planned.plan,
                        last_point,
                        certified,
                        cube,
                        task,
                        input,
                    }),
                )
            }
            Err(reason) => {
                let metrics = TaskMetrics {
                    plan_time_us,
                    ..TaskMetrics::default()
                };
                let task = inner.recorder.add_task(
                    scene_index,
                    None,
                    method,
                    cube,
                    None,
                    RecordedScreening::NotPlanned { reason },
                    metrics,
                );
                if matches!(method, MethodName::Adaptive | MethodName::IkGrasps) {
                    inner.recorder.add_ik_collision(task, &self.ik, &scene, cube, &start);
                }
                (task, None)
            }
        };
        let certified = last.as_ref().is_some_and(|l| l.certified);
        inner.last_plan = last;
        let recorded = inner.recorder.recording().tasks.get(task).cloned();
        self.save(&mut inner, None);
        Ok(json!({"task": recorded, "certified": certified, "executable": certified}))
    }

    /// Appends what is new in the recording (and the execution of task
    /// `executed`) to `--record`'s file: the size of that, not of the recording.
    pub(super) fn save(&self, inner: &mut Inner, executed: Option<usize>) {
        let Inner { recorder, journal, .. } = inner;
        let Some(journal) = journal.as_mut() else { return };
        let written = match executed {
            Some(task) => journal.append_execution(recorder.recording(), task),
            None => journal.append_new(recorder.recording()),
        };
        if let Err(e) = written {
            self.push(&json!({"type": "fault", "fault": e.to_string()}));
        }
    }
}
