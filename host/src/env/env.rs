//! One training environment on the twin: reset to a seeded start, step one
//! action, observe (rt-core's builder), reward (Table 1) and end.

use std::sync::Arc;

use nalgebra::Vector3;
use twinarm_rt_core::{Chain, Iso, build_observation_at, observed_opening_m};
use twinarm_shared::{JOINT_COUNT, JOINT_STEP_RAD, JointVector, OBS_DIM, SceneSnapshot};

use super::config::EnvConfig;
use super::curriculum::{Curriculum, Ending, StartMode, start_joints};
use super::reward::{RewardInputs, curriculum_reward, d_gt_m, grab_condition, o_gt_rad, potential};
use super::route::Route;
use super::tasks::{Task, TaskPool};
use crate::sampling::SplitMix64;
use crate::twin::{Body, Grasp, HeldCube, TwinError, TwinState};

/// Choice indices per action: six joints (0: -1 degree, 1: stay, 2: +1 degree),
/// then the gripper (0: open, 1: close).
pub const ACTION_SLOTS: usize = 7;

/// Start draws per episode before giving up (each a task and a noisy start
/// out of collision).
const START_ATTEMPTS: u32 = 64;
/// A held cube whose centre is within this of its standing height rests on
/// the table (not checked against it); lower than this below it, it is
/// pushed into the table: a collision. Metres.
const RESTING_BAND_M: f32 = 0.002;
/// Mixed into a reset seed, so episode seeds and scene seeds draw apart.
const RESET_SALT: u64 = 0x656E_765F_7265_7365;

/// Why the environment refused a call.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// The scenes or their tasks could not be made.
    #[error("scenes: {0}")]
    Scenes(String),
    /// An action's choice index is out of range.
    #[error("action slot {slot}: choice {value} is out of range (joints 0..3, gripper 0..2)")]
    BadAction {
        /// The slot (0..6 joints, 6 gripper; in a vector env, env * 7 + slot).
        slot: usize,
        /// The value given.
        value: u8,
    },
    /// `actions` has the wrong length for the vector env.
    #[error("actions: {got} values given, {want} expected (envs * 7)")]
    ActionLength {
        /// Values given.
        got: usize,
        /// Values expected.
        want: usize,
    },
    /// `step` was called before `reset` or after the episode ended.
    #[error("the episode is over (or was never reset): call reset first")]
    EpisodeOver,
    /// No collision-free start was found.
    #[error("no collision-free start found in {START_ATTEMPTS} draws")]
    NoStart,
    /// The twin refused a state (a bug: the environment keeps joints within limits).
    #[error("twin: {0}")]
    Twin(#[from] TwinError),
}

/// What happened in one step, besides observation and reward.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// Why the episode ended this step; `None` while it goes on.
    pub ending: Option<Ending>,
    /// The curriculum's goal was met (`ending == Some(Success)`).
    pub success: bool,
    /// A collision this step.
    pub collided: bool,
    /// The colliding pair (moving body, static body), when `collided`.
    pub contact: Option<(Body, Body)>,
    /// Ended by the step budget: truncation, bootstrap from the final observation.
    pub truncated: bool,
    /// Steps taken in the episode so far.
    pub steps: u32,
    /// D_gt after the step, metres.
    pub d_gt_m: f32,
    /// O_gt after the step, radians.
    pub o_gt_rad: f32,
    /// D_tp after the step, metres.
    pub d_tp_m: f32,
    /// The grab condition holds after the step.
    pub grab_condition: bool,
    /// A cube is held after the step.
    pub holding: bool,
}

/// One step's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The observation after the step.
    pub obs: [f32; OBS_DIM],
    /// The reward of the step.
    pub reward: f32,
    /// The episode ended (terminal or truncated; see `info`).
    pub done: bool,
    /// Details.
    pub info: StepInfo,
}

/// Which curriculum, which start mode, which settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvSpec {
    /// The curriculum.
    pub curriculum: Curriculum,
    /// The start mode.
    pub start: StartMode,
    /// Rewards, budgets, start noise.
    pub config: EnvConfig,
}

