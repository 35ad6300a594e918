//! The state behind the page: the scene in use, the last plan, the robot
//! link, the execution thread, this session's recording; and the answer to
//! every request. A refused request changes nothing.

use core::ops::ControlFlow;
use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use core::time::Duration;
use std::path::{Path, PathBuf};
use std::sync::mpsc::sync_channel;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Instant;

use serde_json::{Value, json};
use tokio::sync::broadcast;
use twinarm_shared::{CellSpec, GripperCommand, JointVector, Plan, RobotModel, Scene};

use super::access::{DataDir, without_contents};
use super::api::{self, Request, SceneSource};
use crate::experiment::perceived::CameraPerception;
use crate::experiment::{self, ExperimentConfig, MethodName, Summary};
use crate::methods::{AdaptiveMethod, RlMethod};
use crate::planner::Screening;
use crate::planner::{IkGraspsMethod, IkMethod, PlanMethod, TaskContext, TaskGeometry};
use crate::record::{
    ExecutedSample, GripperEvent, Journal, RecordedFault, RecordedScreening, Recorder, Recording, TaskMetrics,
    default_path,
};
use crate::run::arm::Arm;
use crate::run::bounds::FollowingErrorBound;
use crate::run::{
    ArmLink, Executor, ExecutorConfig, GripperLink, LiveStep, RunError, StopHandle, TaskExecution, TaskInput,
};
use crate::scene_gen::{self, SceneMode};
use crate::twin::{Twin, TwinConfig};

/// The last plan, ready to execute when certified.
#[derive(Debug, Clone)]
struct LastPlan {
    plan: Plan,
    last_point: JointVector,
    certified: bool,
    cube: u8,
    task: usize,
    /// What the executor runs (certified plans only), or why it cannot.
    input: Result<Box<TaskInput>, String>,
}

/// Executions this process started (each names its own iceoryx2 services).
static EXECUTIONS: AtomicU32 = AtomicU32::new(0);

/// How the page's executions run (through `twinarm-rt`).
#[derive(Clone, Debug)]
pub struct ExecSettings {
    /// The `twinarm-rt` binary, or why it was not found.
    pub core_bin: Result<PathBuf, String>,
    /// The gripper (its protocol emulator's serial device, by default).
    pub gripper: GripperLink,
    /// The core's servo period, milliseconds (the JAKA servo tick is 8).
    pub period_ms: u32,
    /// Fraction of the joint velocity limits executions move with, (0, 1].
    pub velocity_scale: f32,
}

/// Mutable session state (behind one lock; never held while the arm moves).
#[derive(Debug)]
struct Inner {
    scene: Scene,
    scene_label: String,
    last_plan: Option<LastPlan>,
    recorder: Recorder,
    /// `--record`'s file, appended to after every plan and execution.
    journal: Option<Journal>,
    last_experiment: Option<Value>,
    /// Cubes this session placed on the target (they stand on the ring).
    placed: Vec<u8>,
}

/// Everything the server shares between connections.
#[derive(Debug)]
pub struct App {
    model: RobotModel,
    cell: CellSpec,
    geometry: TaskGeometry,
    ik: IkMethod,
    ik_grasps: IkGraspsMethod,
    adaptive: Result<AdaptiveMethod, String>,
    rl: Result<RlMethod, String>,
    link: Arc<Arm>,
    inner: Mutex<Inner>,
    executing: AtomicBool,
    experimenting: AtomicBool,
    stop: Arc<StopHandle>,
    /// The last core step of the motion running (the page's state meanwhile).
    live: Mutex<Option<LiveStep>>,
    /// The joints the last motion started from (set before it starts): the
    /// state while it starts, before its first step.
    motion_start: Mutex<JointVector>,
    // plans, scene loads and replays one at a time (a plan is for the scene it was asked in)
    work: Mutex<()>,
    data_dir: DataDir,
    events: broadcast::Sender<String>,
    policy_path: PathBuf,
    exec: ExecSettings,
    info: Value,
}

