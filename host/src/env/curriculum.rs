//! The three curricula of the paper (approach, grab, place) and the two start
//! modes (adaptive, rl): where an episode starts, when it succeeds and what
//! else ends it.
//!
//! | curriculum | starts (adaptive) | starts (rl) | gripper at start | succeeds when |
//! |---|---|---|---|---|
//! | approach | on the IK approach move, fraction `adaptive.approach_from ..= 1` of the way from HOME to the pre-grasp | HOME in `rl.approach_home_fraction` of the episodes, else the release joints of another task of the scene (where the pure-RL chain stands after placing a cube) | open | the grab condition holds (D_gt < 10 mm, O_gt < 5 degrees) |
//! | grab | on the IK descent from the pre-grasp to the grasp (grasp excluded) | as adaptive: where the rl approach hands over, above the cube | open | the gripper closes while the grab condition holds (the cube is then held) |
//! | place | on the IK transfer path (lift, across, down to the pre-place), holding the cube | at the IK grasp, holding the cube | closed on the cube | the held cube's centre is within `place.success_radius_m` horizontally and `place.success_height_m` above its release point |
//!
//! Every start joint is then moved by a uniform draw in +- the curriculum's
//! `start_noise_deg` (clamped to the limits); a start in collision is drawn
//! again. (Place has no HOME start in the rl mode: the cube must be held,
//! so it starts where the cube is gripped.) The rl starts are where the
//! pure-RL method's chain hands over ([`crate::methods::RlMethod`]): each
//! task of a scene starts where the previous one released its cube, the
//! grab where the approach met the grab condition, the place where the
//! grab closed. A release start is a point of that task's IK place descent
//! within `place.success_height_m` above the release (where place ends),
//! with `rl.release_min_clearance_m` of clearance; the rl approach's budget
//! is `rl.approach_max_steps`. (The chain's shield also counts the
//! fingers against the target cube on the approach leg,
//! [`super::Env::count_fingers_at_target`]; training does not: with it the
//! rl approach learnt nothing in 0.55 M steps.)
//!
//! Any curriculum ends on: a collision (f5 paid), a step that would leave
//! the joint limits (the arm stays, `joint_limit_penalty` paid), opening the
//! gripper while holding the cube (dropped: a failure), or the step budget
//! (`max_steps`: a timeout, which the trainer should treat as truncation).

use serde::{Deserialize, Serialize};
use twinarm_shared::JointVector;

use super::config::{CurriculumConfig, EnvConfig};
use super::tasks::Task;
use crate::planner::HOME;
use crate::sampling::SplitMix64;

/// A curriculum (paper Table 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Curriculum {
    /// Approach the target cube: f1 + f2 + f5.
    Approach,
    /// Grab it: f1 + f2 + f3 + f5.
    Grab,
    /// Place it: f3 + f4 + f5.
    Place,
}

impl Curriculum {
    /// All three, in the paper's order.
    pub const ALL: [Curriculum; 3] = [Self::Approach, Self::Grab, Self::Place];

    /// This curriculum's budget and start noise in `config`.
    pub fn settings(self, config: &EnvConfig) -> &CurriculumConfig {
        match self {
            Self::Approach => &config.approach,
            Self::Grab => &config.grabbing,
            Self::Place => &config.placing,
        }
    }

    /// The step budget of this curriculum's episodes in start mode `start`.
    pub fn max_steps(self, start: StartMode, config: &EnvConfig) -> u32 {
        match (self, start) {
            (Self::Approach, StartMode::Rl) => config.rl.approach_max_steps,
            _ => self.settings(config).max_steps,
        }
    }

    /// True when episodes start holding the cube.
    pub fn starts_holding(self) -> bool {
        self == Self::Place
    }
}

/// Where episodes start (paper: adaptive vs rl).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartMode {
    /// Where the IK path hands over, near the target.
    Adaptive,
    /// From the robot's home pose.
    Rl,
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// The curriculum's goal was met.
    Success,
    /// A collision (X_safety = 1).
    Collision,
    /// The action would have moved a joint past its limit.
    JointLimit,
    /// The gripper opened while holding the cube before it was placed.
    Dropped,
    /// The step budget ran out (truncation, not a terminal state).
    Timeout,
}

/// The joints an episode of `curriculum` in `mode` starts from for `task`,
/// before noise. Draws from `rng` (one draw) in the adaptive mode.
pub fn start_joints(
    curriculum: Curriculum,
    mode: StartMode,
    task: &Task,
    config: &EnvConfig,
    rng: &mut SplitMix64,
) -> JointVector {
    match (curriculum, mode) {
        (Curriculum::Approach, StartMode::Rl) => HOME,
        (Curriculum::Place, StartMode::Rl) => task.q_grasp(),
        (Curriculum::Approach, StartMode::Adaptive) => {
            let u = rng.uniform(f64::from(config.adaptive.approach_from), 1.0) as f32;
            let mut q = HOME;
            for (v, (h, p)) in q.rad.iter_mut().zip(HOME.rad.iter().zip(task.q_pre.rad.iter())) {
                *v = h + (p - h) * u;
            }
            q
        }
        (Curriculum::Grab, StartMode::Adaptive | StartMode::Rl) => {
            // the pre-grasp and every descent point but the grasp itself
            let n = task.descent.len();
            let k = (rng.next_u64() % n as u64) as usize;
            if k == 0 { task.q_pre } else { task.descent[k - 1] }
        }
        (Curriculum::Place, StartMode::Adaptive) => {
            let k = (rng.next_u64() % task.transfer.len() as u64) as usize;
            task.transfer[k]
        }
    }
}