/// One environment. Cheap to make (the pool is shared); `Send`.
#[derive(Clone, Debug)]
pub struct Env {
    pool: Arc<TaskPool>,
    spec: EnvSpec,
    chain: Chain,
    max_steps: u32,
    task: usize,
    snapshot: SceneSnapshot,
    joints: JointVector,
    gripper_closed: bool,
    held: Option<HeldCube>,
    steps: u32,
    over: bool,
    /// The shaping potential at the current state.
    phi: f32,
    /// The episode started where another task of the scene released its
    /// cube: index into the task's [`super::tasks::Task::after_release`].
    after_release: Option<usize>,
    /// In the approach curriculum the fingers count against the target
    /// cube too ([`Env::count_fingers_at_target`]).
    fingers_count_at_target: bool,
}

/// The state after a move, measured.
struct Measured {
    tcp: Iso,
    state: TwinState,
    pushed_into_table: bool,
    held_centre: Option<Vector3<f32>>,
}

impl Env {
    /// An environment over `pool`'s tasks; call [`Env::reset`] before stepping.
    pub fn new(pool: Arc<TaskPool>, spec: EnvSpec) -> Self {
        let first = &pool.tasks()[0];
        let chain = *pool.twin(first).chain();
        let snapshot = first.snapshot;
        let max_steps = spec.curriculum.max_steps(spec.start, &spec.config);
        Self {
            pool,
            spec,
            chain,
            max_steps,
            task: 0,
            snapshot,
            joints: JointVector::ZERO,
            gripper_closed: false,
            held: None,
            steps: 0,
            over: true,
            phi: 0.0,
            after_release: None,
            fingers_count_at_target: false,
        }
    }

    /// From now on the approach curriculum counts the fingers against the
    /// target cube as well (a collision), as the screen counts them on a
    /// plan's approach moves ([`twinarm_shared::Phase::Approach`]); the
    /// other curricula, and training, let the fingers touch the cube they
    /// are at. The pure-RL method's shielded approach steps this way, so
    /// that the shield refuses what screening would.
    pub fn count_fingers_at_target(&mut self) {
        self.fingers_count_at_target = true;
    }

    /// The spec.
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// The task pool.
    pub fn pool(&self) -> &Arc<TaskPool> {
        &self.pool
    }

    /// Index of the current episode's task in the pool.
    pub fn task_index(&self) -> usize {
        self.task
    }

    /// The current joints.
    pub fn joints(&self) -> &JointVector {
        &self.joints
    }

    /// The current episode's scene snapshot.
    pub fn snapshot(&self) -> &SceneSnapshot {
        &self.snapshot
    }

    /// True while a cube is held.
    pub fn holding(&self) -> bool {
        self.held.is_some()
    }

    /// True when the gripper is closed.
    pub fn gripper_closed(&self) -> bool {
        self.gripper_closed
    }

    /// The teacher's route to the grasp for this episode: the task's route
    /// from HOME, or, when the episode started where another task of the
    /// scene released its cube, the route from there.
    pub fn grasp_route(&self) -> &Route {
        let task = &self.pool.tasks()[self.task];
        match self.after_release.and_then(|k| task.after_release.get(k)) {
            Some(r) => &r.route,
            None => &task.grasp_route,
        }
    }

    /// True when the episode started where another task of the scene
    /// released its cube ([`Env::grasp_route`] is the route from there).
    pub fn started_after_release(&self) -> bool {
        self.after_release.is_some()
    }

    /// The held cube (its frame in the TCP frame), while one is held.
    pub fn held(&self) -> Option<&HeldCube> {
        self.held.as_ref()
    }

    /// True when joints `q` with the current gripper and held cube are what
    /// [`Env::step`] accepts without ending the episode: within the limits,
    /// collision-free and the held cube not pushed into the table. (The
    /// scripted teacher screens its moves with it.)
    pub fn clear_at(&self, q: &JointVector) -> bool {
        let task = &self.pool.tasks()[self.task];
        self.admissible(q)
            .is_some_and(|m| matches!(self.pool.twin(task).collides(&m.state), Ok(None)))
    }

    /// The state at `q` when it is within the limits and the held cube is
    /// not pushed into the table (what [`Env::step`] checks before the twin).
    fn admissible(&self, q: &JointVector) -> Option<Measured> {
        if !self.chain.within_limits(q) {
            return None;
        }
        Some(self.measure(q)).filter(|m| !m.pushed_into_table)
    }

    /// The least clearance at joints `q` with the current gripper and held
    /// cube, capped at `cutoff_m` ([`crate::twin::Twin::check_within`]);
    /// `None` when [`Env::clear_at`] would refuse `q` (beyond the limits,
    /// the held cube pushed into the table, or a collision).
    pub fn clearance_at(&self, q: &JointVector, cutoff_m: f32) -> Option<f32> {
        let m = self.admissible(q)?;
        let task = &self.pool.tasks()[self.task];
        match self.pool.twin(task).check_within(&m.state, cutoff_m) {
            Ok(c) if c.collision.is_none() => Some(c.clearance_m),
            _ => None,
        }
    }