fn lock(m: &Mutex<Inner>) -> MutexGuard<'_, Inner> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Settings of a session.
#[derive(Debug)]
pub struct SessionConfig {
    /// The arm.
    pub model: RobotModel,
    /// The cell.
    pub cell: CellSpec,
    /// The first scene and what it is.
    pub scene: (Scene, String),
    /// The adaptive method, or why it is not available.
    pub adaptive: Result<AdaptiveMethod, String>,
    /// The pure-RL method, or why it is not available.
    pub rl: Result<RlMethod, String>,
    /// Append this session's recording here (as lines) after every plan and execution.
    pub record_path: Option<PathBuf>,
    /// The adaptive method's approach policy.
    pub policy_path: PathBuf,
    /// Execution settings.
    pub exec: ExecSettings,
    /// The cameras' view cones (for the page).
    pub cameras: Value,
    /// The only directory scene and recording files are read from.
    pub data_dir: DataDir,
}

impl App {
    /// A session driving `link`.
    pub fn new(config: SessionConfig, link: Arm) -> Result<Arc<Self>, String> {
        let SessionConfig {
            model,
            cell,
            scene,
            adaptive,
            rl,
            record_path,
            policy_path,
            exec,
            cameras,
            data_dir,
        } = config;
        let ik = IkMethod::new(&model, &cell).map_err(|e| format!("robot model: {e}"))?;
        let geometry = *ik.geometry();
        let recorder = Recorder::new("ui", &model, &cell).map_err(|e| format!("robot model: {e}"))?;
        let (events, _) = broadcast::channel(1024);
        let info = json!({
            "type": "info",
            "robot": model,
            "cell": cell,
            "cameras": cameras,
            "link": link.name(),
            "sim": link.is_sim(),
            "gripper": exec.gripper.name(),
            "core": exec.core_bin.as_ref().map_or_else(|e| format!("not available: {e}"), |p| p.display().to_string()),
            "methods": {
                "ik": null,
                "ik_grasps": null,
                "adaptive": adaptive.as_ref().err(),
                "rl": rl.as_ref().err(),
            },
            "approach_opening_m": geometry.approach_opening_m,
            "fig9": fig9_methods(),
            "period_s": f64::from(exec.period_ms) * 1e-3,
            "data_dir": data_dir.root(),
        });
        Ok(Arc::new(Self {
            model,
            cell,
            geometry,
            ik,
            ik_grasps: IkGraspsMethod::new(ik),
            adaptive,
            rl,
            link: Arc::new(link),
            inner: Mutex::new(Inner {
                scene: scene.0,
                scene_label: scene.1,
                last_plan: None,
                recorder,
                journal: record_path.as_deref().map(Journal::new),
                last_experiment: None,
                placed: Vec::new(),
            }),
            executing: AtomicBool::new(false),
            experimenting: AtomicBool::new(false),
            stop: Arc::new(StopHandle::new()),
            live: Mutex::new(None),
            motion_start: Mutex::new(crate::planner::HOME),
            work: Mutex::new(()),
            data_dir,
            events,
            policy_path,
            exec,
            info,
        }))
    }

    /// The message sent to every page on connect.
    pub fn info(&self) -> &Value {
        &self.info
    }

    /// A receiver of the pushed messages.
    pub fn subscribe(&self) -> broadcast::Receiver<String> {
        self.events.subscribe()
    }

    fn push(&self, v: &Value) {
        // no page connected is fine
        let _ = self.events.send(v.to_string());
    }

    /// Whether a motion runs.
    pub fn executing(&self) -> bool {
        self.executing.load(Ordering::SeqCst)
    }

    /// The current scene message.
    pub fn scene_message(&self) -> Value {
        let inner = lock(&self.inner);
        self.scene_json(&inner)
    }

    fn scene_json(&self, inner: &Inner) -> Value {
        json!({"type": "scene", "scene": inner.scene, "label": inner.scene_label,
            "placed": inner.placed, "place_xy_m": self.cell.place_xy_m})
    }

    /// The last experiment's table, if one ran.
    pub fn last_experiment(&self) -> Option<Value> {
        lock(&self.inner).last_experiment.clone()
    }

    /// The robot's state now (idle: read through the client).
    pub fn state(&self) -> Result<Value, String> {
        let q = self.link.measured().map_err(|e| format!("robot link: {e}"))?;
        Ok(self.idle_state(&q))
    }

    /// The state while a motion runs (the executor holds the link): the
    /// joints of its last step, or, before its first one, those it starts
    /// from with `starting` true.
    fn motion_state(&self) -> Value {
        let live = *self.live.lock().unwrap_or_else(PoisonError::into_inner);
        match live {
            Some(s) => self.idle_state(&s.measured),
            None => {
                let start = *self.motion_start.lock().unwrap_or_else(PoisonError::into_inner);
                let mut v = self.idle_state(&start);
                v["starting"] = Value::Bool(true);
                v
            }
        }
    }

