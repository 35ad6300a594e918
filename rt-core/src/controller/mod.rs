//! The fixed-step controller (docs/design.md, "One controller, two clocks"): the
//! same code plans in the host against the twin and executes in `twinarm-rt`
//! at the servo period.
//!
//! A plan's path (its trajectory points, [`path`]) is generated from the plan,
//! the scene snapshot and the policies alone; the controller moves the
//! setpoint along the straight joint-space lines between the points, each line
//! time-parameterised rest to rest within the velocity and acceleration
//! limits ([`profile`]), and guards every setpoint ([`limits`]). Before it
//! moves, it regenerates the whole path at a bounded cost per step and
//! refuses a plan whose digest differs; while it moves, it compares the
//! executed path's digest with the verified one at every segment end. A fault
//! (lost heartbeat, following error, gripper timeout, digest divergence, a
//! stop request) decelerates the arm to a stop along its line within
//! [`Controller::stop_bound_steps`] steps and latches until cleared.
//!
//! `step` allocates nothing, never panics, does no I/O, and its work is
//! bounded (at most `lookahead_units_per_step + cost::MAX` units of path
//! generation, [`path::cost`], or `verify_units_per_step + cost::MAX` while
//! verifying, plus a fixed amount).

// joint-indexed loops over several arrays at once read best as index loops
#![allow(clippy::needless_range_loop)]

mod fault;
mod limits;
mod lookahead;
mod offline;
pub mod path;
mod profile;
mod watchdog;

pub use fault::{Fault, LoadError};
pub use offline::{PathSummary, certify};
pub use path::{PathGenerator, PathItem, Policies};
pub use profile::stop_bound_steps;

use twinarm_shared::{
    GripperCommand, JOINT_COUNT, JointVector, MAX_SEGMENTS, ModelError, MotionLimits, MotionLimitsError, Plan,
    RobotModel, SceneSnapshot, Segment, TrajectoryDigest,
};

use crate::ik::{IkConfig, IkSolver};
use crate::kinematics::Chain;
use limits::SetpointGuard;
use lookahead::Lookahead;
use profile::LineProfile;
use watchdog::Watchdog;

/// Shortest servo period accepted, seconds.
pub const MIN_PERIOD_S: f32 = 0.0005;
/// Longest servo period accepted, seconds.
pub const MAX_PERIOD_S: f32 = 0.1;
/// Most items (points of no length, gripper commands, segment ends) taken per step.
const ITEMS_PER_STEP: usize = 8;
/// Consecutive points whose directions differ by less than this (max-norm of
/// the unit-max-norm directions) run as one line.
const COLLINEAR: f32 = 1e-5;

/// Settings of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// The arm's velocity and acceleration limits.
    pub limits: MotionLimits,
    /// Fraction of the velocity limits the motion plans with, (0, 1].
    pub velocity_scale: f32,
    /// Fraction of the acceleration limits the motion plans with, (0, 1].
    pub acceleration_scale: f32,
    /// Largest distance of a measured joint from the last setpoint, radians.
    pub following_error_rad: f32,
    /// Steps without a new host heartbeat before the watchdog trips.
    pub watchdog_steps: u32,
    /// Consecutive steps without a fresh measurement, while a plan runs,
    /// beyond which the controller faults ([`Fault::MeasurementStale`]): the
    /// following-error check is blind on those steps.
    pub stale_measurement_steps: u32,
    /// Steps the gripper may take to report a command done.
    pub gripper_timeout_steps: u32,
    /// Largest distance of the plan's start from the arm, radians.
    pub start_tolerance_rad: f32,
    /// The CCD solver of Cartesian segments (its `sweeps_per_step` is one step's budget).
    pub ik: IkConfig,
    /// Path generation budget per step while running ([`path::cost`] units).
    pub lookahead_units_per_step: u32,
    /// Path generation budget per step while verifying a plan.
    pub verify_units_per_step: u32,
    /// The servo period [`Controller::run_to_end`] simulates, seconds.
    pub period_s: f32,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            limits: twinarm_shared::JAKA_ZU3_MOTION_LIMITS,
            velocity_scale: 0.5,
            acceleration_scale: 1.0,
            following_error_rad: 0.05,
            watchdog_steps: 25,
            // 12 steps of 8 ms: 96 ms blind, the JAKA emulator's bound on late
            // cycles too; below the heartbeat watchdog's 25
            stale_measurement_steps: 12,
            gripper_timeout_steps: 500,
            start_tolerance_rad: 1e-3,
            ik: IkConfig {
                sweeps_per_step: 1,
                ..IkConfig::default()
            },
            lookahead_units_per_step: 16,
            verify_units_per_step: 64,
            period_s: 0.008,
        }
    }
}