    /// Starts an episode drawn from `seed` (the same seed, the same episode).
    pub fn reset(&mut self, seed: u64) -> Result<[f32; OBS_DIM], EnvError> {
        let mut rng = SplitMix64::new(seed ^ RESET_SALT);
        let pool: &TaskPool = &self.pool; // no refcount traffic per step
        let c = self.spec.curriculum;
        let noise_rad = c.settings(&self.spec.config).start_noise_deg.to_radians();
        let n = pool.tasks().len() as u64;
        for _ in 0..START_ATTEMPTS {
            let k = (rng.next_u64() % n) as usize;
            let task = &pool.tasks()[k];
            let twin = pool.twin(task);
            // the rl chain's approach starts where the scene's previous task released its cube
            self.after_release = None;
            let base = if c == Curriculum::Approach && self.spec.start == StartMode::Rl {
                let home = rng.next_f64() < f64::from(self.spec.config.rl.approach_home_fraction);
                if home || task.after_release.is_empty() {
                    start_joints(c, self.spec.start, task, &self.spec.config, &mut rng)
                } else {
                    let j = (rng.next_u64() % task.after_release.len() as u64) as usize;
                    self.after_release = Some(j);
                    self.release_pose(&pool.tasks()[task.after_release[j].released], &mut rng)
                }
            } else {
                start_joints(c, self.spec.start, task, &self.spec.config, &mut rng)
            };
            let mut q = base;
            for (i, v) in q.rad.iter_mut().enumerate() {
                let d = rng.uniform(-f64::from(noise_rad), f64::from(noise_rad)) as f32;
                *v = (*v + d).clamp(self.chain.lower_rad()[i], self.chain.upper_rad()[i]);
            }
            self.task = k;
            self.snapshot = task.snapshot;
            if c.starts_holding() {
                self.snapshot.goal_m = task.waypoints.place;
                self.snapshot.goal_joints_rad = task.q_release().rad;
                self.held = Some(twin.attach_cube(&task.q_grasp(), task.cube.id)?);
                self.gripper_closed = true;
            } else {
                self.held = None;
                self.gripper_closed = false;
            }
            let m = self.measure(&q);
            if m.pushed_into_table || twin.collides(&m.state)?.is_some() {
                continue;
            }
            // the adaptive approach starts where the planner hands over: with room to move
            let need = self.spec.config.adaptive.approach_min_clearance_m;
            if need > 0.0
                && c == Curriculum::Approach
                && self.spec.start == StartMode::Adaptive
                && twin.check_within(&m.state, need)?.clearance_m < need
            {
                continue;
            }
            let need = self.spec.config.rl.release_min_clearance_m;
            if need > 0.0 && self.after_release.is_some() && twin.check_within(&m.state, need)?.clearance_m < need {
                continue;
            }
            self.joints = q;
            self.steps = 0;
            self.over = false;
            self.phi = potential(c, &self.spec.config.rewards, &self.inputs(&m, false).0);
            return Ok(self.observe(&m.tcp, false));
        }
        self.over = true;
        Err(EnvError::NoStart)
    }

    /// Where the pure-RL chain stands after placing `released`'s cube: a
    /// point of its IK place descent where the place curriculum succeeds
    /// (the TCP at most `place.success_height_m` above the release), drawn
    /// from `rng` (one draw).
    fn release_pose(&self, released: &Task, rng: &mut SplitMix64) -> JointVector {
        let q_release = released.q_release();
        let z_release = self.chain.tcp(&q_release).t.z;
        let band_m = self.spec.config.place.success_height_m;
        let mut poses = [q_release; 16];
        let mut n = 1;
        for q in released.place_descent.iter().rev().skip(1) {
            if n == poses.len() || self.chain.tcp(q).t.z - z_release > band_m {
                break;
            }
            poses[n] = *q;
            n += 1;
        }
        poses[(rng.next_u64() % n as u64) as usize]
    }

