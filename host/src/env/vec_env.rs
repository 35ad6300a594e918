//! N environments stepped together on all cores, with flat buffers for the
//! trainer: deterministic for a seed, whatever the thread count (each
//! environment's episodes depend only on the seed and its index).

use core::num::NonZeroUsize;
use std::sync::Arc;

use twinarm_shared::OBS_DIM;

use super::env::{ACTION_SLOTS, Env, EnvError, EnvSpec, StepInfo};
use super::tasks::TaskPool;
use crate::sampling::SplitMix64;

/// `n` environments with their observation, reward, done and info buffers.
#[derive(Debug)]
pub struct VecEnv {
    envs: Vec<Env>,
    episodes: Vec<u64>,
    seed: u64,
    threads: usize,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    infos: Vec<StepInfo>,
}

/// The seed of episode `episode` of environment `env`.
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    let mut r = SplitMix64::new(seed ^ (env as u64).rotate_left(32));
    let a = r.next_u64();
    SplitMix64::new(a ^ episode).next_u64()
}

/// Per-thread slices of every buffer.
struct Chunk<'a> {
    first: usize,
    envs: &'a mut [Env],
    episodes: &'a mut [u64],
    obs: &'a mut [f32],
    final_obs: &'a mut [f32],
    rewards: &'a mut [f32],
    dones: &'a mut [bool],
    infos: &'a mut [StepInfo],
}

impl Chunk<'_> {
    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        for (k, env) in self.envs.iter_mut().enumerate() {
            let o = env.reset(episode_seed(seed, self.first + k, self.episodes[k]))?;
            self.obs[k * OBS_DIM..(k + 1) * OBS_DIM].copy_from_slice(&o);
            self.dones[k] = false;
            self.rewards[k] = 0.0;
            self.infos[k] = StepInfo::default();
        }
        Ok(())
    }

    fn step(&mut self, seed: u64, actions: &[u8]) -> Result<(), EnvError> {
        for (k, env) in self.envs.iter_mut().enumerate() {
            let mut a = [0u8; ACTION_SLOTS];
            a.copy_from_slice(&actions[k * ACTION_SLOTS..(k + 1) * ACTION_SLOTS]);
            let s = env.step(&a).map_err(|e| match e {
                EnvError::BadAction { slot, value } => EnvError::BadAction {
                    slot: (self.first + k) * ACTION_SLOTS + slot,
                    value,
                },
                other => other,
            })?;
            let span = k * OBS_DIM..(k + 1) * OBS_DIM;
            self.rewards[k] = s.reward;
            self.dones[k] = s.done;
            self.infos[k] = s.info;
            if s.done {
                self.final_obs[span.clone()].copy_from_slice(&s.obs);
                self.episodes[k] += 1;
                let o = env.reset(episode_seed(seed, self.first + k, self.episodes[k]))?;
                self.obs[span].copy_from_slice(&o);
            } else {
                self.obs[span].copy_from_slice(&s.obs);
            }
        }
        Ok(())
    }
}

impl VecEnv {
    /// `n` environments of `spec` over `pool`, stepped on `threads` threads
    /// (0: all cores), episodes seeded from `seed`. Call [`VecEnv::reset`] first.
    pub fn new(pool: Arc<TaskPool>, spec: EnvSpec, n: usize, threads: usize, seed: u64) -> Self {
        let n = n.max(1);
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, NonZeroUsize::get)
        } else {
            threads
        }
        .min(n);
        Self {
            envs: (0..n).map(|_| Env::new(Arc::clone(&pool), spec)).collect(),
            episodes: vec![0; n],
            seed,
            threads,
            obs: vec![0.0; n * OBS_DIM],
            final_obs: vec![0.0; n * OBS_DIM],
            rewards: vec![0.0; n],
            dones: vec![false; n],
            infos: vec![StepInfo::default(); n],
        }
    }

    /// Environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false (at least one environment).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Threads used.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The environments (e.g. to read one's joints).
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    fn run(&mut self, f: impl Fn(&mut Chunk<'_>) -> Result<(), EnvError> + Sync) -> Result<(), EnvError> {
        let per = self.envs.len().div_ceil(self.threads);
        let mut chunks: Vec<Chunk<'_>> = self
            .envs
            .chunks_mut(per)
            .zip(self.episodes.chunks_mut(per))
            .zip(self.obs.chunks_mut(per * OBS_DIM))
            .zip(self.final_obs.chunks_mut(per * OBS_DIM))
            .zip(self.rewards.chunks_mut(per))
            .zip(self.dones.chunks_mut(per))
            .zip(self.infos.chunks_mut(per))
            .enumerate()
            .map(
                |(i, ((((((envs, episodes), obs), final_obs), rewards), dones), infos))| Chunk {
                    first: i * per,
                    envs,
                    episodes,
                    obs,
                    final_obs,
                    rewards,
                    dones,
                    infos,
                },
            )
            .collect();
        let f = &f;
        let results: Vec<Result<(), EnvError>> = std::thread::scope(|s| {
            let (head, tail) = chunks.split_at_mut(1);
            let handles: Vec<_> = tail.iter_mut().map(|c| s.spawn(move || f(c))).collect();
            let mut out = vec![head.first_mut().map_or(Ok(()), f)];
            for h in handles {
                out.push(
                    h.join()
                        .unwrap_or(Err(EnvError::Scenes("an environment thread panicked".into()))),
                );
            }
            out
        });
        results.into_iter().collect::<Result<Vec<()>, _>>().map(|_| ())
    }

    /// Resets every environment (episode 0 of each); the observations are in [`VecEnv::obs`].
    pub fn reset(&mut self) -> Result<&[f32], EnvError> {
        self.episodes.iter_mut().for_each(|e| *e = 0);
        let seed = self.seed;
        self.run(|c| c.reset(seed))?;
        Ok(&self.obs)
    }

    /// Steps every environment with `actions` (`len() * 7` choice indices,
    /// env-major). A finished environment is reset at once: its slot of
    /// [`VecEnv::obs`] is the next episode's first observation, and
    /// [`VecEnv::final_obs`] holds the last observation of the one that ended.
    pub fn step(&mut self, actions: &[u8]) -> Result<(), EnvError> {
        let want = self.envs.len() * ACTION_SLOTS;
        if actions.len() != want {
            return Err(EnvError::ActionLength {
                got: actions.len(),
                want,
            });
        }
        let seed = self.seed;
        self.run(|c| {
            let from = c.first * ACTION_SLOTS;
            c.step(seed, &actions[from..from + c.envs.len() * ACTION_SLOTS])
        })
    }

    /// Observations, `len() * OBS_DIM`, env-major.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// For environments done in the last step, their episode's last
    /// observation (for bootstrapping a truncated episode); other slots are stale.
    pub fn final_obs(&self) -> &[f32] {
        &self.final_obs
    }

    /// Rewards of the last step.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// Which environments ended an episode in the last step.
    pub fn dones(&self) -> &[bool] {
        &self.dones
    }

    /// Infos of the last step.
    pub fn infos(&self) -> &[StepInfo] {
        &self.infos
    }
}
