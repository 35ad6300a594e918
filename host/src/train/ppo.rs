//! PPO's losses on one minibatch and their gradients (eq. 3-4): the clipped
//! surrogate with the entropy bonus for the policy, squared error for the
//! separate value network. Split over threads by rows; the per-thread
//! gradients are summed in thread order, so a thread count gives the same
//! bits every time.

use twinarm_shared::{ACT_DIM, OBS_DIM};

use super::heads;
use super::net::{self, Activations, Grads};
use crate::env::ACTION_SLOTS;
use crate::onnx::MlpWeights;

/// The rows of one minibatch, gathered contiguously.
#[derive(Clone, Debug, Default)]
pub struct Minibatch {
    /// Observations, `n x OBS_DIM`.
    pub obs: Vec<f32>,
    /// Actions, `n x ACTION_SLOTS`.
    pub actions: Vec<u8>,
    /// `log pi_old(a | s)`.
    pub old_logp: Vec<f32>,
    /// Advantages (normalised or not, as the trainer chose).
    pub adv: Vec<f32>,
    /// Value targets.
    pub returns: Vec<f32>,
    /// The teacher's actions, `n x ACTION_SLOTS` (empty: no cloning term;
    /// a row starting with [`UNLABELLED`]: none for that row).
    pub expert_actions: Vec<u8>,
}

impl Minibatch {
    /// `rows` rows of seeded random observations, actions, log-probabilities,
    /// advantages and returns (benchmarks and tests).
    pub fn random(rows: usize, seed: u64) -> Self {
        let mut r = crate::sampling::SplitMix64::new(seed);
        let mut mb = Self::default();
        for _ in 0..rows {
            mb.obs.extend((0..OBS_DIM).map(|_| r.uniform(-1.0, 1.0) as f32));
            mb.actions
                .extend((0..ACTION_SLOTS).map(|k| (r.next_u64() % if k < 6 { 3 } else { 2 }) as u8));
            mb.old_logp.push(r.uniform(-8.0, -6.0) as f32);
            mb.adv.push(r.uniform(-1.0, 1.0) as f32);
            mb.returns.push(r.uniform(-5.0, 5.0) as f32);
        }
        mb
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.old_logp.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.old_logp.is_empty()
    }
}

/// The first teacher action of a row the teacher did not label.
pub const UNLABELLED: u8 = u8::MAX;

/// Loss terms summed over rows (divide by the row count for means).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossSums {
    /// Clipped surrogate loss (negated objective).
    pub policy: f64,
    /// `0.5 (V - R)^2`.
    pub value: f64,
    /// Entropy.
    pub entropy: f64,
    /// Approximate KL, `(r - 1) - ln r`.
    pub approx_kl: f64,
    /// Rows where the ratio was clipped.
    pub clipped: f64,
    /// Cloning loss, `-log pi(a_teacher | s)`.
    pub bc: f64,
}

impl LossSums {
    fn add(&mut self, o: &LossSums) {
        self.policy += o.policy;
        self.value += o.value;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clipped += o.clipped;
        self.bc += o.bc;
    }
}

/// What the loss needs of the settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossSettings {
    /// Clip range.
    pub epsilon: f32,
    /// Entropy bonus.
    pub beta: f32,
    /// Value-loss weight.
    pub value_coef: f32,
    /// Weight of the behavioural-cloning term (0: none).
    pub bc_coef: f32,
}

/// One thread's buffers, reused across minibatches.
#[derive(Clone, Debug)]
pub struct Workspace {
    act_a: Activations,
    act_c: Activations,
    d_logits: Vec<f32>,
    d_value: Vec<f32>,
    scratch: (Vec<f32>, Vec<f32>),
    /// Policy gradients of this thread's rows.
    pub actor_grads: Grads,
    /// Value gradients of this thread's rows.
    pub critic_grads: Grads,
    sums: LossSums,
}

impl Workspace {
    /// Buffers for these networks.
    pub fn new(actor: &MlpWeights, critic: &MlpWeights) -> Self {
        Self {
            act_a: Activations::default(),
            act_c: Activations::default(),
            d_logits: Vec::new(),
            d_value: Vec::new(),
            scratch: Default::default(),
            actor_grads: Grads::zeros_like(actor),
            critic_grads: Grads::zeros_like(critic),
            sums: LossSums::default(),
        }
    }
}

