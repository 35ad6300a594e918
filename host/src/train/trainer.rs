//! The PPO loop for one curriculum: collect `buffer_size` steps from
//! `buffer_size / time_horizon` environments, compute GAE, then
//! `num_epoch` passes of shuffled minibatches of clipped-surrogate and value
//! gradients with Adam, the learning rate decaying linearly to zero.
//! Deterministic for a seed and thread count.

use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use twinarm_shared::{ACT_DIM, HIDDEN, OBS_DIM};

use super::adam::Adam;
use super::config::PpoConfig;
use super::gae::gae;
use super::heads;
use super::net::{self, Activations, Grads, init_mlp};
use super::obs_norm::ObsNorm;
use super::ppo::{LossSettings, Minibatch, Workspace, minibatch_grads};
use crate::env::{ACTION_SLOTS, Env, EnvError, EnvSpec, TaskPool, VecEnv, expert_action};
use crate::onnx::MlpWeights;
use crate::sampling::SplitMix64;

/// What one update measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct UpdateStats {
    /// Updates done, this one included.
    pub update: u64,
    /// Environment steps done in this curriculum.
    pub steps: u64,
    /// Episodes that ended during the rollout.
    pub episodes: u32,
    /// Mean undiscounted reward of those episodes (NaN when none ended).
    pub mean_episode_reward: f32,
    /// Fraction of those episodes that succeeded (NaN when none ended).
    pub success_rate: f32,
    /// Fraction that ended in a collision.
    pub collision_rate: f32,
    /// Mean clipped-surrogate loss.
    pub policy_loss: f32,
    /// Mean value loss.
    pub value_loss: f32,
    /// Mean entropy of the policy.
    pub entropy: f32,
    /// Mean approximate KL between old and new policy.
    pub approx_kl: f32,
    /// Fraction of rows whose ratio was clipped.
    pub clip_fraction: f32,
    /// Learning rate used.
    pub learning_rate: f32,
    /// Weight of the cloning term used (0 once annealed).
    pub bc_weight: f32,
    /// Mean cloning loss, `-log pi(a_teacher | s)` (0 without cloning).
    pub bc_loss: f32,
    /// Environment steps per second over the update (collection + learning).
    pub steps_per_s: f32,
    /// Seconds spent collecting.
    pub collect_s: f32,
    /// Seconds spent learning.
    pub learn_s: f32,
}

/// Everything needed to carry on training later.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// The policy, on normalised observations ([`TrainState::policy`] takes raw ones).
    pub actor: MlpWeights,
    /// The value network, on normalised observations.
    pub critic: MlpWeights,
    /// The observation normalisation both networks see (the identity in
    /// checkpoints from before it).
    #[serde(default)]
    pub obs_norm: ObsNorm,
    /// The policy's optimiser.
    pub adam_actor: Adam,
    /// The value network's optimiser.
    pub adam_critic: Adam,
    /// Environment steps done in this curriculum.
    pub steps: u64,
    /// Updates done.
    pub updates: u64,
    /// Per-environment action samplers.
    pub samplers: Vec<SplitMix64>,
}

