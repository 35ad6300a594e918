//! The relay loop, on a thread of its own: each step message of the core is
//! answered at once. Its setpoint goes to the robot (`servo_j`), its gripper
//! command to the gripper worker, and a tick goes back with a new heartbeat,
//! the measured joints and the gripper's progress. Plans come in from the
//! executor, results go back. On any fault the robot is stopped under
//! control (the core asked to stop and followed while it decelerates, then
//! servo mode left) before the error is reported.
//!
//! The relay runs real-time (SCHED_FIFO where permitted), so nothing in a
//! step waits on a normal thread or allocates:
//! - the operator's stop ([`StopHandle`]) is atomics: a flag and two words
//!   the page's thread writes once and the relay reads each step;
//! - gripper commands and outcomes cross to the gripper worker over wait-free
//!   SPSC rings (one producer, one consumer each: the ring is the whole
//!   protocol, and neither side can hold the other up);
//! - the live view's steps go into a wait-free ring a forwarding thread
//!   empties into the viewer's channel (`live_forward`; a slow viewer loses
//!   steps, never delays one);
//! - the loop figures stay on this thread and go back with its result
//!   (`RelayEnd`), so no slot is shared;
//! - the arm driver's own connection is taken without waiting (the JAKA
//!   client's `servo_j`, `jaka::client`); the status stream is read here;
//! - a plan's buffers are sized at its start (`step_buffer`), and the
//!   core's message text is made a `String` only on the paths that report it.

use core::time::Duration;
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::Instant;

use twinarm_shared::ipc::{
    CoreState, CoreToHost, CoreToHostKind, HostCommand, PROTOCOL_VERSION, RobotState, message_text,
};
use twinarm_shared::{GripperCommand, JointVector, Plan, SceneSnapshot};

use super::arm_driver::ArmDriver;
use super::core_link::CoreLink;
use super::error::RunError;
use super::gripper_worker::GripperWorker;
use super::live_forward::LiveTx;
use super::stop::StopHandle;
use crate::jaka::ServoTiming;
use crate::record::GripperEvent;

/// One core step of a running task as the relay answered it, for a live view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveStep {
    /// The plan.
    pub plan_id: u32,
    /// Seconds since the plan was sent.
    pub t_s: f64,
    /// The core's setpoint, sent with `servo_j`.
    pub setpoint: JointVector,
    /// The last measured joints.
    pub measured: JointVector,
    /// The core's state.
    pub state: CoreState,
    /// Trajectory points done.
    pub points_done: u32,
    /// Trajectory points of the plan.
    pub points_total: u32,
    /// The segment being executed.
    pub segment: u16,
    /// The gripper command in force.
    pub gripper: GripperCommand,
    /// The finger gap the gripper last reported, metres (none before its first command ends).
    pub opening_m: Option<f32>,
}

/// What the executor asks of the relay.
#[derive(Debug)]
pub(crate) enum Request {
    /// Run a certified plan.
    Execute {
        /// Plan id (unique in the run).
        id: u32,
        /// The plan.
        plan: Box<Plan>,
        /// Its scene snapshot (boxed as the plan: a message per plan, not per step).
        snapshot: Box<SceneSnapshot>,
        /// When the executor sent it: the zero of the task's times.
        sent: Instant,
        /// About how long the plan runs, seconds (sizes its step buffers).
        expected_s: f64,
    },
    /// Shut the core down, leave servo mode, end.
    Finish,
}

/// One task as the relay saw it run: every setpoint and measurement.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Executed {
    pub(crate) plan_id: u32,
    pub(crate) cube: u8,
    pub(crate) steps: u32,
    pub(crate) points: u32,
    pub(crate) digest: u64,
    pub(crate) duration_s: f64,
    pub(crate) measured: Vec<JointVector>,
    pub(crate) setpoints: Vec<JointVector>,
    /// Per core step: seconds since the plan was sent, the setpoint, the last measured joints.
    pub(crate) samples: Vec<(f64, JointVector, JointVector)>,
}