    fn tcp_m(&self, q: &JointVector) -> [f32; 3] {
        lock(&self.inner).recorder.tcp_m(q)
    }

    fn idle_state(&self, q: &JointVector) -> Value {
        let mut v = json!({
            "type": "state",
            "executing": self.executing(),
            "experimenting": self.experimenting.load(Ordering::SeqCst),
            "starting": false,
            "joints": q.rad,
            "tcp_m": self.tcp_m(q),
            "emulator_joints": self.link.emulator_joints().map(|e| e.rad),
        });
        self.add_link_errors(&mut v);
        v
    }

    fn add_link_errors(&self, v: &mut Value) {
        let (first, last) = self.link.errors();
        if let (Some(f), Value::Object(o)) = (first, v) {
            o.insert(
                "link_first_error".into(),
                json!({"unix_ms": f.unix_ms, "error": f.error}),
            );
            if let Some(l) = last {
                o.insert(
                    "link_last_error".into(),
                    json!({"unix_ms": l.unix_ms, "error": l.error}),
                );
            }
        }
    }

    fn live_state(&self, s: &LiveStep, tcp_m: [f32; 3]) -> Value {
        json!({
            "type": "state",
            "executing": true,
            "starting": false,
            "t_s": s.t_s,
            "joints": s.measured.rad,
            "setpoint": s.setpoint.rad,
            "tcp_m": tcp_m,
            "controller": format!("{:?}", s.state).to_lowercase(),
            "points_done": s.points_done,
            "points_total": s.points_total,
            "segment": s.segment,
            "gripper": match s.gripper { GripperCommand::Open => "open", GripperCommand::Close => "close" },
            "opening_m": s.opening_m.unwrap_or(self.geometry.approach_opening_m),
        })
    }

    /// Pushes an idle state (the state thread calls this while no motion runs).
    pub fn push_idle_state(&self) {
        if self.executing() {
            return;
        }
        if self.link.retry_due() {
            // automatic retry with backoff; a failure is kept as a link error
            let _ = self.link.reconnect();
        }
        match self.link.measured() {
            Ok(q) => self.push(&self.idle_state(&q)),
            Err(e) => {
                let mut v = json!({"type": "state", "executing": false, "link_error": e.to_string()});
                self.add_link_errors(&mut v);
                self.push(&v);
            }
        }
    }

    /// Answers the messages that must not wait behind other requests (`stop`)
    /// at once, in the connection loop; `None` for every other message.
    pub fn handle_now(&self, text: &str, arrived: Instant) -> Option<Value> {
        let parsed = api::parse(text);
        match parsed.request {
            Ok(Request::Stop) => Some(match self.stop_now(arrived) {
                Ok(body) => api::reply(parsed.id, "stop", body),
                Err(e) => api::error(parsed.id, Some("stop"), &e),
            }),
            _ => None,
        }
    }

    fn stop_now(&self, arrived: Instant) -> Result<Value, String> {
        let moving = self.executing();
        let experimenting = self.experimenting.load(Ordering::SeqCst);
        if !moving && !experimenting {
            return Err("no motion or experiment is running".into());
        }
        if moving {
            self.stop.request(arrived);
        } else {
            self.stop.cancel();
        }
        Ok(json!({"stopping": moving, "cancelling_experiment": experimenting}))
    }

    /// Answers one text message.
    pub fn handle(self: &Arc<Self>, text: &str) -> Value {
        let parsed = api::parse(text);
        let request = match parsed.request {
            Ok(r) => r,
            Err(e) => return api::error(parsed.id, parsed.kind.as_deref(), &e),
        };
        let name = request.name();
        match self.answer(request) {
            Ok(body) => api::reply(parsed.id, name, body),
            Err(e) => api::error(parsed.id, Some(name), &e),
        }
    }