/// Gradients of the minibatch losses on rows `rows` of `mb`; each row's
/// terms are weighted by `1 / total` (the whole minibatch's size).
fn rows_grads(
    actor: &MlpWeights,
    critic: &MlpWeights,
    mb: &Minibatch,
    rows: core::ops::Range<usize>,
    total: usize,
    s: &LossSettings,
    ws: &mut Workspace,
) {
    ws.actor_grads.clear();
    ws.critic_grads.clear();
    ws.sums = LossSums::default();
    let n = rows.len();
    if n == 0 {
        return;
    }
    let x = &mb.obs[rows.start * OBS_DIM..rows.end * OBS_DIM];
    let inv = 1.0 / total as f32;
    net::forward(actor, x, n, &mut ws.act_a);
    ws.d_logits.clear();
    ws.d_logits.resize(n * ACT_DIM, 0.0);
    for (k, r) in rows.clone().enumerate() {
        let logits = &ws.act_a.output()[k * ACT_DIM..(k + 1) * ACT_DIM];
        let action = &mb.actions[r * ACTION_SLOTS..(r + 1) * ACTION_SLOTS];
        let logp = heads::log_prob(logits, action);
        let ratio = (logp - mb.old_logp[r]).exp();
        let a = mb.adv[r];
        let clipped = ratio.clamp(1.0 - s.epsilon, 1.0 + s.epsilon);
        let objective = (ratio * a).min(clipped * a);
        let active = !((a > 0.0 && ratio > 1.0 + s.epsilon) || (a < 0.0 && ratio < 1.0 - s.epsilon));
        let coef_logp = if active { -ratio * a * inv } else { 0.0 };
        let (_, ent) = heads::logp_entropy_grad(
            logits,
            action,
            coef_logp,
            -s.beta * inv,
            &mut ws.d_logits[k * ACT_DIM..(k + 1) * ACT_DIM],
        );
        ws.sums.policy += f64::from(-objective);
        ws.sums.entropy += f64::from(ent);
        ws.sums.approx_kl += f64::from((ratio - 1.0) - (logp - mb.old_logp[r]));
        if !active || (ratio - clipped).abs() > 0.0 {
            ws.sums.clipped += 1.0;
        }
        if s.bc_coef > 0.0 && mb.expert_actions.len() == mb.len() * ACTION_SLOTS {
            let teacher = &mb.expert_actions[r * ACTION_SLOTS..(r + 1) * ACTION_SLOTS];
            if teacher[0] == UNLABELLED {
                continue;
            }
            let (lp, _) = heads::logp_entropy_grad(
                logits,
                teacher,
                -s.bc_coef * inv,
                0.0,
                &mut ws.d_logits[k * ACT_DIM..(k + 1) * ACT_DIM],
            );
            ws.sums.bc += f64::from(-lp);
        }
    }
    net::backward(actor, x, &ws.act_a, &ws.d_logits, &mut ws.actor_grads, &mut ws.scratch);
    net::forward(critic, x, n, &mut ws.act_c);
    ws.d_value.clear();
    for (k, r) in rows.enumerate() {
        let err = ws.act_c.output()[k] - mb.returns[r];
        ws.sums.value += f64::from(0.5 * err * err);
        ws.d_value.push(s.value_coef * err * inv);
    }
    net::backward(critic, x, &ws.act_c, &ws.d_value, &mut ws.critic_grads, &mut ws.scratch);
}