/// One task as executed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TaskExecution {
    /// Plan id.
    pub plan_id: u32,
    /// The cube.
    pub cube: u8,
    /// Core steps from acceptance to done.
    pub steps: u32,
    /// Trajectory points the core ran.
    pub points: u32,
    /// Largest distance of a measured joint vector from the certified path, radians.
    pub max_deviation_rad: f32,
    /// Largest distance of a setpoint from the certified path, radians.
    pub max_setpoint_deviation_rad: f32,
    /// The digest of the trajectory the core ran.
    pub digest: u64,
    /// The certified trajectory's digest (the plan's).
    pub certified_digest: u64,
    /// Wall-clock time from sending the plan to done, seconds.
    pub duration_s: f64,
    /// Every gripper command of the task and its outcome (times from sending the plan).
    pub gripper_events: Vec<GripperEvent>,
    /// Per core step: seconds since the plan was sent, the setpoint, the last measured joints
    /// (for recordings; not in the JSON).
    #[serde(skip)]
    pub samples: Vec<(f64, JointVector, JointVector)>,
    /// What the emulated cell's world saw of the task (none: no world).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world: Option<crate::cell_world::TaskWorld>,
}

/// What the relay measured over the whole run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RelayStats {
    /// Step messages answered.
    pub steps: u64,
    /// Time from sending a tick to the first core step that echoes it, microseconds
    /// (includes the wait for the core's next servo step).
    pub tick_to_step_us: Vec<f64>,
    /// Time to answer one step message (status read, `servo_j`, tick), microseconds.
    pub answer_us: Vec<f64>,
    /// The servo stream's timing as the controller last reported it (its
    /// late cycles; `None`: the controller does not report it).
    pub servo_timing: Option<ServoTiming>,
    /// How the arm stood when the run's end left servo mode (`None`: it
    /// did not end by `Finish`, or no measurement came).
    pub left_servo: Option<LeftServo>,
}

/// How the arm stood when servo mode was left at the run's end: the relay
/// holds the last setpoint in the stream until the measured joints come
/// within [`SETTLE_RAD`] of it, at most [`SETTLE_WITHIN`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LeftServo {
    /// Largest joint distance of the last measurement from the last setpoint, radians.
    pub error_rad: f32,
    /// Time from the shutdown's start to leaving servo mode, seconds.
    pub after_s: f64,
    /// True when the arm came within [`SETTLE_RAD`] before [`SETTLE_WITHIN`].
    pub settled: bool,
}

/// The arm has settled on its last setpoint when every measured joint is this
/// close to it, radians (0.03 degrees: at the Zu3's 0.5 m reach about 0.25
/// mm at the TCP, inside the cell's placing tolerance).
pub const SETTLE_RAD: f32 = 5e-4;

/// Longest the run's end holds the stream for the arm to settle (about 125
/// servo periods at 8 ms; a servo that tracks needs a few dozen).
pub const SETTLE_WITHIN: Duration = Duration::from_secs(1);

/// How the relay ended: the loop figures measured up to its end and the
/// error it ended on, if any (handed back as the thread's result, no shared slot).
#[derive(Debug)]
pub(crate) struct RelayEnd {
    pub(crate) stats: RelayStats,
    pub(crate) error: Option<RunError>,
}

/// The fewest core steps a plan's buffers are sized for at its start (16 s
/// at 8 ms); a plan that runs past its buffers grows them (every sample is
/// kept), which its estimate (`step_buffer`) makes rare.
pub(crate) const STEP_BUFFER_MIN: usize = 2048;
/// Most steps a plan's buffers are sized for at its start.
pub(crate) const STEP_BUFFER_MAX: usize = 1 << 16;

/// Ticks remembered for the tick-to-step latency (the core echoes a recent one).
const SENT_TICKS: usize = 64;

/// The relay's parts.
pub(crate) struct Relay {
    pub(crate) link: CoreLink,
    pub(crate) robot: Box<dyn ArmDriver>,
    pub(crate) gripper: GripperWorker,
    /// No step from the core for this long: the core is lost.
    pub(crate) core_timeout: Duration,
    /// The first step may take this long (process start).
    pub(crate) start_timeout: Duration,
    /// The core's servo period, seconds (sizes the step buffers).
    pub(crate) period_s: f64,
    /// The operator's stop, polled on every core step of a running task.
    pub(crate) stop: Option<Arc<StopHandle>>,
    /// Every core step of a running task, for a live view; never waited on
    /// (a full ring drops the step).
    pub(crate) live: Option<LiveTx>,
}

