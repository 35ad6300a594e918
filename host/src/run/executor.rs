//! The host-side executor: starts `twinarm-rt` as a child process, connects
//! the robot and the gripper, runs the relay on its own thread and hands it
//! certified tasks one at a time. [`Executor::finish`] shuts the core down
//! and returns what was measured.

use core::time::Duration;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, Sender, SyncSender};
use std::thread::JoinHandle;
use std::time::Instant;

use twinarm_shared::{JointVector, RobotModel};

use super::arm_link::ArmLink;
use super::core_link::CoreLink;
use super::core_process::{CoreProcess, CoreReport};
use super::deviation::max_deviation_rad;
use super::error::RunError;
use super::gripper_link::GripperLink;
use super::gripper_worker::{GripperLog, GripperLogEntry, GripperWorker, MissedGrip, take_log};
use super::relay::{Executed, LiveStep, Relay, RelayEnd, RelayStats, Request, TaskExecution};
use super::stop::StopHandle;
use super::task_input::TaskInput;
use crate::record::GripperEvent;

/// Joints within this of the home pose count as standing there, radians.
pub const HOME_TOLERANCE_RAD: f32 = 1e-3;

/// What to execute on.
#[derive(Clone, Debug)]
pub struct ExecutorConfig {
    /// The robot model (the client's limit checks).
    pub model: RobotModel,
    /// The arm (a JAKA controller, or the emulated arm).
    pub arm: ArmLink,
    /// The gripper (on a serial device, or the emulated gripper).
    pub gripper: GripperLink,
    /// The `twinarm-rt` binary.
    pub core_bin: PathBuf,
    /// The core's servo period, milliseconds.
    pub period_ms: u32,
    /// The iceoryx2 service prefix (unique per run).
    pub service_prefix: String,
    /// Where every task starts.
    pub home: JointVector,
    /// No core step for this long: the core is lost.
    pub core_timeout: Duration,
    /// The core's following-error bound, radians (`None`: the controller's default).
    pub following_error_rad: Option<f32>,
    /// The finger gap an open command opens to, metres: the gap the twin
    /// certified the plans with (the planner's `TaskGeometry::approach_opening_m`),
    /// not the gripper's full stroke.
    pub open_to_m: f32,
    /// The fraction of the joint velocity limits the core runs plans at
    /// (`None`: the controller's default).
    pub velocity_scale: Option<f32>,
    /// What a close on nothing does (a fault, or the plan goes on with empty fingers).
    pub missed_grip: MissedGrip,
    /// The operator's stop (`None`: none but the faults').
    pub stop: Option<Arc<StopHandle>>,
    /// Where every core step of a running task goes, for a live view
    /// (`None`: nowhere). A full channel drops steps; the relay never waits.
    pub live: Option<SyncSender<LiveStep>>,
}

/// The whole run's measurements.
#[derive(Clone, Debug, PartialEq)]
pub struct RunStats {
    /// The relay's.
    pub relay: RelayStats,
    /// The core's loop statistics.
    pub core: Option<CoreReport>,
    /// Why the core's statistics are missing.
    pub core_report_error: Option<String>,
}

/// A running executor.
#[derive(Debug)]
pub struct Executor {
    core: Option<CoreProcess>,
    requests: Sender<Request>,
    results: Receiver<Result<Executed, RunError>>,
    thread: Option<JoinHandle<RelayEnd>>,
    next_id: u32,
    gripper_log: GripperLog,
    /// The gripper events of the last task that failed, until taken.
    failed_gripper_events: Vec<GripperEvent>,
    /// When the last task was sent.
    task_sent: Option<Instant>,
    /// The relay's measurements when it ended on an error (from its thread's result).
    stats_after_fault: Option<RelayStats>,
    /// The model's joint speed limits times the velocity scale, rad/s (a plan's duration estimate).
    speeds_rad_s: [f32; 6],
    /// The live view's forwarder (it ends with the relay).
    live_thread: Option<JoinHandle<()>>,
}

/// About how long the core takes over `certified` at `speeds_rad_s`: twice
/// the time at the speed limits (the core accelerates and decelerates), and
/// two finger motions. Only sizes the relay's step buffers.
fn expected_duration_s(certified: &[JointVector], speeds_rad_s: &[f32; 6]) -> f64 {
    let at_limits_s: f64 = certified
        .windows(2)
        .map(|w| {
            (0..6)
                .map(|j| f64::from((w[1].rad[j] - w[0].rad[j]).abs()) / f64::from(speeds_rad_s[j].max(1e-3)))
                .fold(0.0, f64::max)
        })
        .sum();
    2.0 * at_limits_s + 2.0 * super::gripper_worker::MOTION_TIMEOUT.as_secs_f64()
}