    fn answer(self: &Arc<Self>, request: Request) -> Result<Value, String> {
        match request {
            Request::GetScene { source } => {
                let _work = self.work.lock().unwrap_or_else(PoisonError::into_inner);
                self.get_scene(&source)
            }
            Request::Plan { cube, method } => {
                let _work = self.work.lock().unwrap_or_else(PoisonError::into_inner);
                self.plan(cube, method)
            }
            Request::Execute => self.execute(),
            Request::Stop => self.stop_now(Instant::now()),
            Request::Reconnect => {
                if self.executing() {
                    return Err("a motion is running: reconnect once it has ended".into());
                }
                self.link.reconnect()?;
                self.state()
            }
            Request::ClearErrors => {
                self.link.clear_errors();
                Ok(json!({"cleared": true}))
            }
            Request::SimDropLink => {
                self.link.drop_emulator_connection()?;
                Ok(json!({"dropped": true}))
            }
            Request::State => {
                if self.executing() {
                    return Ok(self.motion_state());
                }
                self.state()
            }
            Request::Replay { path } => {
                let _work = self.work.lock().unwrap_or_else(PoisonError::into_inner);
                self.replay(path.as_deref())
            }
            Request::Experiment { method, groups } => self.experiment(method, groups),
        }
    }

    fn get_scene(&self, source: &SceneSource) -> Result<Value, String> {
        if self.executing() && *source != SceneSource::Current {
            return Err("a motion is running: the scene changes once it has ended".into());
        }
        let (scene, label) = match source {
            SceneSource::Current => {
                let inner = lock(&self.inner);
                (inner.scene.clone(), inner.scene_label.clone())
            }
            SceneSource::File { path } => {
                let real = self.data_dir.resolve(path)?;
                (
                    crate::scene_file::load(&real, &self.cell).map_err(|e| without_contents(&e.to_string()))?,
                    format!("file {path}"),
                )
            }
            SceneSource::Group { group, mode } => {
                check_group(*group)?;
                (
                    scene_gen::generate(&self.cell, *group, *mode).map_err(|e| e.to_string())?,
                    format!("group {group} ({mode:?})"),
                )
            }
            SceneSource::Perception { group } => {
                check_group(*group)?;
                let truth = scene_gen::generate(&self.cell, *group, SceneMode::Paper).map_err(|e| e.to_string())?;
                let cams = CameraPerception::shipped(&self.cell)?;
                (cams.scene(*group, &truth), String::new())
            }
        };
        let label = match source {
            SceneSource::Perception { group } => format!(
                "perception: group {group} seen by the front camera ({} cubes, {} obstacles)",
                scene.cubes.len(),
                scene.obstacles.len()
            ),
            _ => label,
        };
        {
            let mut inner = lock(&self.inner);
            inner.scene = scene.clone();
            inner.scene_label = label.clone();
            inner.last_plan = None;
            inner.placed.clear();
            self.push(&self.scene_json(&inner));
        }
        Ok(json!({"scene": scene, "label": label}))
    }

