//! Executing a certified plan on the robot: `rt_core::Controller` stepped at
//! the servo period in a host thread, each setpoint sent with `servo_j`
//! through the JAKA client, the measured joints read back every step.
//!
//! The UI has no gripper link: gripper commands are simulated (the fingers
//! take [`ExecConfig::gripper_time_s`] to move) and reported as such.

use core::time::Duration;
use std::time::Instant;

use twinarm_rt_core::{Command, Controller, ControllerConfig, State, StepInput};
use twinarm_shared::{GripperCommand, JointVector, Plan, RobotModel, SceneSnapshot};

use super::robot_link::RobotLink;
use super::stop::StopHandle;
use crate::record::{ExecutedSample, GripperEvent, RecordedFault};

/// Settings of an execution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExecConfig {
    /// Servo period, seconds (the JAKA servo tick is 8 ms).
    pub period_s: f32,
    /// Fraction of the joint velocity limits the motion plans with.
    pub velocity_scale: f32,
    /// How long the simulated gripper takes per command, seconds.
    pub gripper_time_s: f64,
    /// Finger gap when open (the approach opening), metres.
    pub open_m: f32,
    /// Finger gap when closed on a cube, metres.
    pub closed_m: f32,
    /// After the plan is done, wait until every joint is this close to the last setpoint, radians.
    pub settle_rad: f32,
    /// Longest execution, seconds.
    pub max_s: f64,
}

impl Default for ExecConfig {
    fn default() -> Self {
        Self {
            period_s: 0.008,
            velocity_scale: 0.3,
            gripper_time_s: 0.3,
            open_m: 0.045,
            closed_m: 0.03,
            settle_rad: 1e-4,
            max_s: 120.0,
        }
    }
}

/// One step as the page sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveState {
    /// Seconds since the execution started.
    pub t_s: f64,
    /// Measured joints.
    pub measured: JointVector,
    /// The setpoint sent.
    pub setpoint: JointVector,
    /// The controller's state.
    pub state: State,
    /// Trajectory points done.
    pub points_done: u32,
    /// Trajectory points of the plan.
    pub points_total: u32,
    /// The segment being executed.
    pub segment: u16,
    /// The gripper command in force.
    pub gripper: GripperCommand,
    /// The finger gap shown, metres.
    pub opening_m: f32,
}

/// What to execute.
#[derive(Clone, Copy, Debug)]
pub struct Job<'a> {
    /// The certified plan.
    pub plan: &'a Plan,
    /// Its trajectory's last point (to measure the end error against).
    pub last_point: &'a JointVector,
    /// The scene snapshot the controller loads with the plan.
    pub snapshot: &'a SceneSnapshot,
}

/// How an execution went.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExecOutcome {
    /// Every step.
    pub samples: Vec<ExecutedSample>,
    /// Gripper commands.
    pub gripper: Vec<GripperEvent>,
    /// Faults.
    pub faults: Vec<RecordedFault>,
    /// The plan ran to its end.
    pub completed: bool,
    /// Largest measured-vs-setpoint distance of a joint, radians.
    pub max_following_error_rad: f32,
    /// Largest distance of a joint at the end from the plan's last point, radians.
    pub end_error_rad: Option<f32>,
    /// Steps that started later than a whole period after their deadline.
    pub overruns: u32,
}

