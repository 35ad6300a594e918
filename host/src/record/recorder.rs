//! Building a recording as a run goes: scenes, planned tasks with their
//! screening, executed steps, gripper events and faults.

use std::path::Path;

use twinarm_rt_core::Chain;
use twinarm_shared::{CellSpec, JointVector, Method, ModelError, Plan, RobotModel, Scene, Segment};

use super::recording::{
    ExecutedSample, FORMAT, GripperEvent, RECORDING_VERSION, RecordError, RecordedCollision, RecordedFault,
    RecordedPoint, RecordedScene, RecordedScreening, RecordedTask, Recording, TaskMetrics,
};
use crate::experiment::{MethodName, Summary, TaskObservation};
use crate::planner::{IkMethod, PlannedTask};
use crate::planner::{Screening, screen};
use crate::twin::{MotionCollision, Twin, TwinConfig};

/// Builds a [`Recording`]. `twinarm plan`, `twinarm experiment` and the UI
/// write through it, and so does `twinarm run`.
///
/// ```
/// use twinarm_host::record::Recorder;
/// use twinarm_shared::{JAKA_ZU3, PAPER_CELL, Scene};
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let mut rec = Recorder::new("plan", &JAKA_ZU3, &PAPER_CELL)?;
/// let scene = rec.add_scene(None, &Scene::default());
/// assert_eq!(scene, 0);
/// assert_eq!(rec.recording().scenes.len(), 1);
/// # Ok(())
/// # }
/// ```
#[derive(Debug)]
pub struct Recorder {
    chain: Chain,
    recording: Recording,
}

impl Recorder {
    /// An empty recording written by `source` for `model` in `cell`.
    pub fn new(source: &str, model: &RobotModel, cell: &CellSpec) -> Result<Self, ModelError> {
        Ok(Self {
            chain: Chain::new(model)?,
            recording: Recording {
                format: FORMAT.into(),
                version: RECORDING_VERSION,
                source: source.into(),
                robot: *model,
                cell: *cell,
                scenes: Vec::new(),
                tasks: Vec::new(),
                summary: None,
                faults: Vec::new(),
            },
        })
    }

    /// Adds a scene; returns its index.
    pub fn add_scene(&mut self, group: Option<u64>, scene: &Scene) -> usize {
        self.recording.scenes.push(RecordedScene {
            group,
            scene: scene.clone(),
        });
        self.recording.scenes.len() - 1
    }

    /// The TCP position at `q`, metres.
    pub fn tcp_m(&self, q: &JointVector) -> [f32; 3] {
        let t = self.chain.tcp(q).t;
        [t.x, t.y, t.z]
    }

