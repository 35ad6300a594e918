//! The state behind the page: the scene in use, the last plan, the robot
//! link, the execution thread, this session's recording; and the answer to
//! every request. A refused request changes nothing.

mod execution;
mod experiment;
mod following;
mod plan;
mod scene;
mod state;
mod world;

use core::sync::atomic::{AtomicBool, Ordering};
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Instant;

use serde_json::{Value, json};
use tokio::sync::broadcast;
use twinarm_shared::{CellSpec, JointVector, RobotModel, Scene};

use self::plan::LastPlan;
pub use self::world::PageCell;
use super::access::{DataDir, without_contents};
use super::api::{self, Request};
use crate::methods::{AdaptiveMethod, RlMethod};
use crate::planner::{IkGraspsMethod, IkMethod, TaskGeometry};
use crate::record::{Journal, Recorder, Recording};
use crate::run::arm::Arm;
use crate::run::{GripperLink, LiveStep, StopHandle};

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
    /// Cubes this session placed (without a world: they stand on the target).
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
    /// The emulated cell the arm is (`--robot sim`), with its world.
    sim_cell: Option<PageCell>,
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
    /// The emulated cell the arm is, when it is (`--robot sim`).
    pub sim_cell: Option<PageCell>,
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
            sim_cell,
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
            "link": sim_cell.as_ref().map_or_else(
                || link.name().to_string(),
                |c| match c.sim().robot_addrs() {
                    Some(a) => format!("sim (the emulated cell: JAKA controller emulator at {})", a.command),
                    None => "sim (the emulated cell: the emulated arm in process)".to_string(),
                },
            ),
            "sim": link.is_sim() || sim_cell.is_some(),
            "world": sim_cell.as_ref().map(|c| json!({
                "displacements": c.world().map(|w| w.displacements()),
                "measured_by": "the rear camera",
            })),
            "gripper": exec.gripper.name(),
            "core": exec.core_bin.as_ref().map_or_else(|e| format!("not available: {e}"), |p| p.display().to_string()),
            "methods": {
                "ik": null,
                "ik_grasps": null,
                "adaptive": adaptive.as_ref().err(),
                "rl": rl.as_ref().err(),
            },
            "approach_opening_m": geometry.approach_opening_m,
            "fig9": experiment::fig9_methods(),
            "period_s": f64::from(exec.period_ms) * 1e-3,
            "data_dir": data_dir.root(),
        });
        if let Some(w) = sim_cell.as_ref().and_then(PageCell::world) {
            w.reset(&scene.0);
        }
        Ok(Arc::new(Self {
            model,
            cell,
            geometry,
            ik,
            ik_grasps: IkGraspsMethod::new(ik),
            adaptive,
            rl,
            link: Arc::new(link),
            sim_cell,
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

    /// The last experiment's table, if one ran.
    pub fn last_experiment(&self) -> Option<Value> {
        lock(&self.inner).last_experiment.clone()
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
                self.drop_emulator_connection()?;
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
}