impl TrainState {
    /// Fresh networks (the policy's last layer scaled down, so it starts
    /// near uniform) or the given ones, taken as they are on normalised
    /// observations (a curriculum carrying on from the previous one's
    /// networks in normalised units: the same function of each
    /// curriculum's own normalised input, not of the raw one), fresh
    /// optimisers, counters at zero.
    pub fn new(init: Option<(MlpWeights, MlpWeights)>, envs: usize, seed: u64, obs_norm: ObsNorm) -> Self {
        let (actor, critic) = init.unwrap_or_else(|| {
            (
                init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, ACT_DIM], 0.01, seed ^ 0xA),
                init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, 1], 1.0, seed ^ 0xC),
            )
        });
        Self {
            obs_norm,
            adam_actor: Adam::new(&actor),
            adam_critic: Adam::new(&critic),
            actor,
            critic,
            steps: 0,
            updates: 0,
            samplers: (0..envs)
                .map(|e| SplitMix64::new(seed ^ 0x5A3F_0000 ^ ((e as u64) << 20)))
                .collect(),
        }
    }

    /// The policy on raw observations (what is exported; the next
    /// curriculum carries on from [`TrainState::actor`] itself).
    pub fn policy(&self) -> MlpWeights {
        self.obs_norm.fold(&self.actor)
    }

    /// Checks the networks' shapes and the optimisers and samplers against them.
    pub fn validate(&self, envs: usize) -> Result<(), String> {
        self.obs_norm.validate()?;
        self.actor.validate_policy().map_err(|e| format!("policy: {e}"))?;
        let c = &self.critic;
        let shape: Vec<(usize, usize)> = c.layers.iter().map(|l| (l.in_dim, l.out_dim)).collect();
        if shape != [(OBS_DIM, HIDDEN), (HIDDEN, HIDDEN), (HIDDEN, 1)]
            || c.layers
                .iter()
                .any(|l| l.w.len() != l.in_dim * l.out_dim || l.b.len() != l.out_dim)
        {
            return Err(format!(
                "value network: layers {shape:?}, want {OBS_DIM} -> {HIDDEN} -> {HIDDEN} -> 1"
            ));
        }
        if !c.layers.iter().all(|l| l.w.iter().chain(&l.b).all(|v| v.is_finite())) {
            return Err("value network: a non-finite weight".into());
        }
        if !self.adam_actor.fits(&self.actor) || !self.adam_critic.fits(&self.critic) {
            return Err("optimiser state does not fit the networks".into());
        }
        if self.samplers.len() != envs {
            return Err(format!("{} samplers for {envs} environments", self.samplers.len()));
        }
        Ok(())
    }
}

/// The rollout buffer, step-major (`t * envs + e`).
#[derive(Debug, Default)]
struct Rollout {
    obs: Vec<f32>,
    actions: Vec<u8>,
    logp: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    /// The teacher's actions (empty when cloning is off).
    expert: Vec<u8>,
}

/// Runs PPO on one curriculum.
#[derive(Debug)]
pub struct Trainer {
    cfg: PpoConfig,
    envs: VecEnv,
    /// The learning state (networks, optimisers, counters).
    pub state: TrainState,
    max_steps: u64,
    seed: u64,
    threads: usize,
    workspaces: Vec<Workspace>,
    ep_reward: Vec<f32>,
    rollout: Rollout,
}

/// Runs `f` over `n` rows split in `threads` contiguous chunks.
fn forward_rows(net: &MlpWeights, x: &[f32], n: usize, threads: usize, acts: &mut [Activations], out: &mut Vec<f32>) {
    let out_dim = net.layers.last().map_or(0, |l| l.out_dim);
    let per = n.div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (i, act) in acts.iter_mut().enumerate().take(threads.max(1)) {
            let lo = (i * per).min(n);
            let hi = ((i + 1) * per).min(n);
            s.spawn(move || net::forward(net, &x[lo * OBS_DIM..hi * OBS_DIM], hi - lo, act));
        }
    });
    out.clear();
    for act in acts.iter().take(threads.max(1)) {
        out.extend_from_slice(&act.output()[..act.n * out_dim]);
    }
}

