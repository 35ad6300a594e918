//! A seeded sampler for stochastic rollouts: PCG32 (O'Neill's XSH-RR
//! variant) and a softmax draw per action group.

use twinarm_shared::{ACT_DIM, GRIPPER_CHOICES, JOINT_CHOICES, JOINT_COUNT};

use super::network::PolicyAction;

/// PCG32 (XSH-RR, 64-bit state): small, fast and deterministic for a seed and stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    const MULTIPLIER: u64 = 6_364_136_223_846_793_005;

    /// A generator for `seed` on stream `stream` (different streams give
    /// independent sequences for the same seed).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = Self {
            state: 0,
            inc: (stream << 1) | 1,
        };
        let _ = rng.next_u32();
        rng.state = rng.state.wrapping_add(seed);
        let _ = rng.next_u32();
        rng
    }

    /// The next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MULTIPLIER).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)`, 24 random bits.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}

/// Draws an index from `softmax(logits)`. Non-finite logits count as
/// impossible; if none is finite, index 0.
pub fn sample_softmax(logits: &[f32], rng: &mut Pcg32) -> usize {
    let mut max = f32::NEG_INFINITY;
    for &v in logits {
        if v.is_finite() && v > max {
            max = v;
        }
    }
    if max == f32::NEG_INFINITY {
        return 0;
    }
    let weight = |v: f32| if v.is_finite() { libm::expf(v - max) } else { 0.0 };
    let total: f32 = logits.iter().map(|&v| weight(v)).sum();
    let u = rng.next_f32() * total;
    let mut cumulative = 0.0;
    let mut last_possible = 0;
    for (i, &v) in logits.iter().enumerate() {
        let w = weight(v);
        if w > 0.0 {
            last_possible = i;
            cumulative += w;
            if u < cumulative {
                return i;
            }
        }
    }
    // rounding left u at or above the sum: the last choice with weight
    last_possible
}

/// Samples one action from `logits`: each joint's three logits and the two
/// gripper logits are independent categorical distributions.
pub fn sample_action(logits: &[f32; ACT_DIM], rng: &mut Pcg32) -> PolicyAction {
    let mut joints = [1_u8; JOINT_COUNT];
    for (j, c) in joints.iter_mut().enumerate() {
        *c = sample_softmax(&logits[j * JOINT_CHOICES..(j + 1) * JOINT_CHOICES], rng) as u8;
    }
    let g0 = JOINT_COUNT * JOINT_CHOICES;
    let gripper = sample_softmax(&logits[g0..g0 + GRIPPER_CHOICES], rng) as u8;
    PolicyAction::from_choices(joints, gripper)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pcg32_matches_the_reference_sequence() {
        // pcg32_random_r demo (pcg-c-basic): seed 42, stream 54
        let mut rng = Pcg32::new(42, 54);
        let first: [u32; 3] = [rng.next_u32(), rng.next_u32(), rng.next_u32()];
        assert_eq!(first, [0xa15c_02b7, 0x7b47_f409, 0xba1d_3330]);
    }

    #[test]
    fn sampling_follows_the_softmax() {
        let mut rng = Pcg32::new(7, 0);
        let logits = [0.0, 2.0_f32.ln(), f32::NAN];
        let mut counts = [0_u32; 3];
        for _ in 0..30_000 {
            counts[sample_softmax(&logits, &mut rng)] += 1;
        }
        assert_eq!(counts[2], 0);
        let ratio = f64::from(counts[1]) / f64::from(counts[0]);
        assert!((ratio - 2.0).abs() < 0.1, "ratio {ratio}");
    }

    #[test]
    fn same_seed_same_actions() {
        let logits = [0.1; ACT_DIM];
        let (mut a, mut b) = (Pcg32::new(3, 1), Pcg32::new(3, 1));
        for _ in 0..100 {
            assert_eq!(sample_action(&logits, &mut a), sample_action(&logits, &mut b));
        }
    }
}
