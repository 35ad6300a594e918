//! An execution of the last certified plan through the one executor
//! (`twinarm-rt` and the gripper link) on its own thread; the live steps
//! pushed to the page, the result recorded.

use core::sync::atomic::{AtomicU32, Ordering};
use core::time::Duration;
use std::sync::mpsc::sync_channel;
use std::sync::{Arc, PoisonError};

use serde_json::{Value, json};
use twinarm_shared::JointVector;

use super::following::{following_error_rad, max_diff};
use super::plan::LastPlan;
use super::{App, lock};
use crate::cell_world::TaskWorld;
use crate::record::{ExecutedSample, GripperEvent, RecordedFault};
use crate::run::bounds::FollowingErrorBound;
use crate::run::{ArmLink, Executor, ExecutorConfig, LiveStep, RunError, TaskExecution, TaskInput};

/// Executions this process started (each names its own iceoryx2 services).
static EXECUTIONS: AtomicU32 = AtomicU32::new(0);

impl App {
    pub(super) fn execute(self: &Arc<Self>) -> Result<Value, String> {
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
            .stack_size(crate::ui::STACK_BYTES)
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
            following_error_rad: Some(if self.arm_is_emulator() {
                FollowingErrorBound::emulator(&self.model, self.exec.period_ms).rad
            } else {
                FollowingErrorBound::controller(&self.model).rad
            }),
            open_to_m: self.geometry.approach_opening_m,
            velocity_scale: Some(self.exec.velocity_scale),
            // in the world a close on nothing is the execution's result, not a fault
            missed_grip: if self.has_world() {
                crate::run::MissedGrip::CarryOn
            } else {
                crate::run::MissedGrip::Fault
            },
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
        self.world_before_execution();
        let motion = self.execute_through_core(input);
        // the session takes the connection back (a failure is kept as a link error)
        let _ = self.link.reconnect();
        let world = match &motion.result {
            Ok(_) => {
                let placed = lock(&self.inner).placed.clone();
                self.world_after_execution(last.cube, &placed, last.task as u64)
            }
            Err(_) => None,
        };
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
            if let Some(w) = &world {
                // the placement measured, as `twinarm run` reports it
                t.metrics.placing_error_mm = w.placing_error_camera_mm;
                t.metrics.first_attempt_success = w.succeeded(self.cell.place_success_radius_m);
            }
        }
        // let go somewhere (without a world: on the target), the cube leaves
        // the planner's table; a grasp that closed on nothing leaves it standing
        let placed = completed && world.as_ref().is_none_or(|w| w.placed_xy_m.is_some());
        if placed {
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
            "placed": placed,
            "world": world,
            "result": execution_result(completed, world.as_ref()),
        }));
        self.push(&scene_msg);
        self.push_idle_state();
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

/// What an execution came to, in a sentence for the page.
fn execution_result(completed: bool, world: Option<&TaskWorld>) -> String {
    match (completed, world) {
        (false, _) => "the execution ended without completing".to_string(),
        (true, Some(w)) => w.describe(),
        (true, None) => "placed as planned (no emulated cell's world to measure it in)".to_string(),
    }
}
