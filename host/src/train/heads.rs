//! The policy's action distribution: seven independent categoricals over
//! the logits (six joints of three choices, the gripper of two; the layout
//! of [`twinarm_shared::ACT_DIM`]). Log-probabilities, entropy, their
//! gradients with respect to the logits, and seeded sampling.

use twinarm_shared::{ACT_DIM, GRIPPER_CHOICES, JOINT_CHOICES};

use crate::env::ACTION_SLOTS;
use crate::sampling::SplitMix64;

/// `(first logit, choices)` of each head.
pub const HEADS: [(usize, usize); ACTION_SLOTS] = {
    let mut h = [(0, 0); ACTION_SLOTS];
    let mut k = 0;
    while k < 6 {
        h[k] = (k * JOINT_CHOICES, JOINT_CHOICES);
        k += 1;
    }
    h[6] = (6 * JOINT_CHOICES, GRIPPER_CHOICES);
    h
};

/// Softmax of one head, numerically stable; `out` gets the probabilities.
fn softmax(z: &[f32], out: &mut [f32]) {
    let m = z.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    let mut s = 0.0;
    for (o, &v) in out.iter_mut().zip(z) {
        *o = (v - m).exp();
        s += *o;
    }
    for o in out.iter_mut() {
        *o /= s;
    }
}

/// Probabilities of every head for one row of logits.
pub fn probs(logits: &[f32]) -> [f32; ACT_DIM] {
    let mut p = [0.0; ACT_DIM];
    for &(s, c) in &HEADS {
        softmax(&logits[s..s + c], &mut p[s..s + c]);
    }
    p
}

/// `log pi(action)`, the sum over heads.
pub fn log_prob(logits: &[f32], action: &[u8]) -> f32 {
    let p = probs(logits);
    HEADS
        .iter()
        .zip(action)
        .map(|(&(s, _), &a)| p[s + usize::from(a)].max(1e-30).ln())
        .sum()
}

/// The entropy, summed over heads.
pub fn entropy(logits: &[f32]) -> f32 {
    let p = probs(logits);
    -p.iter().map(|&v| if v > 0.0 { v * v.ln() } else { 0.0 }).sum::<f32>()
}

/// Log-probability and entropy of `action`, with the gradient of
/// `coef_logp * log pi(a) + coef_ent * H` with respect to the logits added to `grad`.
pub fn logp_entropy_grad(logits: &[f32], action: &[u8], coef_logp: f32, coef_ent: f32, grad: &mut [f32]) -> (f32, f32) {
    let p = probs(logits);
    let mut logp = 0.0;
    let mut ent = 0.0;
    for (&(s, c), &a) in HEADS.iter().zip(action) {
        let ph = &p[s..s + c];
        let h: f32 = -ph.iter().map(|&v| if v > 0.0 { v * v.ln() } else { 0.0 }).sum::<f32>();
        logp += ph[usize::from(a)].max(1e-30).ln();
        ent += h;
        for (i, &pi) in ph.iter().enumerate() {
            let onehot = if i == usize::from(a) { 1.0 } else { 0.0 };
            // d log p_a / d z_i = 1[i = a] - p_i; d H / d z_i = -p_i (log p_i + H)
            let dlogp = onehot - pi;
            let dent = if pi > 0.0 { -pi * (pi.ln() + h) } else { 0.0 };
            grad[s + i] += coef_logp * dlogp + coef_ent * dent;
        }
    }
    (logp, ent)
}

/// Draws an action from the logits (one uniform per head, inverse CDF).
pub fn sample(logits: &[f32], rng: &mut SplitMix64, action: &mut [u8]) {
    let p = probs(logits);
    for (&(s, c), a) in HEADS.iter().zip(action.iter_mut()) {
        let u = rng.uniform(0.0, 1.0) as f32;
        let mut acc = 0.0;
        let mut pick = c - 1;
        for i in 0..c {
            acc += p[s + i];
            if u < acc {
                pick = i;
                break;
            }
        }
        *a = pick as u8;
    }
}

/// The most likely action (the first maximum per head).
pub fn greedy(logits: &[f32], action: &mut [u8]) {
    for (&(s, c), a) in HEADS.iter().zip(action.iter_mut()) {
        let mut best = 0;
        for i in 1..c {
            if logits[s + i] > logits[s + best] {
                best = i;
            }
        }
        *a = best as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn logits(seed: u64) -> Vec<f32> {
        let mut r = SplitMix64::new(seed);
        (0..ACT_DIM).map(|_| r.uniform(-2.0, 2.0) as f32).collect()
    }

    #[test]
    fn uniform_logits_have_the_maximum_entropy_and_equal_probabilities() {
        let z = [0.0; ACT_DIM];
        let want = 6.0 * 3f32.ln() + 2f32.ln();
        assert!((entropy(&z) - want).abs() < 1e-5);
        let a = [0, 1, 2, 0, 1, 2, 1];
        assert!((log_prob(&z, &a) + want).abs() < 1e-5);
    }

    #[test]
    fn gradients_match_finite_differences() {
        for seed in 0..5 {
            let z = logits(seed);
            let a = [2u8, 0, 1, 1, 2, 0, 1];
            let mut g = [0.0; ACT_DIM];
            logp_entropy_grad(&z, &a, 0.7, -0.3, &mut g);
            for i in 0..ACT_DIM {
                let f = |d: f32| {
                    let mut y = z.clone();
                    y[i] += d;
                    f64::from(0.7 * log_prob(&y, &a) - 0.3 * entropy(&y))
                };
                let fd = (f(1e-3) - f(-1e-3)) / 2e-3;
                assert!((fd - f64::from(g[i])).abs() < 2e-3, "logit {i}: {fd} vs {}", g[i]);
            }
        }
    }

    #[test]
    fn sampling_follows_the_probabilities() {
        let mut z = [0.0f32; ACT_DIM];
        z[2] = 2f32.ln() + 1f32.ln(); // head 0: weights 1, 1, 2 -> p = 0.25, 0.25, 0.5
        let mut rng = SplitMix64::new(9);
        let mut counts = [0u32; 3];
        let mut a = [0u8; ACTION_SLOTS];
        for _ in 0..40_000 {
            sample(&z, &mut rng, &mut a);
            counts[usize::from(a[0])] += 1;
        }
        let f2 = f64::from(counts[2]) / 40_000.0;
        assert!((f2 - 0.5).abs() < 0.015, "{counts:?}");
        greedy(&z, &mut a);
        assert_eq!(a[0], 2);
    }
}
