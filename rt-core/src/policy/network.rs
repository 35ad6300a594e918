//! The int8 policy network: fixed-size arrays, an allocation-free integer
//! forward pass, and the greedy action.
//!
//! Each layer does, in this order and nothing else (the arithmetic of the
//! int8 ONNX graph that tract runs, so both give the same bits):
//! 1. quantise the input: `q = clamp(round_half_even(x * (1 / input_scale)) as i32, -128, 127)`
//!    (a NaN becomes 0, as a saturating float-to-int cast makes it);
//! 2. `acc_j = sum_i q_i * w_ji` in `i32` (exact, so the order is irrelevant);
//! 3. `y_j = (acc_j as f32) * out_scale_j + bias_j`, two f32 roundings (no fused multiply-add);
//! 4. ReLU on the hidden layers; the last layer's `y` are the logits.

use twinarm_shared::{ACT_DIM, GRIPPER_CHOICES, HIDDEN, JOINT_CHOICES, JOINT_COUNT, OBS_DIM};

/// One int8 dense layer, `IN` inputs and `OUT` outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Int8Layer<const IN: usize, const OUT: usize> {
    /// Scale of this layer's quantised input: `x ~ q * input_scale`; finite and > 0.
    pub input_scale: f32,
    /// Weights, symmetric int8 (zero point 0), `weights[out][in]`.
    pub weights: [[i8; IN]; OUT],
    /// Per output: `input_scale * weight_scale_j` (the dequantisation multiplier of the `i32` sums).
    pub out_scale: [f32; OUT],
    /// Per output bias, float.
    pub bias: [f32; OUT],
}

impl<const IN: usize, const OUT: usize> Int8Layer<IN, OUT> {
    /// A layer of zeros with input scale 1.
    pub const ZERO: Self = Self {
        input_scale: 1.0,
        weights: [[0; IN]; OUT],
        out_scale: [0.0; OUT],
        bias: [0.0; OUT],
    };

    /// Quantises `x` into `q` with this layer's input scale (int8 values,
    /// held widened to `i16` for the dot products).
    #[inline]
    pub fn quantize_input(&self, x: &[f32; IN], q: &mut [i16; IN]) {
        let inv = 1.0 / self.input_scale;
        for (qi, &xi) in q.iter_mut().zip(x.iter()) {
            *qi = i16::from(quantize(xi, inv));
        }
    }

    /// `y = dequantise(W q) + b` (no activation).
    #[inline]
    pub fn affine(&self, q: &[i16; IN], y: &mut [f32; OUT]) {
        for (((yj, row), &s), &b) in y
            .iter_mut()
            .zip(self.weights.iter())
            .zip(self.out_scale.iter())
            .zip(self.bias.iter())
        {
            let acc = dot_i8(row, q);
            *yj = (acc as f32) * s + b;
        }
    }
}

/// `sum q_i w_i` in `i32`, exact (|q w| <= 2^14, so any `IN` up to 2^17
/// fits), hence independent of the order. Sixteen independent lane sums let
/// the compiler vectorise with multiply-add-pairs instructions (`pmaddwd`).
#[inline]
fn dot_i8<const IN: usize>(w: &[i8; IN], q: &[i16; IN]) -> i32 {
    const LANES: usize = 16;
    let mut lanes = [0_i32; LANES];
    let (wc, qc) = (w.chunks_exact(LANES), q.chunks_exact(LANES));
    let (wr, qr) = (wc.remainder(), qc.remainder());
    for (a, b) in wc.zip(qc) {
        for ((l, &x), &y) in lanes.iter_mut().zip(a).zip(b) {
            *l += i32::from(x) * i32::from(y);
        }
    }
    let tail: i32 = wr.iter().zip(qr).map(|(&a, &b)| i32::from(a) * i32::from(b)).sum();
    lanes.iter().sum::<i32>() + tail
}

/// `clamp(round_half_even(x * inv_scale), -128, 127)`; NaN gives 0.
///
/// Clamping first to the (integer) bounds does not change the result, and
/// for |v| <= 128 adding and subtracting 2^23 rounds half to even exactly
/// (IEEE round-to-nearest-even, which Rust guarantees).
#[inline]
pub fn quantize(x: f32, inv_scale: f32) -> i8 {
    const TOINT: f32 = 8_388_608.0; // 2^23
    let v = (x * inv_scale).clamp(-128.0, 127.0);
    let r = if v >= 0.0 {
        (v + TOINT) - TOINT
    } else {
        (v - TOINT) + TOINT
    };
    // NaN stayed NaN through both; `as` turns it into 0
    r as i8
}

/// The policy MLP in int8: `OBS_DIM -> HIDDEN -> ReLU -> HIDDEN -> ReLU -> ACT_DIM`.
#[derive(Clone, Debug, PartialEq)]
pub struct Int8Policy {
    /// Observation to the first hidden layer.
    pub l1: Int8Layer<OBS_DIM, HIDDEN>,
    /// First hidden layer to the second.
    pub l2: Int8Layer<HIDDEN, HIDDEN>,
    /// Second hidden layer to the logits.
    pub l3: Int8Layer<HIDDEN, ACT_DIM>,
}