impl Trainer {
    /// A trainer of `spec` over `pool` with `cfg`, for `max_steps` steps,
    /// seeded, on `threads` threads (0: all cores), from `state` (fresh or a
    /// checkpoint's, whose step count it carries on from).
    pub fn new(
        pool: Arc<TaskPool>,
        spec: EnvSpec,
        cfg: PpoConfig,
        max_steps: u64,
        seed: u64,
        threads: usize,
        state: TrainState,
    ) -> Result<Self, EnvError> {
        let n = cfg.envs();
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, core::num::NonZeroUsize::get)
        } else {
            threads
        };
        state.validate(n).map_err(EnvError::Scenes)?;
        // a resumed run draws fresh episodes: the env seed moves with the update count
        let env_seed = seed ^ state.updates.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let mut envs = VecEnv::new(pool, spec, n, threads, env_seed);
        envs.reset()?;
        let workspaces = (0..threads)
            .map(|_| Workspace::new(&state.actor, &state.critic))
            .collect();
        Ok(Self {
            cfg,
            envs,
            state,
            max_steps,
            seed,
            threads,
            workspaces,
            ep_reward: vec![0.0; n],
            rollout: Rollout::default(),
        })
    }

    /// True when the step budget is spent.
    pub fn finished(&self) -> bool {
        self.state.steps >= self.max_steps
    }

    /// The cloning weight now: linear decay from `bc.strength` to `bc.floor`
    /// over `bc.anneal_fraction` of the budget, `bc.floor` after.
    pub fn bc_weight(&self) -> f32 {
        self.cfg.bc.weight_at(self.state.steps, self.max_steps)
    }

    /// The learning rate now (linear decay to zero at the budget).
    pub fn learning_rate(&self) -> f32 {
        let left = 1.0 - self.state.steps as f64 / self.max_steps.max(1) as f64;
        (f64::from(self.cfg.ppo.learning_rate) * left.max(0.0)) as f32
    }

    /// One update: collect, then learn.
    pub fn update(&mut self) -> Result<UpdateStats, EnvError> {
        let t0 = Instant::now();
        let mut stats = self.collect()?;
        let collect_s = t0.elapsed().as_secs_f32();
        let t1 = Instant::now();
        self.learn(&mut stats);
        stats.learn_s = t1.elapsed().as_secs_f32();
        stats.collect_s = collect_s;
        let steps = self.cfg.ppo.buffer_size as f32;
        stats.steps_per_s = steps / t0.elapsed().as_secs_f32().max(1e-9);
        self.state.updates += 1;
        stats.update = self.state.updates;
        stats.steps = self.state.steps;
        Ok(stats)
    }

    fn collect(&mut self) -> Result<UpdateStats, EnvError> {
        let n = self.envs.len();
        let horizon = self.cfg.ppo.time_horizon;
        let gamma = self.cfg.ppo.gamma;
        let label = self.bc_weight() > 0.0;
        let r = &mut self.rollout;
        r.obs.clear();
        r.actions.clear();
        r.logp.clear();
        r.values.clear();
        r.rewards.clear();
        r.dones.clear();
        r.expert.clear();
        let mut teacher = vec![0u8; n * ACTION_SLOTS];
        let mut acts = vec![Activations::default(); self.threads];
        let mut logits = Vec::new();
        let mut values = Vec::new();
        let mut actions = vec![0u8; n * ACTION_SLOTS];
        let (mut episodes, mut reward_sum, mut successes, mut collisions) = (0u32, 0.0f64, 0u32, 0u32);
        let mut obs = Vec::new();
        for t in 0..horizon {
            self.state.obs_norm.apply_rows(self.envs.obs(), &mut obs);
            forward_rows(&self.state.actor, &obs, n, self.threads, &mut acts, &mut logits);
            forward_rows(&self.state.critic, &obs, n, self.threads, &mut acts, &mut values);
            for e in 0..n {
                let z = &logits[e * ACT_DIM..(e + 1) * ACT_DIM];
                let a = &mut actions[e * ACTION_SLOTS..(e + 1) * ACTION_SLOTS];
                heads::sample(z, &mut self.state.samplers[e], a);
                r.logp.push(heads::log_prob(z, a));
            }
            if label {
                let every = self.cfg.bc.label_every.max(1);
                if t % every == 0 {
                    label_states(self.envs.envs(), self.threads, &mut teacher);
                } else {
                    teacher.fill(super::ppo::UNLABELLED);
                }
                r.expert.extend_from_slice(&teacher);
            }
            self.envs.step(&actions)?;
            let mut rewards = self.envs.rewards().to_vec();
            let truncated: Vec<usize> = (0..n).filter(|&e| self.envs.infos()[e].truncated).collect();
            if !truncated.is_empty() {
                // bootstrap a truncated episode from its final observation
                let raw: Vec<f32> = truncated
                    .iter()
                    .flat_map(|&e| self.envs.final_obs()[e * OBS_DIM..(e + 1) * OBS_DIM].iter().copied())
                    .collect();
                let mut fin = Vec::new();
                self.state.obs_norm.apply_rows(&raw, &mut fin);
                let mut act = Activations::default();
                net::forward(&self.state.critic, &fin, truncated.len(), &mut act);
                for (k, &e) in truncated.iter().enumerate() {
                    rewards[e] += gamma * act.output()[k];
                }
            }
            for e in 0..n {
                self.ep_reward[e] += self.envs.rewards()[e];
                if self.envs.dones()[e] {
                    let info = self.envs.infos()[e];
                    episodes += 1;
                    reward_sum += f64::from(self.ep_reward[e]);
                    successes += u32::from(info.success);
                    collisions += u32::from(info.collided);
                    self.ep_reward[e] = 0.0;
                }
            }
            r.obs.extend_from_slice(&obs);
            r.actions.extend_from_slice(&actions);
            r.values.extend_from_slice(&values);
            r.rewards.extend_from_slice(&rewards);
            r.dones.extend_from_slice(self.envs.dones());
        }
        self.state.steps += (n * horizon) as u64;
        let nan_if_none = |v: f64| {
            if episodes == 0 {
                f32::NAN
            } else {
                (v / f64::from(episodes)) as f32
            }
        };
        Ok(UpdateStats {
            episodes,
            mean_episode_reward: nan_if_none(reward_sum),
            success_rate: nan_if_none(f64::from(successes)),
            collision_rate: nan_if_none(f64::from(collisions)),
            ..UpdateStats::default()
        })
    }

    fn learn(&mut self, stats: &mut UpdateStats) {
        let n = self.envs.len();
        let p = self.cfg.ppo;
        let lr = self.learning_rate();
        stats.learning_rate = lr;
        let mut acts = vec![Activations::default(); self.threads];
        let mut last_values = Vec::new();
        let mut last_obs = Vec::new();
        self.state.obs_norm.apply_rows(self.envs.obs(), &mut last_obs);
        forward_rows(
            &self.state.critic,
            &last_obs,
            n,
            self.threads,
            &mut acts,
            &mut last_values,
        );
        let r = &self.rollout;
        let (adv, returns) = gae(&r.rewards, &r.values, &r.dones, &last_values, n, p.gamma, p.lambda);
        let total = adv.len();
        let mut order: Vec<usize> = (0..total).collect();
        let with_bc = r.expert.len() == r.actions.len() && !r.expert.is_empty();
        let s = LossSettings {
            epsilon: p.epsilon,
            beta: p.beta,
            value_coef: self.cfg.extra.value_coef,
            bc_coef: if with_bc { self.bc_weight() } else { 0.0 },
        };
        stats.bc_weight = s.bc_coef;
        let mut mb = Minibatch::default();
        let mut sums = super::ppo::LossSums::default();
        let mut rows = 0usize;
        for epoch in 0..p.num_epoch {
            let mut rng = SplitMix64::new(self.seed ^ (self.state.updates << 8) ^ epoch as u64);
            for i in (1..total).rev() {
                let j = (rng.next_u64() % (i as u64 + 1)) as usize;
                order.swap(i, j);
            }
            for chunk in order.chunks(p.batch_size) {
                mb.obs.clear();
                mb.actions.clear();
                mb.old_logp.clear();
                mb.adv.clear();
                mb.returns.clear();
                mb.expert_actions.clear();
                for &k in chunk {
                    if with_bc {
                        mb.expert_actions
                            .extend_from_slice(&r.expert[k * ACTION_SLOTS..(k + 1) * ACTION_SLOTS]);
                    }
                    mb.obs.extend_from_slice(&r.obs[k * OBS_DIM..(k + 1) * OBS_DIM]);
                    mb.actions
                        .extend_from_slice(&r.actions[k * ACTION_SLOTS..(k + 1) * ACTION_SLOTS]);
                    mb.old_logp.push(r.logp[k]);
                    mb.adv.push(adv[k]);
                    mb.returns.push(returns[k]);
                }
                if self.cfg.extra.normalize_advantages && chunk.len() > 1 {
                    let m = mb.adv.iter().map(|&v| f64::from(v)).sum::<f64>() / chunk.len() as f64;
                    let var = mb.adv.iter().map(|&v| (f64::from(v) - m).powi(2)).sum::<f64>() / chunk.len() as f64;
                    let sd = var.sqrt() + 1e-8;
                    mb.adv.iter_mut().for_each(|v| *v = ((f64::from(*v) - m) / sd) as f32);
                }
                let b = minibatch_grads(&self.state.actor, &self.state.critic, &mb, &s, &mut self.workspaces);
                sums.policy += b.policy;
                sums.value += b.value;
                sums.entropy += b.entropy;
                sums.approx_kl += b.approx_kl;
                sums.clipped += b.clipped;
                sums.bc += b.bc;
                rows += chunk.len();
                if let Some(ws) = self.workspaces.first_mut() {
                    clip(&mut ws.actor_grads, self.cfg.extra.max_grad_norm);
                    clip(&mut ws.critic_grads, self.cfg.extra.max_grad_norm);
                    self.state.adam_actor.step(&mut self.state.actor, &ws.actor_grads, lr);
                    self.state
                        .adam_critic
                        .step(&mut self.state.critic, &ws.critic_grads, lr);
                }
            }
        }
        let k = rows.max(1) as f64;
        stats.policy_loss = (sums.policy / k) as f32;
        stats.value_loss = (sums.value / k) as f32;
        stats.entropy = (sums.entropy / k) as f32;
        stats.approx_kl = (sums.approx_kl / k) as f32;
        stats.clip_fraction = (sums.clipped / k) as f32;
        stats.bc_loss = (sums.bc / k) as f32;
    }
}