/// The minibatch's gradients, summed over `workspaces.len()` threads into
/// the first workspace's `actor_grads` / `critic_grads`; returns the loss sums.
pub fn minibatch_grads(
    actor: &MlpWeights,
    critic: &MlpWeights,
    mb: &Minibatch,
    s: &LossSettings,
    workspaces: &mut [Workspace],
) -> LossSums {
    let n = mb.len();
    let t = workspaces.len().max(1);
    let per = n.div_ceil(t);
    std::thread::scope(|scope| {
        let (first, rest) = workspaces.split_at_mut(1);
        for (i, ws) in rest.iter_mut().enumerate() {
            let lo = ((i + 1) * per).min(n);
            let hi = ((i + 2) * per).min(n);
            scope.spawn(move || rows_grads(actor, critic, mb, lo..hi, n, s, ws));
        }
        if let Some(ws) = first.first_mut() {
            rows_grads(actor, critic, mb, 0..per.min(n), n, s, ws);
        }
    });
    let (first, rest) = workspaces.split_at_mut(1);
    let mut sums = LossSums::default();
    if let Some(ws0) = first.first_mut() {
        sums = ws0.sums;
        for ws in rest.iter() {
            ws0.actor_grads.add(&ws.actor_grads);
            ws0.critic_grads.add(&ws.critic_grads);
            sums.add(&ws.sums);
        }
    }
    sums
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::sampling::SplitMix64;
    use crate::train::net::init_mlp;
    use twinarm_shared::HIDDEN;

    fn batch(n: usize, actor: &MlpWeights, seed: u64) -> Minibatch {
        let mut r = SplitMix64::new(seed);
        let mut mb = Minibatch::default();
        for _ in 0..n {
            let o: Vec<f32> = (0..OBS_DIM).map(|_| r.uniform(-1.0, 1.0) as f32).collect();
            let mut a = [0u8; ACTION_SLOTS];
            heads::sample(&actor.forward(&o), &mut r, &mut a);
            // old log-probabilities near the current ones, so some ratios clip
            let lp = heads::log_prob(&actor.forward(&o), &a) + r.uniform(-0.4, 0.4) as f32;
            mb.obs.extend_from_slice(&o);
            mb.actions.extend_from_slice(&a);
            mb.old_logp.push(lp);
            mb.adv.push(r.uniform(-2.0, 2.0) as f32);
            mb.returns.push(r.uniform(-5.0, 5.0) as f32);
            mb.expert_actions
                .extend((0..ACTION_SLOTS).map(|k| (r.next_u64() % if k < 6 { 3 } else { 2 }) as u8));
        }
        mb
    }

    /// The minibatch's total loss in f64, straight from the definitions.
    fn total_loss(actor: &MlpWeights, critic: &MlpWeights, mb: &Minibatch, s: &LossSettings) -> f64 {
        let n = mb.len();
        let mut l = 0.0f64;
        for r in 0..n {
            let o = &mb.obs[r * OBS_DIM..(r + 1) * OBS_DIM];
            let a = &mb.actions[r * ACTION_SLOTS..(r + 1) * ACTION_SLOTS];
            let z = actor.forward(o);
            let ratio = f64::from(heads::log_prob(&z, a) - mb.old_logp[r]).exp();
            let adv = f64::from(mb.adv[r]);
            let e = f64::from(s.epsilon);
            let obj = (ratio * adv).min(ratio.clamp(1.0 - e, 1.0 + e) * adv);
            let v = f64::from(critic.forward(o)[0]) - f64::from(mb.returns[r]);
            l += -obj - f64::from(s.beta) * f64::from(heads::entropy(&z)) + f64::from(s.value_coef) * 0.5 * v * v;
            if s.bc_coef > 0.0 {
                let t = &mb.expert_actions[r * ACTION_SLOTS..(r + 1) * ACTION_SLOTS];
                l -= f64::from(s.bc_coef) * f64::from(heads::log_prob(&z, t));
            }
        }
        l / n as f64
    }

    #[test]
    fn gradients_match_finite_differences_of_the_loss() {
        let actor = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, ACT_DIM], 1.0, 1);
        let critic = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, 1], 1.0, 2);
        let mb = batch(24, &actor, 3);
        let s = LossSettings {
            epsilon: 0.2,
            beta: 0.05,
            value_coef: 0.5,
            bc_coef: 0.7,
        };
        let mut ws = vec![Workspace::new(&actor, &critic)];
        minibatch_grads(&actor, &critic, &mb, &s, &mut ws);
        let (ga, gc) = (&ws[0].actor_grads, &ws[0].critic_grads);
        let eps = 2e-3;
        let mut checked = 0;
        for (k, idx) in [(2, 5), (2, 700), (1, 1000), (0, 17), (0, 3000)] {
            let mut p = actor.clone();
            p.layers[k].w[idx] += eps;
            let mut m = actor.clone();
            m.layers[k].w[idx] -= eps;
            let fd = (total_loss(&p, &critic, &mb, &s) - total_loss(&m, &critic, &mb, &s)) / f64::from(2.0 * eps);
            let an = f64::from(ga.layers[k].w[idx]);
            assert!(
                (fd - an).abs() < 2e-3 + 0.05 * fd.abs(),
                "actor layer {k} w{idx}: fd {fd} vs {an}"
            );
            checked += 1;
        }
        for (k, idx) in [(2, 7), (1, 300), (0, 40)] {
            let mut p = critic.clone();
            p.layers[k].w[idx] += eps;
            let mut m = critic.clone();
            m.layers[k].w[idx] -= eps;
            let fd = (total_loss(&actor, &p, &mb, &s) - total_loss(&actor, &m, &mb, &s)) / f64::from(2.0 * eps);
            let an = f64::from(gc.layers[k].w[idx]);
            assert!(
                (fd - an).abs() < 2e-3 + 0.05 * fd.abs(),
                "critic layer {k} w{idx}: fd {fd} vs {an}"
            );
            checked += 1;
        }
        assert_eq!(checked, 8);
    }

    #[test]
    fn two_threads_give_the_same_gradients_as_one_up_to_summation_order() {
        let actor = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, ACT_DIM], 0.5, 4);
        let critic = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, 1], 1.0, 5);
        let mb = batch(33, &actor, 6);
        let s = LossSettings {
            epsilon: 0.2,
            beta: 0.005,
            value_coef: 0.5,
            bc_coef: 0.3,
        };
        let mut one = vec![Workspace::new(&actor, &critic)];
        let mut two = vec![Workspace::new(&actor, &critic), Workspace::new(&actor, &critic)];
        let s1 = minibatch_grads(&actor, &critic, &mb, &s, &mut one);
        let s2 = minibatch_grads(&actor, &critic, &mb, &s, &mut two);
        assert!((s1.policy - s2.policy).abs() < 1e-4);
        let d: f32 = one[0].actor_grads.layers[0]
            .w
            .iter()
            .zip(&two[0].actor_grads.layers[0].w)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(d < 1e-5, "{d}");
        // and the same thread count twice gives the same bits
        let mut again = vec![Workspace::new(&actor, &critic), Workspace::new(&actor, &critic)];
        minibatch_grads(&actor, &critic, &mb, &s, &mut again);
        assert_eq!(again[0].actor_grads, two[0].actor_grads);
    }
}
