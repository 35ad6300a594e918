//! The training environment on the twin (paper section 2.5): observation
//! (eq. 5, built by rt-core's [`twinarm_rt_core::build_observation`], the
//! very function the real-time core runs), action (eq. 6), rewards f1..f5
//! (eq. 7-11) summed per curriculum (Table 1), the three curricula and the
//! two start modes.
//!
//! # API for the trainer
//!
//! ```no_run
//! use std::sync::Arc;
//! use twinarm_host::env::{Curriculum, EnvConfig, EnvSpec, StartMode, TaskPool, VecEnv, ACTION_SLOTS};
//! use twinarm_shared::{JAKA_ZU3, OBS_DIM, PAPER_CELL};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let config = EnvConfig::load(&EnvConfig::shipped_path())?; // assets/policy/rewards.toml
//! let pool = Arc::new(TaskPool::generate(&JAKA_ZU3, &PAPER_CELL, &config.scenes)?);
//! let spec = EnvSpec { curriculum: Curriculum::Approach, start: StartMode::Adaptive, config };
//! let mut envs = VecEnv::new(pool, spec, 256, 0, 42); // 256 envs, all cores, seed 42
//! envs.reset()?;
//! let mut actions = vec![1u8; envs.len() * ACTION_SLOTS]; // all "stay", gripper closed
//! for _ in 0..100 {
//!     // fill `actions` from the policy given envs.obs() ([n * OBS_DIM] f32)
//!     envs.step(&actions)?;
//!     let (_r, _d, _i) = (envs.rewards(), envs.dones(), envs.infos());
//! }
//! assert_eq!(envs.obs().len(), envs.len() * OBS_DIM);
//! # Ok(())
//! # }
//! ```
//!
//! - **Observation**: `[f32; OBS_DIM]` (75) per env, layout in
//!   [`twinarm_shared::OBS_DIM`]'s doc; field offsets `twinarm_rt_core::OBS_*`.
//!   [`VecEnv::obs`] is flat, env-major, `n * OBS_DIM`.
//! - **Action**: 7 choice indices per env ([`ACTION_SLOTS`]): slots 0..6 the
//!   joints (0 = -1 degree, 1 = stay, 2 = +1 degree, the order of the
//!   policy's logits in `ACT_DIM`), slot 6 the gripper (0 = open, 1 = close;
//!   a command of the state, not a toggle). [`VecEnv::step`] takes
//!   `n * 7` bytes, env-major; an out-of-range value is
//!   [`EnvError::BadAction`] naming the flat index.
//! - **Reward**: Table 1's sum for the curriculum, plus the switchable
//!   shaping of [`RewardConfig`] (success bonus, joint-limit penalty, place
//!   pays the rest of its budget on success). One `f32` per env per step.
//! - **Done**: [`VecEnv::dones`]; the reason in [`StepInfo::ending`].
//!   `Timeout` is a truncation ([`StepInfo::truncated`]): bootstrap from
//!   [`VecEnv::final_obs`]. Collision, joint limit, drop and success are
//!   terminal. A done env is reset at once (auto-reset); its slot of
//!   [`VecEnv::obs`] is then the next episode's first observation.
//! - **Determinism**: episode `e` of env `i` starts from
//!   [`episode_seed`]`(seed, i, e)`; a run is bit-identical for the same
//!   seed whatever the thread count. [`Env::reset`] with the same seed gives
//!   the same episode, and the same actions the same trajectory.
//! - **Cost**: a step is one forward kinematics and one
//!   [`crate::twin::Twin::collides`], no allocation; threads are spawned per
//!   [`VecEnv::step`] with `std::thread::scope`, so give each thread a few
//!   hundred envs. `twinarm bench env` measures it.
//! - **Held-out scenes**: training draws from `config.scenes` (paper-mode
//!   seeds from 1000); build a [`TaskPool`] from other seeds (e.g. the
//!   standard groups 1..10) for evaluation.
//!
//! Curricula, starts and endings: [`curriculum`]. Reward terms: [`reward`].

pub mod config;
pub mod curriculum;
#[allow(clippy::module_inception)]
mod env;
pub mod expert;
pub mod reward;
pub mod route;
pub mod tasks;
pub mod vec_env;

pub use config::{EnvConfig, EnvConfigError, RewardConfig};
pub use curriculum::{Curriculum, Ending, StartMode};
pub use env::{ACTION_SLOTS, Env, EnvError, EnvSpec, Step, StepInfo};
pub use expert::expert_action;
pub use tasks::{ReleaseStart, Task, TaskPool};
pub use vec_env::{VecEnv, episode_seed};