struct Running {
    id: u32,
    cube: u8,
    expected_digest: u64,
    measured: Vec<JointVector>,
    setpoints: Vec<JointVector>,
    samples: Vec<(f64, JointVector, JointVector)>,
    accepted: bool,
    steps: u32,
    sent: Instant,
}

struct Loop {
    robot_state: RobotState,
    gripper_requested: u16,
    last_step: Option<Instant>,
    started: Instant,
    sent: VecDeque<(u32, Instant)>,
    stats: RelayStats,
    /// The core has taken a robot state and runs its controller.
    core_ready: bool,
    /// The operator's stop was seen and sent to the core, for this plan.
    stop_sent_for: Option<u32>,
    /// The finger gap the gripper last reported, metres.
    opening_m: Option<f32>,
}

/// Steps a plan's buffers hold before its start: its expected steps and a
/// quarter more, within [`STEP_BUFFER_MIN`] and [`STEP_BUFFER_MAX`].
fn step_buffer(expected_s: f64, period_s: f64) -> usize {
    let steps = if expected_s.is_finite() && period_s > 0.0 {
        (expected_s / period_s * 1.25).ceil()
    } else {
        0.0
    };
    if steps >= STEP_BUFFER_MAX as f64 {
        STEP_BUFFER_MAX
    } else {
        (steps as usize).max(STEP_BUFFER_MIN)
    }
}