    fn plan(&self, cube: u8, method: MethodName) -> Result<Value, String> {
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
    fn save(&self, inner: &mut Inner, executed: Option<usize>) {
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

    fn execute(self: &Arc<Self>) -> Result<Value, String> {
        let last = {
            let inner = lock(&self.inner);
            let Some(last) = inner.last_plan.clone() else {
                return Err("nothing to execute: plan a cube first".into());
            };
            if !last.certified {
                return Err("the last plan is not certified collision-free: it is never executed".into());
            }
            if let Err(e) = &last.input {
                return Err(format!("the last plan cannot be executed: {e}"));
            }
            last
        };
        if let Err(e) = &self.exec.core_bin {
            return Err(format!("no executor: {e}"));
        }
        // before the flag: a state request never sees a motion without its start
        *self.motion_start.lock().unwrap_or_else(PoisonError::into_inner) = last.plan.start;
        if self
            .executing
            .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
        {
            return Err("a motion is running: wait for it to end (or stop it)".into());
        }
        self.stop.arm();
        *self.live.lock().unwrap_or_else(PoisonError::into_inner) = None;
        let app = Arc::clone(self);
        let spawned = std::thread::Builder::new()
            .name("ui-execute".into())
            .stack_size(super::STACK_BYTES)
            .spawn(move || app.run_execution(&last));
        if let Err(e) = spawned {
            self.executing.store(false, Ordering::SeqCst);
            return Err(format!("cannot start the execution thread: {e}"));
        }
        Ok(json!({"started": true}))
    }

    /// The executor of one motion: `twinarm-rt` started for it, the arm's
    /// connection handed over, the gripper link opened.
    fn executor_config(
        &self,
        start: JointVector,
        live: std::sync::mpsc::SyncSender<LiveStep>,
    ) -> Result<ExecutorConfig, String> {
        let core_bin = self.exec.core_bin.clone().map_err(|e| format!("no executor: {e}"))?;
        let n = EXECUTIONS.fetch_add(1, Ordering::SeqCst);
        Ok(ExecutorConfig {
            model: self.model,
            arm: ArmLink::Jaka(self.link.addrs()),
            gripper: self.exec.gripper.clone(),
            core_bin,
            period_ms: self.exec.period_ms,
            service_prefix: format!("twinarm_ui_{}_{n}", std::process::id()),
            home: start,
            core_timeout: Duration::from_millis(200),
            // the emulator's bound from its servo model; a controller's from the robot model
            following_error_rad: Some(if self.link.is_emulator() {
                FollowingErrorBound::emulator(&self.model, self.exec.period_ms).rad
            } else {
                FollowingErrorBound::controller(&self.model).rad
            }),
            open_to_m: self.geometry.approach_opening_m,
            velocity_scale: Some(self.exec.velocity_scale),
            missed_grip: crate::run::MissedGrip::Fault,
            stop: Some(Arc::clone(&self.stop)),
            live: Some(live),
        })
    }

    /// Runs `input` through a new executor; the steps go to the page as they come.
    fn execute_through_core(&self, input: TaskInput) -> Motion {
        let chain = twinarm_rt_core::Chain::new(&self.model);
        let (tx, rx) = sync_channel::<LiveStep>(1 << 14);
        let config = match self.executor_config(input.plan.start, tx) {
            Ok(c) => c,
            Err(e) => {
                return Motion {
                    result: Err((e, Vec::new())),
                    gripper_events: Vec::new(),
                };
            }
        };
        std::thread::scope(move |s| {
            let view = s.spawn(move || {
                let mut n = 0_u32;
                let mut previous = None;
                // every step, for the record of a motion that ends early
                let mut seen = Vec::new();
                for step in rx {
                    n += 1;
                    seen.push(ExecutedSample {
                        t_s: step.t_s,
                        setpoint: step.setpoint.rad,
                        measured: step.measured.rad,
                    });
                    *self.live.lock().unwrap_or_else(PoisonError::into_inner) = Some(step);
                    if n % 4 == 1 || previous != Some(step.state) {
                        let tcp = chain.as_ref().map_or([0.0; 3], |c| {
                            let t = c.tcp(&step.measured).t;
                            [t.x, t.y, t.z]
                        });
                        self.push(&self.live_state(&step, tcp));
                    }
                    previous = Some(step.state);
                }
                seen
            });
            // the executor takes the controller's one command connection
            self.link.release();
            let (result, gripper_events) = run_motion(&config, input);
            // the last sender: the live view ends once the relay's copy is gone too
            drop(config);
            let seen = view.join().unwrap_or_default();
            Motion {
                result: result.map_err(|e| (e, seen)),
                gripper_events,
            }
        })
    }

    fn run_execution(&self, last: &LastPlan) {
        let input = match &last.input {
            Ok(i) => TaskInput::clone(i),
            Err(e) => {
                self.executing.store(false, Ordering::SeqCst);
                self.push(&json!({"type": "error", "error": e}));
                return;
            }
        };
        let motion = self.execute_through_core(input);
        // the session takes the connection back (a failure is kept as a link error)
        let _ = self.link.reconnect();
        let (samples, completed, digest, fault) = match &motion.result {
            Ok(done) => (executed_samples(&done.samples), true, Some(done.digest), None),
            Err((e, samples)) => (samples.clone(), false, None, Some(e.clone())),
        };
        let t_end = samples.last().map_or(0.0, |s| s.t_s);
        let max_following_error_rad = following_error_rad(&samples);
        let end_error_rad = samples
            .last()
            .filter(|_| completed)
            .map(|s| max_diff(&JointVector::from_rad(s.measured), &last.last_point));
        let gripper_events = match &motion.result {
            Ok(done) => done.gripper_events.clone(),
            Err(_) => motion.gripper_events.clone(),
        };
        let faults: Vec<RecordedFault> = fault
            .iter()
            .map(|f| RecordedFault {
                t_s: t_end,
                fault: f.clone(),
            })
            .collect();
        let mut inner = lock(&self.inner);
        if let Some(t) = inner.recorder.task_mut(last.task) {
            t.executed.clone_from(&samples);
            t.gripper_events.clone_from(&gripper_events);
            t.faults.clone_from(&faults);
            t.metrics.max_following_error_rad = Some(max_following_error_rad);
            t.metrics.end_error_rad = end_error_rad;
        }
        if completed {
            // placed and measured: the cube leaves the table (as in the
            // experiment) and stands on the target
            inner.scene.cubes.retain(|c| c.id != last.cube);
            inner.placed.push(last.cube);
        }
        inner.last_plan = None;
        self.save(&mut inner, Some(last.task));
        let scene_msg = self.scene_json(&inner);
        drop(inner);
        *self.live.lock().unwrap_or_else(PoisonError::into_inner) = None;
        self.executing.store(false, Ordering::SeqCst);
        let faults: Vec<&str> = faults.iter().map(|f| f.fault.as_str()).collect();
        self.push(&json!({
            "type": "execution_done",
            "completed": completed,
            "cube": last.cube,
            "steps": samples.len(),
            "duration_s": t_end,
            "max_following_error_rad": max_following_error_rad,
            "end_error_rad": end_error_rad,
            "gripper_events": gripper_events.len(),
            "gripper_link": self.exec.gripper.name(),
            "digest": digest.map(|d| format!("{d:#018x}")),
            "certified_digest": format!("{:#018x}", last.plan.trajectory_digest),
            "executed_by": "twinarm-rt",
            "faults": faults,
            "stop_latency_us": self.stop.latency_us(),
        }));
        self.push(&scene_msg);
        self.push_idle_state();
    }

    fn replay(&self, path: Option<&str>) -> Result<Value, String> {
        let (rec, note): (Recording, Option<String>) = match path {
            Some(p) => {
                let real = self.data_dir.resolve(p)?;
                let (rec, note) = Recording::load_with_note(&real).map_err(|e| without_contents(&e.to_string()))?;
                (rec, note.map(|n| without_contents(&n)))
            }
            None => (lock(&self.inner).recorder.recording().clone(), None),
        };
        if rec.tasks.iter().all(|t| t.trajectory.is_empty()) {
            return Err(format!(
                "{}: no task of the recording has a trajectory to replay",
                path.unwrap_or("this session's recording")
            ));
        }
        // a recording in lines whose torn last line was left out says so
        Ok(json!({"recording": rec, "note": note}))
    }

    fn experiment(&self, method: MethodName, groups: u64) -> Result<Value, String> {
        if !(1..=10).contains(&groups) {
            return Err(format!("groups must be 1 to 10, not {groups}"));
        }
        if self.executing() {
            return Err("a motion is running: run the experiment once it has ended".into());
        }
        if self
            .experimenting
            .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
        {
            return Err("an experiment is running: wait for it (or stop it)".into());
        }
        let generation = self.stop.generation();
        let out = self.run_experiment(method, groups, generation);
        self.experimenting.store(false, Ordering::SeqCst);
        out
    }

    fn run_experiment(&self, method: MethodName, groups: u64, generation: u64) -> Result<Value, String> {
        // a fresh planner, as `twinarm experiment` runs it
        let planner: Box<dyn PlanMethod> = match method {
            MethodName::Ik => Box::new(self.ik),
            MethodName::IkGrasps => Box::new(self.ik_grasps),
            MethodName::Adaptive => {
                if let Err(e) = &self.adaptive {
                    return Err(format!("adaptive is not available: {e}"));
                }
                Box::new(super::load_adaptive(&self.model, &self.cell, &self.policy_path)?)
            }
            MethodName::Rl => {
                if let Err(e) = &self.rl {
                    return Err(format!("rl is not available: {e}"));
                }
                Box::new(super::load_rl(&self.model, &self.cell)?)
            }
        };
        let config = ExperimentConfig {
            method,
            groups,
            seed: 1,
            scenes: SceneMode::Paper,
            noise: None,
        };
        // every experiment leaves a recording, as `twinarm experiment` does
        let mut recorder = Recorder::new("experiment", &self.model, &self.cell).map_err(|e| e.to_string())?;
        let ik = planner.repairs_ik_path().then(|| planner.ik());
        let mut done = 0_u64;
        let records = experiment::run_executing(
            &self.model,
            &self.cell,
            &config,
            planner.as_ref(),
            None,
            |_, _| {},
            // a stop cancels the experiment at its next certified task
            &mut |_, _, _| {
                if self.stop.cancelled(generation) {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
            |obs| {
                done += 1;
                recorder.add_observed(method, &obs, ik);
            },
        )
        .map_err(|e| e.to_string())?;
        if self.stop.cancelled(generation) {
            return Err(format!(
                "cancelled by a stop after {done} tasks of {groups} groups (no table, no recording)"
            ));
        }
        let summary = Summary::of(method, &records);
        recorder.set_summary(&summary);
        let (recording, recording_error) = match self.save_experiment(&recorder, method, groups) {
            Ok(p) => (Some(p.display().to_string()), None),
            Err(e) => {
                self.push(&json!({"type": "fault", "fault": e}));
                (None, Some(e))
            }
        };
        let table = experiment::table(core::slice::from_ref(&summary));
        let v = json!({"table": table, "summary": summary, "groups": groups, "method": method,
            "recording": recording, "recording_error": recording_error});
        lock(&self.inner).last_experiment = Some(v.clone());
        Ok(v)
    }
}

impl App {
    /// Writes an experiment's recording to a new file in `recordings/` of the current directory.
    fn save_experiment(&self, recorder: &Recorder, method: MethodName, groups: u64) -> Result<PathBuf, String> {
        let unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let method = format!("{method:?}").to_lowercase();
        let stem = default_path::experiment_stem(1, groups, 1, &method, unix_s);
        let dir = self.data_dir.root().join(default_path::DEFAULT_DIR);
        let path = default_path::reserve(&dir, &stem)
            .map_err(|e| format!("the experiment's recording in {}/: {e}", dir.display()))?;
        recorder.save(&path).map_err(|e| e.to_string())?;
        // relative to the data directory, as the page asks for files
        Ok(path
            .strip_prefix(self.data_dir.root())
            .map_or_else(|_| path.clone(), Path::to_path_buf))
    }
}

/// Each method's name in the tables and the paper's physical figures (Fig. 9;
/// `null` for the ablation), for the page's chart beside the results.
fn fig9_methods() -> Value {
    let methods = [
        MethodName::Ik,
        MethodName::IkGrasps,
        MethodName::Adaptive,
        MethodName::Rl,
    ];
    let mut out = serde_json::Map::new();
    for m in methods {
        let paper = experiment::paper_figures(m).map(|(ca, fa, acc)| {
            json!({"collision_avoidance_pct": ca, "first_attempt_success_pct": fa, "placing_mean_mm": acc})
        });
        let key = serde_json::to_value(m)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_else(|| format!("{m:?}"));
        out.insert(key, json!({"name": experiment::summary::name(m), "paper": paper}));
    }
    Value::Object(out)
}

fn check_group(group: u64) -> Result<(), String> {
    if (1..=100_000).contains(&group) {
        Ok(())
    } else {
        Err(format!("group must be 1 to 100000, not {group}"))
    }
}

/// One motion through the executor: what it did, or why it ended early
/// with the steps it made; the gripper events of a failed motion.
struct Motion {
    result: Result<TaskExecution, (String, Vec<ExecutedSample>)>,
    gripper_events: Vec<GripperEvent>,
}

/// Starts an executor with `config`, runs `input`, and shuts it down; the
/// gripper events of a motion that failed.
fn run_motion(config: &ExecutorConfig, input: TaskInput) -> (Result<TaskExecution, String>, Vec<GripperEvent>) {
    let mut ex = match Executor::start(config) {
        Ok(ex) => ex,
        Err(e) => return (Err(format!("execution: {e}")), Vec::new()),
    };
    match ex.execute(input) {
        Ok(done) => match ex.finish() {
            Ok(_) => (Ok(done), Vec::new()),
            Err(e) => (Err(format!("execution: after the motion: {e}")), done.gripper_events),
        },
        Err(e) => {
            let events = ex.take_failed_gripper_events();
            drop(ex.finish_after_fault());
            let text = match e {
                RunError::OperatorStop { .. } => e.to_string(),
                _ => format!("execution: {e}"),
            };
            (Err(text), events)
        }
    }
}

fn executed_samples(samples: &[(f64, JointVector, JointVector)]) -> Vec<ExecutedSample> {
    samples
        .iter()
        .map(|(t_s, setpoint, measured)| ExecutedSample {
            t_s: *t_s,
            setpoint: setpoint.rad,
            measured: measured.rad,
        })
        .collect()
}

/// The largest distance of a measured joint from its setpoint. A step's
/// measurement is the status stream's latest before it (the stream runs at
/// the servo period on its own clock), so it shows the robot after one of the
/// two setpoints before: the nearer of the two is its setpoint.
fn following_error_rad(samples: &[ExecutedSample]) -> f32 {
    samples
        .windows(3)
        .map(|w| {
            let q = JointVector::from_rad(w[2].measured);
            let a = max_diff(&q, &JointVector::from_rad(w[1].setpoint));
            let b = max_diff(&q, &JointVector::from_rad(w[0].setpoint));
            a.min(b)
        })
        .fold(0.0, f32::max)
}

fn max_diff(a: &JointVector, b: &JointVector) -> f32 {
    a.rad
        .iter()
        .zip(b.rad.iter())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[cfg(test)]
mod following_tests {
    use super::*;

    fn sample(setpoint: f32, measured: f32) -> ExecutedSample {
        ExecutedSample {
            t_s: 0.0,
            setpoint: [setpoint; 6],
            measured: [measured; 6],
        }
    }

    #[test]
    fn a_measurement_one_or_two_steps_behind_its_setpoint_is_no_error_and_a_real_lag_is() {
        // the robot is where the setpoint two steps before sent it
        let behind: Vec<ExecutedSample> = (0..10)
            .map(|k| sample(k as f32 * 0.01, (k as f32 - 2.0).max(0.0) * 0.01))
            .collect();
        assert!(following_error_rad(&behind) < 1e-6);
        // five steps behind: 0.03 rad from the nearer of the two
        let late: Vec<ExecutedSample> = (0..10)
            .map(|k| sample(k as f32 * 0.01, (k as f32 - 5.0).max(0.0) * 0.01))
            .collect();
        assert!(
            (following_error_rad(&late) - 0.03).abs() < 1e-5,
            "{}",
            following_error_rad(&late)
        );
    }
}

#[cfg(test)]
mod state_tests {
    #![allow(clippy::unwrap_used)]

    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    use super::*;
    use crate::run::arm::{JAKA_STATUS_PORT, RobotArg};

    fn app() -> Arc<App> {
        let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
        let link = Arm::connect(&RobotArg::Sim, &JAKA_ZU3, JAKA_STATUS_PORT).unwrap();
        App::new(
            SessionConfig {
                model: JAKA_ZU3,
                cell: PAPER_CELL,
                scene: (scene, "group 1".into()),
                adaptive: Err("not loaded in this test".into()),
                rl: Err("not loaded in this test".into()),
                record_path: None,
                policy_path: "none".into(),
                exec: ExecSettings {
                    core_bin: Err("not in this test".into()),
                    gripper: GripperLink::Modbus("/dev/null".into()),
                    period_ms: 8,
                    velocity_scale: 0.5,
                },
                cameras: json!([]),
                data_dir: DataDir::new(Path::new("/")).unwrap(),
            },
            link,
        )
        .unwrap()
    }

    #[test]
    fn a_state_request_while_a_motion_starts_is_answered_with_the_start_joints_and_a_starting_flag() {
        let app = app();
        let start = JointVector::from_rad([0.1, -0.2, 0.3, 0.0, 0.5, -0.6]);
        // the motion has started and its executor has sent no step yet
        *app.motion_start.lock().unwrap() = start;
        app.executing.store(true, Ordering::SeqCst);
        let r = app.handle(r#"{"id": 1, "type": "state"}"#);
        assert!(r.get("error").is_none(), "{r}");
        assert_eq!(r["request"], "state", "{r}");
        assert_eq!(r["starting"], true, "{r}");
        assert_eq!(r["executing"], true, "{r}");
        assert_eq!(r["joints"], json!(start.rad), "{r}");
        // once idle, the link's joints and no flag
        app.executing.store(false, Ordering::SeqCst);
        let r = app.handle(r#"{"id": 2, "type": "state"}"#);
        assert!(r.get("error").is_none(), "{r}");
        assert_eq!(r["starting"], false, "{r}");
    }
}