impl Int8Policy {
    /// A network of zeros (all logits 0); a buffer to decode a blob into.
    pub const ZERO: Self = Self {
        l1: Int8Layer::ZERO,
        l2: Int8Layer::ZERO,
        l3: Int8Layer::ZERO,
    };

    /// The logits for `obs`. Allocation-free, bounded work, never panics; a
    /// NaN observation component is quantised to 0.
    pub fn forward(&self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        let mut q0 = [0_i16; OBS_DIM];
        let mut h = [0.0_f32; HIDDEN];
        let mut qh = [0_i16; HIDDEN];
        let mut logits = [0.0_f32; ACT_DIM];
        self.l1.quantize_input(obs, &mut q0);
        self.l1.affine(&q0, &mut h);
        relu(&mut h);
        self.l2.quantize_input(&h, &mut qh);
        self.l2.affine(&qh, &mut h);
        relu(&mut h);
        self.l3.quantize_input(&h, &mut qh);
        self.l3.affine(&qh, &mut logits);
        logits
    }
}

/// `max(x, 0)` in place, as ONNX Relu (a NaN stays NaN, then quantises to 0).
#[inline]
fn relu<const N: usize>(x: &mut [f32; N]) {
    for v in x.iter_mut() {
        if *v < 0.0 {
            *v = 0.0;
        }
    }
}

/// One policy action (paper eq. 6): each joint -1, 0 or +1 step, gripper open or close.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PolicyAction {
    /// Per joint: -1, 0 or +1 (times [`twinarm_shared::JOINT_STEP_RAD`]).
    pub joint_steps: [i8; JOINT_COUNT],
    /// The gripper closes (`true`) or opens.
    pub gripper_close: bool,
}

impl PolicyAction {
    /// The action of the choice indices: per joint 0, 1, 2 for -1, 0, +1; gripper 0 open, 1 close.
    pub fn from_choices(joints: [u8; JOINT_COUNT], gripper: u8) -> Self {
        let mut joint_steps = [0_i8; JOINT_COUNT];
        for (s, &c) in joint_steps.iter_mut().zip(joints.iter()) {
            *s = match c {
                0 => -1,
                1 => 0,
                _ => 1,
            };
        }
        Self {
            joint_steps,
            gripper_close: gripper != 0,
        }
    }
}

/// The index of the largest of `xs` (the first on ties; NaN never wins; 0 if all NaN or empty).
#[inline]
pub fn argmax(xs: &[f32]) -> usize {
    let mut best = 0;
    let mut best_v = f32::NEG_INFINITY;
    for (i, &v) in xs.iter().enumerate() {
        if v > best_v {
            best = i;
            best_v = v;
        }
    }
    best
}

/// The greedy action of `logits`: per joint the largest of its three logits,
/// and the larger gripper logit.
pub fn greedy_action(logits: &[f32; ACT_DIM]) -> PolicyAction {
    let mut joints = [1_u8; JOINT_COUNT];
    for (j, c) in joints.iter_mut().enumerate() {
        let group = &logits[j * JOINT_CHOICES..(j + 1) * JOINT_CHOICES];
        *c = argmax(group) as u8;
    }
    let g0 = JOINT_COUNT * JOINT_CHOICES;
    let gripper = argmax(&logits[g0..g0 + GRIPPER_CHOICES]) as u8;
    PolicyAction::from_choices(joints, gripper)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantize_rounds_half_to_even_and_saturates() {
        assert_eq!(quantize(0.5, 1.0), 0);
        assert_eq!(quantize(1.5, 1.0), 2);
        assert_eq!(quantize(2.5, 1.0), 2);
        assert_eq!(quantize(-2.5, 1.0), -2);
        assert_eq!(quantize(1000.0, 1.0), 127);
        assert_eq!(quantize(-1000.0, 1.0), -128);
        assert_eq!(quantize(f32::NAN, 1.0), 0);
        assert_eq!(quantize(f32::INFINITY, 1.0), 127);
    }

    #[test]
    fn zero_network_gives_zero_logits_and_stays_action() {
        let logits = Int8Policy::ZERO.forward(&[0.3; OBS_DIM]);
        assert_eq!(logits, [0.0; ACT_DIM]);
        let a = greedy_action(&logits);
        assert_eq!(a.joint_steps, [-1; JOINT_COUNT]);
        assert!(!a.gripper_close);
    }

    #[test]
    fn greedy_action_takes_each_groups_largest_logit() {
        let mut logits = [0.0; ACT_DIM];
        logits[2] = 1.0; // joint 1: +1
        logits[4] = 1.0; // joint 2: 0
        logits[ACT_DIM - 1] = 1.0; // close
        let a = greedy_action(&logits);
        assert_eq!(a.joint_steps, [1, 0, -1, -1, -1, -1]);
        assert!(a.gripper_close);
    }
}