/// The largest joint distance between `a` and `b`, radians.
fn max_joint_distance_rad(a: &JointVector, b: &JointVector) -> f32 {
    a.rad.iter().zip(&b.rad).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

fn is_waiting(m: &CoreToHost) -> bool {
    m.kind == CoreToHostKind::Step as u16 && m.state == CoreState::Idle as u8 && m.code == 0 && m.message[0] != 0
}

impl Relay {
    /// Runs until `Finish` or the first error; every request gets one answer on `results`.
    pub(crate) fn run(
        mut self,
        requests: &Receiver<Request>,
        results: &Sender<Result<Executed, RunError>>,
    ) -> RelayEnd {
        let mut l = Loop {
            robot_state: RobotState {
                joints_rad: [0.0; 6],
                gripper_done_seq: 0,
                valid: 0,
                reserved: 0,
            },
            gripper_requested: 0,
            last_step: None,
            started: Instant::now(),
            sent: VecDeque::with_capacity(SENT_TICKS + 1),
            stats: RelayStats::default(),
            core_ready: false,
            stop_sent_for: None,
            opening_m: None,
        };
        let mut running: Option<Running> = None;
        loop {
            if running.is_none() && l.core_ready {
                match requests.try_recv() {
                    Ok(Request::Execute {
                        id,
                        plan,
                        snapshot,
                        sent,
                        expected_s,
                    }) => {
                        if let Err(e) = self.link.send_plan(id, &plan, &snapshot, l.robot_state) {
                            return self.fail(&mut l, e, results);
                        }
                        // every buffer a step writes is sized now, before the plan's first step
                        let n = step_buffer(expected_s, self.period_s);
                        l.stats.tick_to_step_us.reserve(n);
                        l.stats.answer_us.reserve(n);
                        running = Some(Running {
                            id,
                            cube: plan.cube_id,
                            expected_digest: plan.trajectory_digest,
                            measured: Vec::with_capacity(n),
                            setpoints: Vec::with_capacity(n),
                            samples: Vec::with_capacity(n),
                            accepted: false,
                            steps: 0,
                            sent,
                        });
                    }
                    Ok(Request::Finish) | Err(TryRecvError::Disconnected) => return self.finish(&mut l),
                    Err(TryRecvError::Empty) => {}
                }
            }
            match self.turn(&mut l, &mut running) {
                Ok(Some(done)) => {
                    running = None;
                    if results.send(Ok(done)).is_err() {
                        return self.finish(&mut l);
                    }
                }
                Ok(None) => {}
                Err(e) => return self.fail(&mut l, e, results),
            }
        }
    }

    /// Takes every waiting core message and answers the steps; a finished task when one finished.
    fn turn(&mut self, l: &mut Loop, running: &mut Option<Running>) -> Result<Option<Executed>, RunError> {
        let mut stepped = false;
        let mut finished = None;
        while let Some(m) = self.link.receive()? {
            let t = Instant::now();
            if m.version != PROTOCOL_VERSION {
                return Err(RunError::BadCoreMessage(format!(
                    "protocol version {} (this host speaks {PROTOCOL_VERSION})",
                    m.version
                )));
            }
            // the core's message, as text only on the paths that report it
            let text = || message_text(&m.message).to_string();
            match CoreToHostKind::from_wire(m.kind) {
                Some(CoreToHostKind::VersionRefused) => return Err(RunError::VersionRefused(text())),
                Some(CoreToHostKind::PlanRefused) => {
                    return Err(RunError::PlanRefused {
                        plan_id: m.plan_id,
                        code: m.code,
                        message: text(),
                    });
                }
                Some(CoreToHostKind::PlanAccepted) => {
                    if let Some(r) = running.as_mut().filter(|r| r.id == m.plan_id) {
                        r.accepted = true;
                    }
                }
                Some(CoreToHostKind::Goodbye) => {
                    return Err(RunError::CoreLost {
                        silent_ms: 0,
                        exit: Some(format!("twinarm-rt said goodbye: {}", text())),
                    });
                }
                Some(CoreToHostKind::Step) => {
                    l.last_step = Some(t);
                    stepped = true;
                    while l
                        .sent
                        .front()
                        .is_some_and(|(s, _)| s.wrapping_sub(m.host_seq_echo) as i32 <= 0)
                    {
                        if let Some((s, at)) = l.sent.pop_front()
                            && s == m.host_seq_echo
                        {
                            l.stats.tick_to_step_us.push(t.duration_since(at).as_secs_f64() * 1e6);
                        }
                    }
                    if is_waiting(&m) {
                        continue;
                    }
                    l.core_ready = true;
                    let state = CoreState::from_wire(m.state)
                        .ok_or_else(|| RunError::BadCoreMessage(format!("unknown state {}", m.state)))?;
                    let setpoint = JointVector::from_rad(m.setpoint_rad);
                    if !setpoint.is_finite() {
                        return Err(RunError::BadCoreMessage("a setpoint that is not finite".into()));
                    }
                    self.robot.servo(&setpoint)?;
                    if m.gripper_seq != l.gripper_requested {
                        let command = if m.gripper == 1 {
                            GripperCommand::Close
                        } else {
                            GripperCommand::Open
                        };
                        self.gripper.command(m.gripper_seq, command)?;
                        l.gripper_requested = m.gripper_seq;
                    }
                    if let Some(r) = running.as_mut().filter(|r| r.id == m.plan_id && r.accepted) {
                        r.steps += 1;
                        r.setpoints.push(setpoint);
                        if l.robot_state.valid == 1 {
                            r.measured.push(JointVector::from_rad(l.robot_state.joints_rad));
                        }
                        r.samples.push((
                            r.sent.elapsed().as_secs_f64(),
                            setpoint,
                            JointVector::from_rad(l.robot_state.joints_rad),
                        ));
                        if let Some(live) = self.live.as_mut() {
                            let _ = live.push(LiveStep {
                                plan_id: r.id,
                                t_s: r.sent.elapsed().as_secs_f64(),
                                setpoint,
                                measured: JointVector::from_rad(l.robot_state.joints_rad),
                                state,
                                points_done: m.points_done,
                                points_total: m.points_total,
                                segment: m.segment,
                                gripper: if m.gripper == 1 {
                                    GripperCommand::Close
                                } else {
                                    GripperCommand::Open
                                },
                                opening_m: l.opening_m,
                            });
                        }
                        match state {
                            CoreState::Faulted | CoreState::Stopping if l.stop_sent_for == Some(r.id) => {
                                return Err(RunError::OperatorStop { plan_id: r.id });
                            }
                            CoreState::Faulted | CoreState::Stopping => {
                                return Err(RunError::CoreFault {
                                    plan_id: m.plan_id,
                                    code: m.code,
                                    message: text(),
                                });
                            }
                            CoreState::Done if m.points_total > 0 => {
                                if m.digest != r.expected_digest {
                                    return Err(RunError::DigestMismatch {
                                        plan_id: r.id,
                                        expected: r.expected_digest,
                                        got: m.digest,
                                    });
                                }
                                finished = Some(Executed {
                                    plan_id: r.id,
                                    cube: r.cube,
                                    steps: r.steps,
                                    points: m.points_done,
                                    digest: m.digest,
                                    duration_s: r.sent.elapsed().as_secs_f64(),
                                    measured: core::mem::take(&mut r.measured),
                                    setpoints: core::mem::take(&mut r.setpoints),
                                    samples: core::mem::take(&mut r.samples),
                                });
                                *running = None;
                            }
                            _ => {}
                        }
                    } else if state == CoreState::Faulted {
                        return Err(RunError::CoreFault {
                            plan_id: m.plan_id,
                            code: m.code,
                            message: text(),
                        });
                    }
                }
                None => return Err(RunError::BadCoreMessage(format!("unknown kind {}", m.kind))),
            }
        }
        if let Some(r) = self.gripper.poll() {
            let done = r?;
            l.robot_state.gripper_done_seq = done.seq;
            l.opening_m = Some(done.status.opening_m);
        }
        if stepped {
            let t = Instant::now();
            let measured = self.robot.measured();
            if let Some(t) = self.robot.servo_timing() {
                l.stats.servo_timing = Some(t);
            }
            let q = measured?;
            l.robot_state.joints_rad = q.rad;
            l.robot_state.valid = 1;
            // the operator's stop, once per plan, on the first step after it arrived
            let mut command = HostCommand::None;
            if let (Some(r), Some(stop)) = (running.as_ref(), &self.stop)
                && l.stop_sent_for != Some(r.id)
                && stop.requested()
            {
                l.stop_sent_for = Some(r.id);
                command = HostCommand::Stop;
            }
            let seq = self.link.tick(l.robot_state, command)?;
            l.sent.push_back((seq, Instant::now()));
            if l.sent.len() > SENT_TICKS {
                l.sent.pop_front();
            }
            l.stats.steps += 1;
            l.stats.answer_us.push(t.elapsed().as_secs_f64() * 1e6);
        } else {
            let silent = l.last_step.map_or(l.started.elapsed(), |t| t.elapsed());
            let limit = if l.last_step.is_some() {
                self.core_timeout
            } else {
                self.start_timeout
            };
            if silent > limit {
                return Err(RunError::CoreLost {
                    silent_ms: silent.as_millis() as u64,
                    exit: None,
                });
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        Ok(finished)
    }

    /// Controlled stop after `error`, which is then reported (to the waiting request, and returned).
    fn fail(mut self, l: &mut Loop, error: RunError, results: &Sender<Result<Executed, RunError>>) -> RelayEnd {
        let core_alive = !matches!(error, RunError::CoreLost { .. } | RunError::Ipc { .. });
        let robot_alive = !matches!(
            error,
            RunError::Robot { .. }
                | RunError::StatusStream(_)
                | RunError::RobotStopped(_)
                | RunError::ServoStreamStopped { .. }
        );
        if core_alive {
            // the core decelerates along its path; the robot follows its setpoints until it stands
            let t0 = Instant::now();
            let mut standing = 0;
            while t0.elapsed() < Duration::from_secs(2) && standing < 3 {
                let mut stepped = false;
                while let Ok(Some(m)) = self.link.receive() {
                    if m.kind != CoreToHostKind::Step as u16 || is_waiting(&m) {
                        continue;
                    }
                    stepped = true;
                    if robot_alive {
                        let _ = self.robot.servo(&JointVector::from_rad(m.setpoint_rad));
                    }
                    if matches!(
                        CoreState::from_wire(m.state),
                        Some(CoreState::Faulted | CoreState::Idle | CoreState::Done)
                    ) {
                        standing += 1;
                    }
                }
                if stepped {
                    if let Ok(q) = self.robot.measured() {
                        l.robot_state.joints_rad = q.rad;
                    }
                    let _ = self.link.tick(l.robot_state, HostCommand::Stop);
                } else {
                    std::thread::sleep(Duration::from_micros(200));
                }
            }
        }
        if core_alive {
            // then end the core, so it leaves nothing behind
            let t0 = Instant::now();
            let mut said = false;
            'ending: while t0.elapsed() < Duration::from_secs(2) {
                let mut stepped = false;
                while let Ok(Some(m)) = self.link.receive() {
                    if m.kind == CoreToHostKind::Goodbye as u16 {
                        break 'ending;
                    }
                    stepped |= m.kind == CoreToHostKind::Step as u16;
                }
                if stepped {
                    let command = if said { HostCommand::None } else { HostCommand::Shutdown };
                    let _ = self.link.tick(l.robot_state, command);
                    said = true;
                } else {
                    std::thread::sleep(Duration::from_micros(200));
                }
            }
        }
        if let Some(t) = self.robot.servo_timing() {
            l.stats.servo_timing = Some(t);
        }
        let stop = self.robot.stop();
        let error = match stop {
            Err(e) if robot_alive => RunError::RobotStopped(format!("{error}; and the controlled stop failed: {e}")),
            _ => error,
        };
        // the executor takes the error itself, and the loop figures measured up to it, from the thread's result
        let _ = results.send(Err(RunError::RelayGone(error.to_string())));
        RelayEnd {
            stats: core::mem::take(&mut l.stats),
            error: Some(error),
        }
    }

    /// Shuts the core down (it stops the arm first), then leaves servo mode.
    fn finish(mut self, l: &mut Loop) -> RelayEnd {
        let error = self.shut_down(l).err();
        RelayEnd {
            stats: core::mem::take(&mut l.stats),
            error,
        }
    }

    fn shut_down(&mut self, l: &mut Loop) -> Result<(), RunError> {
        let t0 = Instant::now();
        let mut said = false;
        let mut goodbye = false;
        // the last setpoint and how far the arm last measured from it
        let mut last: Option<(JointVector, f32)> = None;
        let mut settled = false;
        while t0.elapsed() < Duration::from_secs(5) && !goodbye {
            let mut stepped = false;
            while let Ok(Some(m)) = self.link.receive() {
                if m.kind == CoreToHostKind::Goodbye as u16 {
                    goodbye = true;
                } else if m.kind == CoreToHostKind::Step as u16 && !is_waiting(&m) {
                    stepped = true;
                    let q = JointVector::from_rad(m.setpoint_rad);
                    self.robot.servo(&q)?;
                    last = Some((q, last.map_or(f32::INFINITY, |(_, e)| e)));
                } else if m.kind == CoreToHostKind::Step as u16 {
                    stepped = true;
                }
            }
            if stepped && !goodbye {
                if let Ok(q) = self.robot.measured() {
                    l.robot_state.joints_rad = q.rad;
                    if let Some((setpoint, error_rad)) = last.as_mut() {
                        *error_rad = max_joint_distance_rad(&q, setpoint);
                    }
                }
                // the core holds its last setpoint while the arm settles on it, then is told to end
                settled = settled || last.is_some_and(|(_, e)| e <= SETTLE_RAD);
                let end = settled || t0.elapsed() >= SETTLE_WITHIN || !l.core_ready;
                let command = if end && !said {
                    said = true;
                    HostCommand::Shutdown
                } else {
                    HostCommand::None
                };
                self.link.tick(l.robot_state, command)?;
            } else {
                std::thread::sleep(Duration::from_micros(200));
            }
        }
        if let Some((_, error_rad)) = last {
            l.stats.left_servo = Some(LeftServo {
                error_rad,
                after_s: t0.elapsed().as_secs_f64(),
                settled,
            });
        }
        if let Some(t) = self.robot.servo_timing() {
            l.stats.servo_timing = Some(t);
        }
        self.robot.stop()?;
        if !goodbye {
            return Err(RunError::CoreLost {
                silent_ms: t0.elapsed().as_millis() as u64,
                exit: Some("no goodbye after the shutdown command".into()),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plans_buffers_hold_its_expected_steps_and_a_quarter_within_the_bounds() {
        assert_eq!(step_buffer(100.0, 0.008), 15_625);
        assert_eq!(step_buffer(1.0, 0.008), STEP_BUFFER_MIN);
        assert_eq!(step_buffer(1e9, 0.008), STEP_BUFFER_MAX);
        assert_eq!(step_buffer(f64::NAN, 0.008), STEP_BUFFER_MIN);
        assert_eq!(step_buffer(10.0, 0.0), STEP_BUFFER_MIN);
    }
}