    /// `planned`'s trajectory with the segment and method of every point.
    pub fn points(&self, planned: &PlannedTask) -> Vec<RecordedPoint> {
        let owners = point_segments(&planned.plan, planned.trajectory.len());
        planned
            .trajectory
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (segment, made_by) = owners.get(i).copied().unwrap_or((0, Method::Ik));
                RecordedPoint {
                    joints: p.joints.rad,
                    opening_m: p.opening_m,
                    held_cube: p.held_cube,
                    phase: p.phase,
                    segment,
                    made_by,
                    tcp_m: self.tcp_m(&p.joints),
                }
            })
            .collect()
    }

    /// A collision as recorded.
    pub fn collision(&self, c: &MotionCollision, phase: twinarm_shared::Phase) -> RecordedCollision {
        RecordedCollision {
            pair: [c.pair.0.to_string(), c.pair.1.to_string()],
            phase,
            segment: c.segment,
            s: c.s,
            clearance_m: c.clearance_m,
            joints: c.joints.rad,
            tcp_m: self.tcp_m(&c.joints),
        }
    }

    /// The screening as recorded, the placing error measured against `cell`'s target.
    pub fn screening(&self, s: &Screening) -> RecordedScreening {
        match s {
            Screening::Clear { certified, placed } => {
                let [tx, ty] = self.recording.cell.place_xy_m;
                let e = ((placed.xy_m[0] - tx).powi(2) + (placed.xy_m[1] - ty).powi(2)).sqrt();
                RecordedScreening::Certified {
                    min_clearance_m: certified.min_clearance_m,
                    placed: *placed,
                    placing_error_mm: e * 1e3,
                }
            }
            Screening::Collision { collision, phase } => {
                RecordedScreening::Collision(self.collision(collision, *phase))
            }
        }
    }

    /// Adds a task planned in scene `scene` (an index from [`Self::add_scene`]);
    /// returns its index.
    #[allow(clippy::too_many_arguments)]
    pub fn add_task(
        &mut self,
        scene: usize,
        group: Option<u64>,
        method: MethodName,
        cube: u8,
        planned: Option<&PlannedTask>,
        screening: RecordedScreening,
        metrics: TaskMetrics,
    ) -> usize {
        let trajectory = planned.map(|p| self.points(p)).unwrap_or_default();
        self.recording.tasks.push(RecordedTask {
            scene,
            group,
            cube,
            method,
            plan: planned.map(|p| p.plan.clone()),
            trajectory,
            screening,
            ik_collision: None,
            ik_trajectory: Vec::new(),
            executed: Vec::new(),
            gripper_events: Vec::new(),
            faults: Vec::new(),
            metrics,
        });
        self.recording.tasks.len() - 1
    }

    /// The task at `index`, to add an IK collision, executed steps, events or faults.
    pub fn task_mut(&mut self, index: usize) -> Option<&mut RecordedTask> {
        self.recording.tasks.get_mut(index)
    }

    /// Adds an experiment's task as observed, with the IK path and its
    /// collision where the adaptive method repaired (or tried to repair) it
    /// (`ik` re-plans it; a few hundred microseconds).
    pub fn add_observed(&mut self, method: MethodName, obs: &TaskObservation<'_>, ik: Option<&IkMethod>) -> usize {
        let r = obs.record;
        let scene = self.add_scene(Some(r.group), obs.scene);
        let screening = match (obs.screening, &r.failure) {
            (Some(s), _) => self.screening(s),
            (None, Some(f)) => RecordedScreening::NotPlanned { reason: f.clone() },
            (None, None) => RecordedScreening::NotPlanned {
                reason: "not screened".into(),
            },
        };
        let metrics = TaskMetrics {
            plan_time_us: r.plan_time_us,
            path_length_rad: r.path_length_rad,
            tilted: r.tilted,
            first_attempt_success: r.first_attempt_success,
            placing_error_mm: r.placing_error_mm,
            repair_tries: r.repair.as_ref().map(|x| x.tries),
            max_following_error_rad: None,
            end_error_rad: None,
        };
        let index = self.add_task(scene, Some(r.group), method, r.cube, obs.planned, screening, metrics);
        let tried = r.repair.as_ref().is_some_and(|x| x.needed)
            || (matches!(method, MethodName::Adaptive | MethodName::IkGrasps) && obs.planned.is_none());
        if let Some(ik) = ik.filter(|_| tried) {
            self.add_ik_collision(index, ik, obs.scene, r.cube, &obs.start);
        }
        index
    }

    /// Plans `cube` with `ik` from `start` and, when that path collides in
    /// `scene`'s twin, records it and its collision on task `task`.
    pub fn add_ik_collision(
        &mut self,
        task: usize,
        ik: &IkMethod,
        scene: &Scene,
        cube: u8,
        start: &JointVector,
    ) -> Option<RecordedCollision> {
        let p = ik.plan(scene, cube, start).ok()?;
        let twin = Twin::new(
            &self.recording.robot,
            &self.recording.cell,
            scene,
            TwinConfig::default(),
        )
        .ok()?;
        let Ok(Screening::Collision { collision, phase }) = screen(&twin, &p) else {
            return None;
        };
        let c = self.collision(&collision, phase);
        let points = self.points(&p);
        let t = self.recording.tasks.get_mut(task)?;
        t.ik_collision = Some(c.clone());
        t.ik_trajectory = points;
        Some(c)
    }

    /// Adds one executed step to task `task` (ignored for an unknown task).
    pub fn executed(&mut self, task: usize, sample: ExecutedSample) {
        if let Some(t) = self.recording.tasks.get_mut(task) {
            t.executed.push(sample);
        }
    }

    /// Adds a gripper event to task `task`.
    pub fn gripper(&mut self, task: usize, event: GripperEvent) {
        if let Some(t) = self.recording.tasks.get_mut(task) {
            t.gripper_events.push(event);
        }
    }

    /// Adds a fault to task `task`, or to the run when `task` is none.
    pub fn fault(&mut self, task: Option<usize>, fault: RecordedFault) {
        match task.and_then(|i| self.recording.tasks.get_mut(i)) {
            Some(t) => t.faults.push(fault),
            None => self.recording.faults.push(fault),
        }
    }

    /// Sets the experiment's summary.
    pub fn set_summary(&mut self, summary: &Summary) {
        self.recording.summary = serde_json::to_value(summary).ok();
    }

    /// Sets the summaries of an experiment that ran several methods (a JSON array).
    pub fn set_summaries(&mut self, summaries: &[Summary]) {
        self.recording.summary = serde_json::to_value(summaries).ok();
    }

    /// The recording so far.
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    /// The recording.
    pub fn finish(self) -> Recording {
        self.recording
    }

    /// Writes the recording so far to `path`.
    pub fn save(&self, path: &Path) -> Result<(), RecordError> {
        self.recording.save(path)
    }
}