/// Why a controller could not be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ConfigError {
    /// The robot model was refused.
    Model(ModelError),
    /// The motion limits were refused.
    Limits(MotionLimitsError),
    /// A scale, bound or budget is zero, negative or not finite.
    Setting(&'static str),
    /// The initial joints are not finite or outside the limits.
    InitialOutsideLimits,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Model(e) => write!(f, "controller: robot model: {e}"),
            Self::Limits(e) => write!(f, "controller: motion limits: {e}"),
            Self::Setting(name) => write!(f, "controller: setting {name} must be positive and finite"),
            Self::InitialOutsideLimits => write!(f, "controller: initial joints outside the limits"),
        }
    }
}

impl core::error::Error for ConfigError {}

/// A request from the host, taken with a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum Command {
    /// Nothing.
    #[default]
    None = 0,
    /// Stop (a fault: decelerate, latch).
    Stop = 1,
    /// Clear a latched fault once stopped: the measured joints become the setpoint.
    Clear = 2,
}

/// What one step sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInput {
    /// The measured joints that arrived for this step; `None` when no fresh
    /// measurement came (the host answered late): nothing is checked then,
    /// and the step is counted ([`Controller::stale_measurements`]).
    pub measured: Option<JointVector>,
    /// The host's heartbeat counter (any change counts as a beat).
    pub heartbeat: u32,
    /// The servo period, seconds.
    pub period_s: f32,
    /// The sequence number of the last gripper command the gripper finished.
    pub gripper_done_seq: u16,
    /// The host's request.
    pub command: Command,
}

/// The controller's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum State {
    /// No plan, standing still.
    Idle = 0,
    /// Regenerating a loaded plan's path to check its digest, standing still.
    Verifying = 1,
    /// Executing a plan.
    Running = 2,
    /// The plan is complete, standing still.
    Done = 3,
    /// A fault: decelerating to a stop.
    Stopping = 4,
    /// A fault is latched, standing still.
    Faulted = 5,
}

/// Where the controller stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Status {
    /// The state.
    pub state: State,
    /// The segment being executed (the plan's length once done).
    pub segment: u16,
    /// Trajectory points executed.
    pub points_done: u32,
    /// Trajectory points of the plan (known once verified; 0 before).
    pub points_total: u32,
    /// The latched fault.
    pub fault: Option<Fault>,
}

/// What one step emits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// The joint setpoint, within every limit.
    pub setpoint: JointVector,
    /// The gripper command in force.
    pub gripper: GripperCommand,
    /// Its sequence number (changes with every new command).
    pub gripper_seq: u16,
    /// Where the controller stands.
    pub status: Status,
    /// Digest of the trajectory points executed so far.
    pub digest: u64,
}

/// Progress of a gripper command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct GripperWait {
    segment: u16,
    steps: u32,
}

/// The fixed-step controller. `'p` is the lifetime of the policies.
#[derive(Clone, Debug)]
pub struct Controller<'p> {
    solver: IkSolver,
    config: ControllerConfig,
    limits: MotionLimits,
    policies: Policies<'p>,
    plan: Plan,
    snapshot: SceneSnapshot,
    state: State,
    fault: Option<Fault>,
    exec: PathGenerator,
    exec_failed: Option<Fault>,
    verify: PathGenerator,
    verified: TrajectoryDigest,
    checkpoints: [u64; MAX_SEGMENTS],
    executed: TrajectoryDigest,
    queue: Lookahead,
    line: LineProfile,
    guard: SetpointGuard,
    gripper: GripperCommand,
    gripper_closed: bool,
    gripper_seq: u16,
    gripper_wait: Option<GripperWait>,
    watchdog: Watchdog,
    period_s: f32,
    segment: u16,
    stale: StaleMeasurements,
    /// The setpoints of the last [`RECENT`] steps (a ring; `recent_at` is the newest).
    recent: [JointVector; RECENT],
    recent_at: usize,
    /// Steps back along `recent` a measurement may be behind: one more per
    /// step that had no fresh measurement, one less per step that had one.
    behind_steps: u32,
}