/// `entries` as a recording's events, their times counted from `zero`.
pub fn gripper_events(entries: &[GripperLogEntry], zero: Instant) -> Vec<GripperEvent> {
    let since = |t: Instant| t.saturating_duration_since(zero).as_secs_f64();
    entries
        .iter()
        .map(|e| GripperEvent {
            t_s: since(e.commanded_at),
            command: e.command,
            done_t_s: e.done_at.map(since),
            opening_m: e.opening_m,
            object_held: e.object_held,
            fault: e.fault.clone(),
        })
        .collect()
}

fn not_at_home(q: &JointVector, home: &JointVector) -> Option<RunError> {
    let off = q
        .rad
        .iter()
        .zip(home.rad.iter())
        .any(|(a, b)| (a - b).abs() > HOME_TOLERANCE_RAD);
    off.then_some(RunError::NotAtHome {
        joints_rad: q.rad,
        home_rad: home.rad,
        tolerance_rad: HOME_TOLERANCE_RAD,
    })
}

impl Executor {
    /// Starts the core, connects the robot (which must stand at the home
    /// pose) and the gripper (initialised, opened), and starts the relay.
    pub fn start(config: &ExecutorConfig) -> Result<Self, RunError> {
        let bound = config.following_error_rad.map(|r| r.to_string());
        let scale = config.velocity_scale.map(|s| s.to_string());
        let mut extra: Vec<&str> = Vec::new();
        if let Some(b) = bound.as_deref() {
            extra.extend(["--following-error-rad", b]);
        }
        if let Some(s) = scale.as_deref() {
            extra.extend(["--velocity-scale", s]);
        }
        let core = CoreProcess::spawn(&config.core_bin, &config.service_prefix, config.period_ms, &extra)?;
        let (req_tx, req_rx) = mpsc::channel::<Request>();
        let (res_tx, res_rx) = mpsc::channel::<Result<Executed, RunError>>();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        // the live view off the relay: a ring it pushes into, a forwarder to the viewer's channel
        let (live_tx, live_thread) = match config.live.clone().map(super::live_forward::start).transpose()? {
            Some((tx, thread)) => (Some(tx), Some(thread)),
            None => (None, None),
        };
        let c = config.clone();
        let gripper_log = GripperLog::default();
        let log = gripper_log.clone();
        let thread = std::thread::Builder::new()
            .name("relay".into())
            .spawn(move || -> RelayEnd {
                eprintln!("twinarm: {}", super::thread_priority::lock_memory());
                eprintln!(
                    "twinarm: {}",
                    super::thread_priority::make_this_thread_realtime(
                        "relay thread",
                        super::thread_priority::RELAY_PRIORITY
                    )
                );
                let setup = || -> Result<Relay, RunError> {
                    let mut robot = c.arm.connect(&c.model)?;
                    let q = robot.first_measurement(Duration::from_secs(2))?;
                    if let Some(e) = not_at_home(&q, &c.home) {
                        return Err(e);
                    }
                    let gripper = GripperWorker::start(c.gripper.connect()?, log, c.open_to_m, c.missed_grip)?;
                    let link = CoreLink::open(&c.service_prefix)?;
                    Ok(Relay {
                        link,
                        robot,
                        gripper,
                        core_timeout: c.core_timeout,
                        start_timeout: Duration::from_secs(10),
                        period_s: f64::from(c.period_ms) / 1e3,
                        stop: c.stop.clone(),
                        live: live_tx,
                    })
                };
                match setup() {
                    Ok(relay) => {
                        let _ = ready_tx.send(Ok(()));
                        relay.run(&req_rx, &res_tx)
                    }
                    Err(error) => {
                        let _ = ready_tx.send(Err(error.to_string()));
                        RelayEnd {
                            stats: RelayStats::default(),
                            error: Some(error),
                        }
                    }
                }
            })
            .map_err(|e| RunError::RelayGone(format!("cannot start the relay thread: {e}")))?;
        let mut ex = Self {
            core: Some(core),
            requests: req_tx,
            results: res_rx,
            thread: Some(thread),
            next_id: 1,
            gripper_log,
            failed_gripper_events: Vec::new(),
            task_sent: None,
            stats_after_fault: None,
            speeds_rad_s: core::array::from_fn(|j| {
                config.model.joints[j].velocity_rad_s * config.velocity_scale.unwrap_or(1.0)
            }),
            live_thread,
        };
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(ex),
            _ => Err(ex.relay_error()),
        }
    }

    /// The relay's own error once it has ended (joined), with the core's exit when it was lost.
    fn relay_error(&mut self) -> RunError {
        let e = match self.thread.take().map(JoinHandle::join) {
            Some(Ok(RelayEnd {
                stats,
                error: Some(error),
            })) => {
                self.stats_after_fault = Some(stats);
                error
            }
            Some(Ok(RelayEnd { error: None, .. })) => RunError::RelayGone("the relay ended without an error".into()),
            Some(Err(_)) => RunError::RelayGone("the relay thread panicked".into()),
            None => RunError::RelayGone("the relay has already ended".into()),
        };
        match e {
            RunError::CoreLost { silent_ms, exit: None } => {
                // give a dying process a moment to be reaped
                std::thread::sleep(Duration::from_millis(20));
                RunError::CoreLost {
                    silent_ms,
                    exit: self.core.as_mut().and_then(CoreProcess::exit),
                }
            }
            other => other,
        }
    }

    /// The core process (tests kill it).
    pub fn core_pid(&self) -> Option<u32> {
        self.core.as_ref().map(CoreProcess::id)
    }

    /// The gripper events of the last task whose execution failed (the
    /// command that failed with its fault among them); empty once taken.
    pub fn take_failed_gripper_events(&mut self) -> Vec<GripperEvent> {
        core::mem::take(&mut self.failed_gripper_events)
    }

    /// Executes one certified task and waits until it is done. A task that
    /// fails leaves its gripper events for [`Self::take_failed_gripper_events`].
    pub fn execute(&mut self, task: TaskInput) -> Result<TaskExecution, RunError> {
        let r = self.execute_inner(&task);
        if r.is_err() {
            // the relay has ended (joined) and with it the gripper thread: the log is complete
            let zero = self.task_sent.unwrap_or_else(Instant::now);
            self.failed_gripper_events = gripper_events(&take_log(&self.gripper_log), zero);
        }
        r
    }

    fn execute_inner(&mut self, task: &TaskInput) -> Result<TaskExecution, RunError> {
        let id = self.next_id;
        self.next_id += 1;
        // commands of an earlier task that were never claimed are not this task's
        drop(take_log(&self.gripper_log));
        let zero = Instant::now();
        self.task_sent = Some(zero);
        let sent = self.requests.send(Request::Execute {
            id,
            plan: Box::new(task.plan.clone()),
            snapshot: Box::new(task.snapshot),
            sent: zero,
            expected_s: expected_duration_s(&task.certified, &self.speeds_rad_s),
        });
        if sent.is_err() {
            return Err(self.relay_error());
        }
        match self.results.recv() {
            Ok(Ok(done)) => Ok(TaskExecution {
                plan_id: done.plan_id,
                cube: done.cube,
                steps: done.steps,
                points: done.points,
                max_deviation_rad: max_deviation_rad(&task.certified, &done.measured),
                max_setpoint_deviation_rad: max_deviation_rad(&task.certified, &done.setpoints),
                digest: done.digest,
                certified_digest: task.plan.trajectory_digest,
                duration_s: done.duration_s,
                gripper_events: gripper_events(&take_log(&self.gripper_log), zero),
                samples: done.samples,
                world: None,
            }),
            Ok(Err(_)) | Err(_) => Err(self.relay_error()),
        }
    }

    /// Shuts the core down (it stops the arm first), leaves servo mode and
    /// returns the run's measurements.
    pub fn finish(mut self) -> Result<RunStats, RunError> {
        let _ = self.requests.send(Request::Finish);
        let relay = match self.thread.take().map(JoinHandle::join) {
            Some(Ok(RelayEnd { stats, error: None })) => stats,
            Some(Ok(RelayEnd { error: Some(e), .. })) => return Err(e),
            Some(Err(_)) => return Err(RunError::RelayGone("the relay thread panicked".into())),
            None => return Err(RunError::RelayGone("the relay has already ended".into())),
        };
        let (core, core_report_error) = match self.core.take().map(|c| c.finish(Duration::from_secs(5))) {
            Some(Ok(r)) => (Some(r), None),
            Some(Err(e)) => (None, Some(e)),
            None => (None, Some("no core process".into())),
        };
        Ok(RunStats {
            relay,
            core,
            core_report_error,
        })
    }
}

impl Executor {
    /// After a task failed: ends what is left (the relay has stopped the
    /// robot) and returns the measurements made up to the fault: the relay's
    /// and, when the core ended and printed them, the core's loop figures.
    pub fn finish_after_fault(mut self) -> RunStats {
        let _ = self.requests.send(Request::Finish);
        if let Some(t) = self.thread.take()
            && let Ok(end) = t.join()
        {
            self.stats_after_fault = Some(end.stats);
        }
        let relay = self.stats_after_fault.take().unwrap_or_default();
        let (core, core_report_error) = match self.core.take().map(|c| c.finish(Duration::from_secs(5))) {
            Some(Ok(r)) => (Some(r), None),
            Some(Err(e)) => (None, Some(e)),
            None => (None, Some("no core process".into())),
        };
        RunStats {
            relay,
            core,
            core_report_error,
        }
    }
}

impl Drop for Executor {
    fn drop(&mut self) {
        let _ = self.requests.send(Request::Finish);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        // the relay's end of the live view is gone with it: the forwarder ends
        if let Some(t) = self.live_thread.take() {
            let _ = t.join();
        }
    }
}