/// For each of a trajectory's `n` points, the plan segment that made it and
/// its method: point 0 is the start (segment 0), then one point per joint
/// waypoint and one per gripper command, in segment order. Points beyond
/// that count (a plan this rule does not describe) keep the last segment.
pub fn point_segments(plan: &Plan, n: usize) -> Vec<(u16, Method)> {
    let mut out = Vec::with_capacity(n);
    let first = plan.segments.first().map_or(Method::Ik, |s| s.made_by);
    out.push((0, first));
    for (i, s) in plan.segments.iter().enumerate() {
        let k = match &s.segment {
            Segment::Joint { waypoints } => waypoints.len(),
            _ => 1,
        };
        for _ in 0..k {
            out.push((u16::try_from(i).unwrap_or(u16::MAX), s.made_by));
        }
    }
    let last = out.last().copied().unwrap_or((0, Method::Ik));
    out.resize(n.max(1), last);
    out.truncate(n);
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use std::path::PathBuf;

    use super::*;
    use crate::plan_stack::on_plan_stack;
    use crate::planner::HOME;
    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    fn planned() -> (Scene, PlannedTask, Screening) {
        let scene = crate::scene_gen::generate(&PAPER_CELL, 1, crate::scene_gen::SceneMode::Paper).unwrap();
        let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
        let cube = scene.cubes[0].id;
        let p = ik.plan(&scene, cube, &HOME).unwrap();
        let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
        let s = screen(&twin, &p).unwrap();
        (scene, p, s)
    }

    #[test]
    fn ik_trajectory_points_map_one_to_one_onto_plan_segments() {
        let (_, p, _) = planned();
        let mut expected = 1;
        for s in &p.plan.segments {
            expected += match &s.segment {
                Segment::Joint { waypoints } => waypoints.len(),
                _ => 1,
            };
        }
        assert_eq!(expected, p.trajectory.len());
        let owners = point_segments(&p.plan, p.trajectory.len());
        // every point's phase is its segment's phase
        for (i, (seg, _)) in owners.iter().enumerate().skip(1) {
            assert_eq!(p.trajectory[i].phase, p.plan.segments[*seg as usize].phase, "point {i}");
        }
    }

    #[test]
    fn a_recording_survives_a_round_trip_through_its_file() {
        on_plan_stack(round_trip).unwrap();
    }

    fn round_trip() {
        let (scene, p, s) = planned();
        let mut rec = Recorder::new("plan", &JAKA_ZU3, &PAPER_CELL).unwrap();
        let si = rec.add_scene(Some(1), &scene);
        let screening = rec.screening(&s);
        let t = rec.add_task(
            si,
            Some(1),
            MethodName::Ik,
            p.plan.cube_id,
            Some(&p),
            screening,
            TaskMetrics::default(),
        );
        rec.executed(
            t,
            ExecutedSample {
                t_s: 0.008,
                setpoint: HOME.rad,
                measured: HOME.rad,
            },
        );
        let dir = std::env::temp_dir().join(format!("twinarm-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.json");
        rec.save(&path).unwrap();
        let back = Recording::load(&path).unwrap();
        assert_eq!(&back, rec.recording());
        let tcp = back.tasks[0].trajectory[0].tcp_m;
        let want = Chain::new(&JAKA_ZU3).unwrap().tcp(&HOME).t;
        assert!((tcp[0] - want.x).abs() < 1e-6 && (tcp[2] - want.z).abs() < 1e-6);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn err(text: &str) -> String {
        Recording::from_json(text.as_bytes(), &PathBuf::from("x.json"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_truncated_and_wrong_version_files_are_refused_with_the_reason() {
        let rec = Recorder::new("plan", &JAKA_ZU3, &PAPER_CELL).unwrap();
        let good = serde_json::to_string(rec.recording()).unwrap();
        assert!(
            err(&good[..good.len() / 2]).contains("truncated"),
            "{}",
            err(&good[..good.len() / 2])
        );
        assert!(err("{\"format\": \"png\"}").contains("not a twinarm recording"));
        assert!(err("[1, 2]").contains("not a twinarm recording"));
        let v2 = good.replace("\"version\":1", "\"version\":2");
        assert!(
            err(&v2).contains("version 2, this twinarm reads version 1"),
            "{}",
            err(&v2)
        );
        let extra = good.replacen('{', "{\"bogus\":1,", 1);
        assert!(err(&extra).contains("bogus"), "{}", err(&extra));
        assert!(err("{not json").contains("malformed JSON"));
        let bad_index = good.replace(
            "\"tasks\":[]",
            &format!(
                "\"tasks\":[{}]",
                serde_json::json!({"scene": 3, "group": null, "cube": 0, "method": "ik", "plan": null,
                    "trajectory": [], "screening": {"result": "not_planned", "reason": "x"}, "ik_collision": null,
                    "ik_trajectory": [], "executed": [], "gripper_events": [], "faults": [],
                    "metrics": serde_json::to_value(TaskMetrics::default()).unwrap()})
            ),
        );
        assert!(err(&bad_index).contains("tasks[0].scene is 3"), "{}", err(&bad_index));
    }

    #[test]
    fn recordings_whose_cell_does_not_hold_together_are_refused_like_scenes() {
        let rec = Recorder::new("plan", &JAKA_ZU3, &PAPER_CELL).unwrap();
        let good = serde_json::to_value(rec.recording()).unwrap();
        let edit = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut v = good.clone();
            f(&mut v);
            err(&v.to_string())
        };
        let e = edit(&|v| v["cell"]["cube_size_m"][0] = serde_json::json!(-0.03));
        assert!(e.starts_with("recording x.json: cell: "), "{e}");
        // 1e300 is a finite f64 and an infinite f32
        let e = edit(&|v| v["cell"]["table"]["max_xy_m"][0] = serde_json::json!(1e300));
        assert!(e.starts_with("recording x.json: cell: "), "{e}");
        let e = edit(&|v| {
            let min = v["cell"]["picking_area"]["min_xy_m"].clone();
            v["cell"]["picking_area"]["min_xy_m"] = v["cell"]["picking_area"]["max_xy_m"].clone();
            v["cell"]["picking_area"]["max_xy_m"] = min;
        });
        assert!(e.starts_with("recording x.json: cell: "), "{e}");
        let e = edit(&|v| v["cell"]["gripper"]["max_opening_m"] = serde_json::json!(-1.0));
        assert!(e.starts_with("recording x.json: cell: "), "{e}");
    }

    #[test]
    fn a_finger_gap_outside_the_stroke_is_refused() {
        on_plan_stack(finger_gap_outside_the_stroke).unwrap();
    }

    fn finger_gap_outside_the_stroke() {
        let (scene, planned, screening) = planned();
        let mut rec = Recorder::new("plan", &JAKA_ZU3, &PAPER_CELL).unwrap();
        let s = rec.add_scene(None, &scene);
        let screened = rec.screening(&screening);
        rec.add_task(
            s,
            None,
            MethodName::Ik,
            0,
            Some(&planned),
            screened,
            TaskMetrics::default(),
        );
        let mut v = serde_json::to_value(rec.recording()).unwrap();
        Recording::from_json(v.to_string().as_bytes(), Path::new("x.json")).unwrap();
        v["tasks"][0]["trajectory"][1]["opening_m"] = serde_json::json!(-1.0);
        let e = err(&v.to_string());
        assert!(e.contains("tasks[0]: trajectory point 1 opens the fingers -1 m"), "{e}");
        v["tasks"][0]["trajectory"][1]["opening_m"] = serde_json::json!(0.0);
        v["tasks"][0]["metrics"]["path_length_rad"] = serde_json::json!(1e300);
        let e = err(&v.to_string());
        assert!(e.contains("tasks[0].metrics.path_length_rad is not finite"), "{e}");
    }
}