fn max_diff(a: &JointVector, b: &JointVector) -> f32 {
    a.rad
        .iter()
        .zip(b.rad.iter())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Runs `plan` on `link`'s robot; `stop` asks for a controlled stop;
/// `on_state` sees every step. Never panics; link errors end the motion
/// (the client's watchdog stops a servo stream that goes silent) and are
/// reported as faults.
pub fn execute(
    link: &RobotLink,
    model: &RobotModel,
    job: &Job<'_>,
    cfg: &ExecConfig,
    stop: &StopHandle,
    mut on_state: impl FnMut(&LiveState),
) -> ExecOutcome {
    let Job {
        plan,
        last_point,
        snapshot,
    } = *job;
    let mut out = ExecOutcome::default();
    let t0 = Instant::now();
    let fault = |out: &mut ExecOutcome, what: String| {
        out.faults.push(RecordedFault {
            t_s: t0.elapsed().as_secs_f64(),
            fault: what,
        })
    };
    let client = link.client();
    let prepared = (|| -> Result<JointVector, String> {
        let s = client.state().map_err(|e| e.to_string())?;
        if !s.powered_on {
            client.power_on().map_err(|e| e.to_string())?;
        }
        if !s.enabled {
            client.enable().map_err(|e| e.to_string())?;
        }
        client.joints().map_err(|e| e.to_string())
    })();
    let measured0 = match prepared {
        Ok(q) => q,
        Err(e) => {
            fault(&mut out, format!("robot link: {e}"));
            return out;
        }
    };
    let config = ControllerConfig {
        velocity_scale: cfg.velocity_scale,
        period_s: cfg.period_s,
        ..ControllerConfig::default()
    };
    let mut ctrl = match Controller::new(model, config, [None; 3], measured0) {
        Ok(c) => c,
        Err(e) => {
            fault(&mut out, e.to_string());
            return out;
        }
    };
    if let Err(e) = ctrl.load(plan, snapshot) {
        fault(&mut out, format!("the controller refused the plan: {e}"));
        return out;
    }
    if let Err(e) = client.enter_servo() {
        fault(&mut out, format!("robot link: cannot enter servo mode: {e}"));
        return out;
    }
    let period = Duration::from_secs_f32(cfg.period_s);
    let mut deadline = Instant::now();
    let mut heartbeat = 0_u32;
    let mut gripper_seq = 0_u16;
    let mut gripper_done_seq = 0_u16;
    let mut gripper_since = t0;
    let mut opening_from = cfg.open_m;
    let mut opening_to = cfg.open_m;
    let mut measured = measured0;
    let mut previous = measured0;
    let mut stop_sent = false;
    let mut done_at: Option<Instant> = None;
    let max_steps = (cfg.max_s / f64::from(cfg.period_s)) as u64;
    for step in 0..max_steps {
        if step > 0 {
            match client.joints() {
                Ok(q) => measured = q,
                Err(e) => {
                    fault(&mut out, format!("robot link: cannot read the joints: {e}"));
                    break;
                }
            }
        }
        heartbeat = heartbeat.wrapping_add(1);
        let command = if stop.requested() && !stop_sent {
            stop_sent = true;
            Command::Stop
        } else {
            Command::None
        };
        let o = ctrl.step(&StepInput {
            measured,
            heartbeat,
            period_s: cfg.period_s,
            gripper_done_seq,
            command,
        });
        let t_s = t0.elapsed().as_secs_f64();
        // the simulated gripper
        if o.gripper_seq != gripper_seq {
            gripper_seq = o.gripper_seq;
            gripper_since = Instant::now();
            opening_from = opening_to;
            opening_to = match o.gripper {
                GripperCommand::Open => cfg.open_m,
                GripperCommand::Close => cfg.closed_m,
            };
            out.gripper.push(GripperEvent {
                t_s,
                command: o.gripper,
                done_t_s: None,
                opening_m: None,
                object_held: None,
                fault: None,
            });
        }
        let since = gripper_since.elapsed().as_secs_f64();
        if gripper_done_seq != gripper_seq && since >= cfg.gripper_time_s {
            gripper_done_seq = gripper_seq;
            if let Some(e) = out.gripper.last_mut() {
                // the simulated fingers end where they were sent (nothing is sensed)
                e.done_t_s = Some(t_s);
                e.opening_m = Some(opening_to);
            }
        }
        let u = if cfg.gripper_time_s > 0.0 {
            (since / cfg.gripper_time_s).min(1.0) as f32
        } else {
            1.0
        };
        if let Err(e) = client.servo_j(&o.setpoint) {
            fault(&mut out, format!("robot link: servo_j refused: {e}"));
            break;
        }
        out.max_following_error_rad = out.max_following_error_rad.max(max_diff(&measured, &previous));
        previous = o.setpoint;
        out.samples.push(ExecutedSample {
            t_s,
            setpoint: o.setpoint.rad,
            measured: measured.rad,
        });
        on_state(&LiveState {
            t_s,
            measured,
            setpoint: o.setpoint,
            state: o.status.state,
            points_done: o.status.points_done,
            points_total: o.status.points_total,
            segment: o.status.segment,
            gripper: o.gripper,
            opening_m: opening_from + (opening_to - opening_from) * u,
        });
        match o.status.state {
            State::Done => {
                let at = *done_at.get_or_insert_with(Instant::now);
                // let the servo settle on the last setpoint (bounded)
                if max_diff(&measured, &o.setpoint) <= cfg.settle_rad || at.elapsed() > Duration::from_millis(500) {
                    out.completed = true;
                    out.end_error_rad = Some(max_diff(&measured, last_point));
                    break;
                }
            }
            State::Faulted => {
                let f = o.status.fault.map_or_else(|| "stopped".to_string(), |f| f.to_string());
                fault(&mut out, format!("controller: {f}"));
                break;
            }
            _ => {}
        }
        deadline += period;
        let now = Instant::now();
        if now < deadline {
            std::thread::sleep(deadline - now);
        } else if now - deadline > period {
            out.overruns += 1;
            deadline = now;
        }
    }
    if !out.completed && out.faults.is_empty() {
        fault(&mut out, format!("the motion did not end within {} s", cfg.max_s));
    }
    if let Err(e) = client.leave_servo() {
        fault(&mut out, format!("robot link: cannot leave servo mode: {e}"));
    }
    out
}