    /// Starts an episode on task `task` of the pool at joints `q`, the
    /// gripper open and nothing held (approach and grab only: place starts
    /// holding the cube). The planner's repair rollouts start this way, where
    /// the IK path hands over. A start in collision is [`EnvError::NoStart`].
    pub fn reset_at(&mut self, task: usize, q: JointVector) -> Result<[f32; OBS_DIM], EnvError> {
        let c = self.spec.curriculum;
        if c.starts_holding() {
            return Err(EnvError::Scenes(
                "reset_at: the place curriculum starts holding the cube".into(),
            ));
        }
        let pool: &TaskPool = &self.pool;
        let Some(t) = pool.tasks().get(task) else {
            return Err(EnvError::Scenes(format!("reset_at: no task {task} in the pool")));
        };
        if !self.chain.within_limits(&q) {
            return Err(EnvError::NoStart);
        }
        self.task = task;
        self.snapshot = t.snapshot;
        self.after_release = None;
        self.held = None;
        self.gripper_closed = false;
        let m = self.measure(&q);
        if pool.twin(t).collides(&m.state)?.is_some() {
            self.over = true;
            return Err(EnvError::NoStart);
        }
        self.joints = q;
        self.steps = 0;
        self.over = false;
        self.phi = potential(c, &self.spec.config.rewards, &self.inputs(&m, false).0);
        Ok(self.observe(&m.tcp, false))
    }

    /// Goes on from where the episode stands (joints, gripper, held cube)
    /// under curriculum `c`, with a fresh step count: the pure-RL method
    /// chains approach, grab and place this way. Place needs the cube held.
    pub fn continue_as(&mut self, c: Curriculum) -> Result<[f32; OBS_DIM], EnvError> {
        if c.starts_holding() && self.held.is_none() {
            return Err(EnvError::Scenes(format!(
                "continue_as: the {c:?} curriculum needs the cube held"
            )));
        }
        let task = &self.pool.tasks()[self.task];
        self.snapshot = task.snapshot;
        if c.starts_holding() {
            self.snapshot.goal_m = task.waypoints.place;
            self.snapshot.goal_joints_rad = task.q_release().rad;
        }
        self.spec.curriculum = c;
        self.max_steps = c.max_steps(self.spec.start, &self.spec.config);
        self.steps = 0;
        self.over = false;
        let m = self.measure(&self.joints);
        self.phi = potential(c, &self.spec.config.rewards, &self.inputs(&m, false).0);
        Ok(self.observe(&m.tcp, false))
    }

    /// TCP, twin state and held cube at joints `q` with the current gripper.
    fn measure(&self, q: &JointVector) -> Measured {
        self.measure_at(q, self.chain.tcp(q))
    }

    /// As [`Env::measure`] with the TCP frame at `q` known.
    fn measure_at(&self, q: &JointVector, tcp: Iso) -> Measured {
        let task = &self.pool.tasks()[self.task];
        let cell = self.pool.cell();
        let half = cell.cube_size_m[2] / 2.0;
        // the finger gap the observation's clearances assume, so the twin checks the same fingers
        let opening_m = observed_opening_m(cell, self.gripper_closed, self.held.is_some());
        let (grasp, held_centre, pushed) = match self.held {
            Some(h) => {
                let centre = tcp.compose(&h.tcp_to_cube).t;
                let above = centre.z - half;
                (
                    Grasp::Holding(h.with_resting(above < RESTING_BAND_M)),
                    Some(centre),
                    above < -RESTING_BAND_M,
                )
            }
            // the pure-RL chain's approach leg is screened as Phase::Approach:
            // the fingers count against the target cube too
            None if self.fingers_count_at_target && self.spec.curriculum == Curriculum::Approach => {
                (Grasp::Free, None, false)
            }
            None => (Grasp::AtCube(task.cube.id), None, false),
        };
        Measured {
            tcp,
            state: TwinState {
                joints: *q,
                opening_m,
                grasp,
            },
            pushed_into_table: pushed,
            held_centre,
        }
    }

    /// Reward inputs, the grab condition and whether place succeeded, at `m`.
    fn inputs(&self, m: &Measured, collided: bool) -> (RewardInputs, bool, bool) {
        let s = &self.snapshot;
        let d_gt = d_gt_m(&m.tcp.t, &s.target_m);
        let o_gt = o_gt_rad(&m.tcp.r, s.target_yaw_rad);
        let cube = m.held_centre.unwrap_or(Vector3::from(s.target_m));
        let d = cube - Vector3::from(s.place_m);
        let place = &self.spec.config.place;
        let placed = m.held_centre.is_some()
            && (d.x * d.x + d.y * d.y).sqrt() <= place.success_radius_m
            && d.z <= place.success_height_m;
        (
            RewardInputs {
                d_gt_m: d_gt,
                o_gt_rad: o_gt,
                gripper_open: !self.gripper_closed,
                d_tp_m: d.norm(),
                collided,
            },
            grab_condition(&self.spec.config.grab, d_gt, o_gt),
            placed,
        )
    }