/// Setpoints kept for the following-error check after steps without a fresh measurement.
const RECENT: usize = 16;

/// Steps that had no fresh measurement while the arm moved (verifying,
/// running or stopping a plan).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StaleMeasurements {
    /// All such steps.
    pub steps: u64,
    /// The longest run of consecutive ones.
    pub max_consecutive: u32,
    /// The current run.
    pub consecutive: u32,
}

fn positive(v: f32, name: &'static str) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Setting(name))
    }
}

fn empty_plan(start: JointVector) -> Plan {
    Plan {
        cube_id: 0,
        start,
        segments: heapless::Vec::new(),
        trajectory_digest: TrajectoryDigest::new().value(),
    }
}

impl<'p> Controller<'p> {
    /// A controller for `model` with `config` and `policies`, the arm standing at `initial`.
    pub fn new(
        model: &RobotModel,
        config: ControllerConfig,
        policies: Policies<'p>,
        initial: JointVector,
    ) -> Result<Self, ConfigError> {
        let chain = Chain::new(model).map_err(ConfigError::Model)?;
        config.limits.validate().map_err(ConfigError::Limits)?;
        positive(config.velocity_scale, "velocity_scale")?;
        positive(config.acceleration_scale, "acceleration_scale")?;
        positive(config.following_error_rad, "following_error_rad")?;
        positive(config.start_tolerance_rad, "start_tolerance_rad")?;
        positive(config.period_s, "period_s")?;
        if config.watchdog_steps == 0 || config.gripper_timeout_steps == 0 || config.stale_measurement_steps == 0 {
            return Err(ConfigError::Setting(
                "watchdog_steps / gripper_timeout_steps / stale_measurement_steps",
            ));
        }
        if config.lookahead_units_per_step == 0 || config.verify_units_per_step == 0 {
            return Err(ConfigError::Setting("lookahead_units_per_step / verify_units_per_step"));
        }
        if !chain.within_limits(&initial) {
            return Err(ConfigError::InitialOutsideLimits);
        }
        // a little under the limits: the guard's slack is for rounding, not for the plan
        let limits = config
            .limits
            .scaled(config.velocity_scale, config.acceleration_scale)
            .scaled(0.99, 0.99);
        let plan = empty_plan(initial);
        Ok(Self {
            solver: IkSolver::new(chain, config.ik),
            config,
            limits,
            policies,
            exec: PathGenerator::new(&plan, false),
            exec_failed: None,
            verify: PathGenerator::new(&plan, false),
            plan,
            snapshot: SceneSnapshot::EMPTY,
            state: State::Idle,
            fault: None,
            verified: TrajectoryDigest::new(),
            checkpoints: [0; MAX_SEGMENTS],
            executed: TrajectoryDigest::new(),
            queue: Lookahead::new(),
            line: LineProfile::at_rest(initial),
            guard: SetpointGuard::at_rest(initial),
            gripper: GripperCommand::Open,
            gripper_closed: false,
            gripper_seq: 0,
            gripper_wait: None,
            watchdog: Watchdog::new(config.watchdog_steps),
            period_s: config.period_s,
            segment: 0,
            stale: StaleMeasurements {
                steps: 0,
                max_consecutive: 0,
                consecutive: 0,
            },
            recent: [initial; RECENT],
            recent_at: 0,
            behind_steps: 0,
        })
    }