/// The teacher's action for every environment, on `threads` threads.
fn label_states(envs: &[Env], threads: usize, out: &mut [u8]) {
    let per = envs.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (chunk, dst) in envs.chunks(per).zip(out.chunks_mut(per * ACTION_SLOTS)) {
            s.spawn(move || {
                for (e, d) in chunk.iter().zip(dst.chunks_mut(ACTION_SLOTS)) {
                    d.copy_from_slice(&expert_action(e));
                }
            });
        }
    });
}

fn clip(g: &mut Grads, max_norm: f32) {
    let norm = g.norm();
    if norm > max_norm && norm.is_finite() {
        g.scale(max_norm / norm);
    }
}

impl Trainer {
    /// Up to `n` raw observations of the last rollout, evenly spread (int8 calibration).
    pub fn calibration_observations(&self, n: usize) -> Vec<[f32; OBS_DIM]> {
        let rows = self.rollout.obs.len() / OBS_DIM;
        let stride = rows.div_ceil(n.max(1)).max(1);
        let norm = &self.state.obs_norm;
        (0..rows)
            .step_by(stride)
            .map(|r| {
                let mut x = [0.0f32; OBS_DIM];
                let z = &self.rollout.obs[r * OBS_DIM..(r + 1) * OBS_DIM];
                for (i, v) in x.iter_mut().enumerate() {
                    *v = z[i] / norm.inv_std[i] + norm.mean[i];
                }
                x
            })
            .collect()
    }
}