    fn observe(&self, tcp: &Iso, collided: bool) -> [f32; OBS_DIM] {
        build_observation_at(
            &self.chain,
            tcp,
            &self.joints,
            self.gripper_closed,
            self.held.is_some(),
            collided,
            &self.snapshot,
        )
    }

    /// One step: each joint -1 / 0 / +1 degree (`action[i]` 0 / 1 / 2), then the
    /// gripper opened (`action[6]` 0) or closed (1). No allocation.
    pub fn step(&mut self, action: &[u8; ACTION_SLOTS]) -> Result<Step, EnvError> {
        if self.over {
            return Err(EnvError::EpisodeOver);
        }
        for (slot, &v) in action.iter().enumerate() {
            let max = if slot < JOINT_COUNT { 3 } else { 2 };
            if v >= max {
                return Err(EnvError::BadAction { slot, value: v });
            }
        }
        let mut q = self.joints;
        for (i, v) in q.rad.iter_mut().enumerate() {
            *v += (f32::from(action[i]) - 1.0) * JOINT_STEP_RAD;
        }
        let joint_limit = !self.chain.within_limits(&q);
        if !joint_limit {
            self.joints = q;
        }
        self.steps += 1;
        let pool: &TaskPool = &self.pool; // no refcount traffic per step
        let task = &pool.tasks()[self.task];
        let twin = pool.twin(task);
        // the move first, then the gripper command at the new pose
        let close = action[JOINT_COUNT] == 1;
        let mut m = self.measure(&self.joints);
        let mut dropped = false;
        let mut grabbed = false;
        if close && !self.gripper_closed {
            let (_, cond, _) = self.inputs(&m, false);
            self.gripper_closed = true;
            if cond {
                self.held = Some(twin.attach_cube(&self.joints, task.cube.id)?.with_resting(true));
                grabbed = true;
            }
            m = self.measure_at(&self.joints, m.tcp);
        } else if !close && self.gripper_closed {
            dropped = self.held.is_some();
            let (_, _, placed) = self.inputs(&m, false);
            if !(dropped && placed) {
                self.held = None;
                self.gripper_closed = false;
                m = self.measure_at(&self.joints, m.tcp);
            }
        }
        let contact = if m.pushed_into_table {
            Some((Body::HeldCube(task.cube.id), Body::Table))
        } else {
            twin.collides(&m.state)?
        };
        let collided = contact.is_some();
        let (inputs, cond, placed) = self.inputs(&m, collided);
        let c = self.spec.curriculum;
        let success = match c {
            Curriculum::Approach => cond,
            Curriculum::Grab => grabbed,
            Curriculum::Place => placed,
        };
        let ending = if collided {
            Some(Ending::Collision)
        } else if joint_limit {
            Some(Ending::JointLimit)
        } else if success {
            Some(Ending::Success)
        } else if dropped && c == Curriculum::Place {
            Some(Ending::Dropped)
        } else if self.steps >= self.max_steps {
            Some(Ending::Timeout)
        } else {
            None
        };
        let r = &self.spec.config.rewards;
        let mut reward = curriculum_reward(c, r, &inputs);
        let phi = potential(c, r, &inputs);
        reward += r.progress_gain * (self.phi - phi);
        self.phi = phi;
        match ending {
            Some(Ending::Success) => {
                reward += r.success_bonus;
                if c == Curriculum::Place && r.place_success_pays_remaining {
                    reward += r.lambda5_per_m * r.lambda4_m * (self.max_steps - self.steps) as f32;
                }
            }
            Some(Ending::JointLimit) => reward -= r.joint_limit_penalty,
            _ => {}
        }
        self.over = ending.is_some();
        Ok(Step {
            obs: self.observe(&m.tcp, collided),
            reward,
            done: self.over,
            info: StepInfo {
                ending,
                success: ending == Some(Ending::Success),
                collided,
                contact,
                truncated: ending == Some(Ending::Timeout),
                steps: self.steps,
                d_gt_m: inputs.d_gt_m,
                o_gt_rad: inputs.o_gt_rad,
                d_tp_m: inputs.d_tp_m,
                grab_condition: cond,
                holding: self.held.is_some(),
            },
        })
    }
}