    /// The steps that had no fresh measurement while the arm moved.
    pub fn stale_measurements(&self) -> StaleMeasurements {
        self.stale
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The limits the motion is planned with (scaled, a hair under the configured ones).
    pub fn planning_limits(&self) -> &MotionLimits {
        &self.limits
    }

    /// The IK solver (and through it the chain).
    pub fn solver(&self) -> &IkSolver {
        &self.solver
    }

    /// The policies.
    pub fn policies(&self) -> &Policies<'p> {
        &self.policies
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The latched fault.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// The last setpoint emitted.
    pub fn setpoint(&self) -> &JointVector {
        self.guard.last()
    }

    /// Most steps a fault stop takes at the configured limits and `period_s`.
    pub fn stop_bound_steps(&self, period_s: f32) -> u32 {
        stop_bound_steps(&self.limits, period_s)
    }

    /// Sets the gripper state the next plan starts with (closed: a cube is
    /// held), while no plan runs. Returns false (and changes nothing) otherwise.
    pub fn set_gripper_closed(&mut self, closed: bool) -> bool {
        if !matches!(self.state, State::Idle | State::Done) {
            return false;
        }
        self.gripper_closed = closed;
        self.gripper = if closed {
            GripperCommand::Close
        } else {
            GripperCommand::Open
        };
        true
    }

    /// Puts the arm at `q` (the robot's joints at start-up), while no plan
    /// runs and no fault is latched. Returns false (and changes nothing) otherwise.
    pub fn reset_to(&mut self, q: &JointVector) -> bool {
        if !matches!(self.state, State::Idle | State::Done) || !self.solver.chain().within_limits(q) {
            return false;
        }
        self.guard.reset(*q);
        self.line = LineProfile::at_rest(*q);
        true
    }

    /// Validates `plan` and starts it: the controller first regenerates its
    /// path (standing still) and only moves once the digest matches.
    pub fn load(&mut self, plan: &Plan, snapshot: &SceneSnapshot) -> Result<(), LoadError> {
        if !matches!(self.state, State::Idle | State::Done) {
            return Err(LoadError::Busy);
        }
        self.validate(plan)?;
        self.plan.clone_from(plan);
        self.snapshot = *snapshot;
        self.exec = PathGenerator::new(&self.plan, self.gripper_closed);
        self.exec_failed = None;
        self.verify = self.exec;
        self.verified = TrajectoryDigest::new();
        self.executed = TrajectoryDigest::new();
        self.checkpoints = [0; MAX_SEGMENTS];
        self.queue.clear();
        self.line = LineProfile::at_rest(*self.guard.last());
        self.gripper_wait = None;
        self.segment = 0;
        self.state = State::Verifying;
        Ok(())
    }

    fn validate(&self, plan: &Plan) -> Result<(), LoadError> {
        let chain = self.solver.chain();
        if plan.segments.is_empty() {
            return Err(LoadError::Empty);
        }
        if !chain.within_limits(&plan.start) {
            return Err(LoadError::StartOutsideLimits);
        }
        let here = self.guard.last();
        for j in 0..JOINT_COUNT {
            if (plan.start.rad[j] - here.rad[j]).abs() > self.config.start_tolerance_rad {
                return Err(LoadError::StartMismatch(j as u8));
            }
        }
        for (i, s) in plan.segments.iter().enumerate() {
            let i = i as u16;
            match &s.segment {
                Segment::Joint { waypoints } => {
                    if waypoints.is_empty() {
                        return Err(LoadError::EmptyJointSegment(i));
                    }
                    for (w, q) in waypoints.iter().enumerate() {
                        if !chain.within_limits(q) {
                            return Err(LoadError::WaypointOutsideLimits {
                                segment: i,
                                waypoint: w as u16,
                            });
                        }
                    }
                }
                Segment::Gripper { .. } => {}
                Segment::Cartesian {
                    position_m,
                    yaw_rad,
                    max_steps,
                } => {
                    if !position_m.iter().all(|v| v.is_finite()) || !yaw_rad.is_finite() || *max_steps == 0 {
                        return Err(LoadError::BadCartesian(i));
                    }
                }
                Segment::Policy(p) => {
                    let ok = p.goal_m.iter().all(|v| v.is_finite())
                        && p.goal_joints_rad.iter().all(|v| v.is_finite())
                        && p.tolerance_m.is_finite()
                        && p.tolerance_m >= 0.0
                        && p.max_steps > 0;
                    if !ok {
                        return Err(LoadError::BadPolicySegment(i));
                    }
                    if self.policies[p.curriculum.index()].is_none() {
                        return Err(LoadError::PolicyMissing(i));
                    }
                }
            }
        }
        Ok(())
    }

    /// One servo step.
    pub fn step(&mut self, input: &StepInput) -> StepOutput {
        let moving = matches!(self.state, State::Verifying | State::Running | State::Stopping);
        let period_ok = input.period_s.is_finite() && (MIN_PERIOD_S..=MAX_PERIOD_S).contains(&input.period_s);
        if !moving && period_ok {
            self.period_s = input.period_s;
        }
        let lost = self.watchdog.observe(input.heartbeat);
        if matches!(self.state, State::Idle | State::Done) {
            self.watchdog.rearm(input.heartbeat);
        }
        // the host's request
        match input.command {
            Command::Stop => self.trip(Fault::StopRequested),
            Command::Clear => self.clear(input.measured.as_ref()),
            Command::None => {}
        }
        // checks on the input
        if !period_ok || (moving && input.period_s != self.period_s) {
            self.trip(Fault::PeriodInvalid);
        }
        match &input.measured {
            Some(m) => {
                self.stale.consecutive = 0;
                if self.state != State::Faulted {
                    self.check_measured(m);
                }
                self.behind_steps = self.behind_steps.saturating_sub(1);
            }
            None if moving => {
                // the robot got this step's target late: it may be a step further back along the path
                self.behind_steps = (self.behind_steps + 1).min(RECENT as u32 - 1);
                let s = &mut self.stale;
                s.steps = s.steps.saturating_add(1);
                s.consecutive = s.consecutive.saturating_add(1);
                s.max_consecutive = s.max_consecutive.max(s.consecutive);
                if s.consecutive > self.config.stale_measurement_steps
                    && matches!(self.state, State::Verifying | State::Running)
                {
                    let steps = s.consecutive;
                    self.trip(Fault::MeasurementStale { steps });
                }
            }
            None => {}
        }
        if matches!(self.state, State::Verifying | State::Running)
            && let Some(steps) = lost
        {
            self.trip(Fault::HeartbeatLost { steps });
        }
        let next = match self.state {
            State::Verifying => {
                self.verify_some();
                *self.guard.last()
            }
            State::Running => self.run(input),
            State::Stopping => {
                let q = self.line.brake();
                if self.line.at_rest_now() {
                    self.state = State::Faulted;
                }
                q
            }
            State::Idle | State::Done | State::Faulted => *self.guard.last(),
        };
        let (setpoint, clamped) = self
            .guard
            .pass(&next, self.solver.chain(), &self.limits_for_guard(), self.period_s);
        if let Some(joint) = clamped {
            self.trip(Fault::LimitGuard { joint });
            if self.state == State::Stopping {
                // the line no longer says where the arm is: stop where the guard put it
                self.line = LineProfile::at_rest(setpoint);
                self.state = State::Faulted;
            }
        }
        self.recent_at = (self.recent_at + 1) % RECENT;
        self.recent[self.recent_at] = setpoint;
        StepOutput {
            setpoint,
            gripper: self.gripper,
            gripper_seq: self.gripper_seq,
            status: Status {
                state: self.state,
                segment: self.segment,
                points_done: self.executed.points(),
                points_total: if self.state == State::Verifying {
                    0
                } else {
                    self.verified.points()
                },
                fault: self.fault,
            },
            digest: self.executed.value(),
        }
    }

    /// The guard checks against the configured limits (scaled), not the planning ones.
    fn limits_for_guard(&self) -> MotionLimits {
        self.config
            .limits
            .scaled(self.config.velocity_scale, self.config.acceleration_scale)
    }

    /// The measurement against the last setpoint; after steps without a
    /// fresh measurement (the host answered late, so the robot got its
    /// targets late), against the span of the setpoints of those steps: per
    /// joint, the distance from the interval they cover. The span shrinks by
    /// a step per fresh measurement (the robot catches up at its speed
    /// limits, at least twice the planned speeds).
    fn check_measured(&mut self, measured: &JointVector) {
        let last = *self.guard.last();
        let back = self.behind_steps as usize;
        for j in 0..JOINT_COUNT {
            let m = measured.rad[j];
            if !m.is_finite() {
                self.trip(Fault::MeasurementInvalid { joint: j as u8 });
                return;
            }
            let (mut lo, mut hi) = (last.rad[j], last.rad[j]);
            for k in 0..=back {
                let q = self.recent[(self.recent_at + RECENT - k) % RECENT].rad[j];
                lo = lo.min(q);
                hi = hi.max(q);
            }
            let e = if m < lo {
                lo - m
            } else if m > hi {
                m - hi
            } else {
                0.0
            };
            if e > self.config.following_error_rad {
                let error_urad = if e * 1e6 < u32::MAX as f32 {
                    (e * 1e6) as u32
                } else {
                    u32::MAX
                };
                self.trip(Fault::FollowingError {
                    joint: j as u8,
                    error_urad,
                });
                return;
            }
        }
    }

    /// Latches `fault` (the first one wins) and starts the stop.
    fn trip(&mut self, fault: Fault) {
        match self.state {
            State::Idle | State::Done if fault == Fault::StopRequested => {}
            State::Stopping | State::Faulted => {}
            State::Running if !self.line.at_rest_now() => {
                self.fault = Some(fault);
                self.state = State::Stopping;
            }
            _ => {
                self.fault = Some(fault);
                self.state = State::Faulted;
                self.line = LineProfile::at_rest(*self.guard.last());
            }
        }
        self.gripper_wait = None;
    }

    fn clear(&mut self, measured: Option<&JointVector>) {
        if self.state != State::Faulted {
            return;
        }
        let q = match measured {
            Some(m) if self.solver.chain().within_limits(m) => *m,
            _ => *self.guard.last(),
        };
        self.guard.reset(q);
        self.line = LineProfile::at_rest(q);
        self.fault = None;
        self.queue.clear();
        self.state = State::Idle;
    }

    /// Regenerates part of the path (bounded), and on its end compares digests.
    fn verify_some(&mut self) {
        let mut units = self.config.verify_units_per_step;
        while units > 0 {
            let r = self
                .verify
                .next_item(&self.plan, &self.snapshot, &self.solver, &self.policies);
            match r {
                Err(f) => {
                    self.trip(f);
                    return;
                }
                Ok((item, cost)) => {
                    units = units.saturating_sub(cost);
                    match item {
                        PathItem::Point(q) => self.verified.push(&q),
                        PathItem::Gripper(_) => {}
                        PathItem::SegmentEnd(i) => {
                            if let Some(c) = self.checkpoints.get_mut(usize::from(i)) {
                                *c = self.verified.value();
                            }
                        }
                        PathItem::End => {
                            if self.verified.value() == self.plan.trajectory_digest {
                                self.state = State::Running;
                            } else {
                                self.trip(Fault::DigestMismatch {
                                    segment: self.plan.segments.len() as u16,
                                });
                            }
                            return;
                        }
                    }
                }
            }
        }
    }

    /// Tops up the lookahead within the step's budget.
    fn fill(&mut self) {
        let mut units = self.config.lookahead_units_per_step;
        while units > 0 && !self.queue.is_full() && !self.exec.finished() && self.exec_failed.is_none() {
            match self
                .exec
                .next_item(&self.plan, &self.snapshot, &self.solver, &self.policies)
            {
                Err(f) => self.exec_failed = Some(f),
                Ok((item, cost)) => {
                    units = units.saturating_sub(cost);
                    // cannot fail: the queue had room
                    let _ = self.queue.push(item);
                }
            }
        }
    }

    fn run(&mut self, input: &StepInput) -> JointVector {
        self.fill();
        if !self.line.finished() {
            return self.line.advance();
        }
        if let Some(w) = self.gripper_wait {
            if input.gripper_done_seq == self.gripper_seq {
                self.gripper_wait = None;
            } else if w.steps + 1 >= self.config.gripper_timeout_steps {
                self.trip(Fault::GripperTimeout { segment: w.segment });
                return *self.guard.last();
            } else {
                self.gripper_wait = Some(GripperWait {
                    steps: w.steps + 1,
                    ..w
                });
                return *self.guard.last();
            }
        }
        for _ in 0..ITEMS_PER_STEP {
            let Some(item) = self.queue.pop() else {
                if let Some(f) = self.exec_failed {
                    self.trip(f);
                }
                // starved: stand (lines end at rest)
                return *self.guard.last();
            };
            match item {
                PathItem::Point(q) => {
                    if !self.take_point(&q) {
                        return *self.guard.last();
                    }
                    let end = self.merge_collinear(q);
                    self.line = LineProfile::new(*self.guard.last(), end, &self.limits, self.period_s);
                    if !self.line.finished() {
                        return self.line.advance();
                    }
                }
                PathItem::Gripper(c) => {
                    self.gripper = c;
                    self.gripper_closed = c == GripperCommand::Close;
                    self.gripper_seq = self.gripper_seq.wrapping_add(1);
                    self.gripper_wait = Some(GripperWait {
                        segment: self.segment,
                        steps: 0,
                    });
                    return *self.guard.last();
                }
                PathItem::SegmentEnd(i) => {
                    let want = self.checkpoints.get(usize::from(i)).copied();
                    if want != Some(self.executed.value()) {
                        self.trip(Fault::DigestMismatch { segment: i });
                        return *self.guard.last();
                    }
                    self.segment = i.saturating_add(1);
                }
                PathItem::End => {
                    if self.executed.value() == self.plan.trajectory_digest
                        && self.executed.points() == self.verified.points()
                    {
                        self.state = State::Done;
                    } else {
                        self.trip(Fault::DigestMismatch { segment: self.segment });
                    }
                    return *self.guard.last();
                }
            }
        }
        *self.guard.last()
    }

    /// Hashes an executed point; false (and a fault) when the execution has
    /// produced more points than were verified.
    fn take_point(&mut self, q: &JointVector) -> bool {
        self.executed.push(q);
        if self.executed.points() > self.verified.points() {
            self.trip(Fault::DigestMismatch { segment: self.segment });
            return false;
        }
        true
    }

    /// The end of the longest run of queued points that continue the line
    /// from the setpoint to `first` in the same direction (hashing each).
    fn merge_collinear(&mut self, first: JointVector) -> JointVector {
        let start = *self.guard.last();
        let Some(dir) = unit_direction(&start, &first) else {
            return first;
        };
        let mut end = first;
        while let Some(PathItem::Point(next)) = self.queue.front().copied() {
            match unit_direction(&end, &next) {
                Some(d) if max_abs_diff(&d, &dir) <= COLLINEAR => {
                    self.queue.pop();
                    if !self.take_point(&next) {
                        return end;
                    }
                    end = next;
                }
                _ => break,
            }
        }
        end
    }

    /// Runs the loaded plan to its end against an ideal robot (measured =
    /// setpoint, gripper done at once, a fresh heartbeat every step) at the
    /// configured period, calling `on_step` with every output; at most
    /// `max_steps` steps. Returns the steps taken, or the fault.
    pub fn run_to_end(&mut self, max_steps: u64, mut on_step: impl FnMut(&StepOutput)) -> Result<u64, Fault> {
        let mut input = StepInput {
            measured: Some(*self.guard.last()),
            heartbeat: 0,
            period_s: self.config.period_s,
            gripper_done_seq: self.gripper_seq,
            command: Command::None,
        };
        for n in 1..=max_steps {
            input.heartbeat = input.heartbeat.wrapping_add(1);
            let out = self.step(&input);
            on_step(&out);
            input.measured = Some(out.setpoint);
            input.gripper_done_seq = out.gripper_seq;
            match out.status.state {
                State::Done => return Ok(n),
                State::Faulted => return Err(out.status.fault.unwrap_or(Fault::StopRequested)),
                _ => {}
            }
        }
        self.trip(Fault::StopRequested);
        Err(Fault::StopRequested)
    }
}

/// `(b - a) / max|b - a|`, or `None` when `b == a`.
fn unit_direction(a: &JointVector, b: &JointVector) -> Option<[f32; JOINT_COUNT]> {
    let mut d = [0.0; JOINT_COUNT];
    let mut m = 0.0_f32;
    for j in 0..JOINT_COUNT {
        d[j] = b.rad[j] - a.rad[j];
        m = m.max(d[j].abs());
    }
    if !(m > 0.0 && m.is_finite()) {
        return None;
    }
    for v in d.iter_mut() {
        *v /= m;
    }
    Some(d)
}

fn max_abs_diff(a: &[f32; JOINT_COUNT], b: &[f32; JOINT_COUNT]) -> f32 {
    let mut m = 0.0_f32;
    for j in 0..JOINT_COUNT {
        m = m.max((a[j] - b[j]).abs());
    }
    m
}
