//! The int8 policy network: fixed-size arrays, an allocation-free integer
//! forward pass, and the greedy action.
//!
//! The observation is first centred and scaled per entry, in this order:
//! `u_i = x_i - obs_offset_i` (one f32 subtraction: the int8 graph's `Sub`),
//! then `u_i * obs_inv_scale_i` (one f32 multiply: its `Mul`, before the
//! first `QuantizeLinear`, whose scale is then 1), so each entry is resolved
//! at its own step around the midpoint of its calibration range (the offset
//! is folded into the first layer's bias). Then each layer does, in this
//! order and nothing else (the arithmetic of the int8 ONNX graph that tract
//! runs, so both give the same bits):
//! 1. quantise the input: `q = clamp(round_half_even(x * (1 / input_scale)) as i32, -128, 127)`
//!    (a NaN becomes 0, as a saturating float-to-int cast makes it);
//! 2. `acc_j = sum_i q_i * w_ji` in `i32` (exact, so the order is irrelevant);
//! 3. `y_j = (acc_j as f32) * out_scale_j + bias_j`, two f32 roundings (no fused multiply-add);
//! 4. ReLU on the hidden layers; the last layer's `y` are the logits.

use super::kernel;
use twinarm_shared::{ACT_DIM, GRIPPER_CHOICES, HIDDEN, JOINT_CHOICES, JOINT_COUNT, OBS_DIM};

/// One int8 dense layer, `IN` inputs and `OUT` outputs.
///
/// The weights are private: they live in the layout of the integer kernel
/// (widened to `i16`, input pairs interleaved: `2 * IN * OUT` bytes), set
/// at load time; read and write them with [`Int8Layer::weight`],
/// [`Int8Layer::set_weight`], [`Int8Layer::set_weights`] and
/// [`Int8Layer::weights_row_major`].
#[derive(Clone, Debug, PartialEq)]
pub struct Int8Layer<const IN: usize, const OUT: usize> {
    /// Scale of this layer's quantised input: `x ~ q * input_scale`; finite and > 0.
    pub input_scale: f32,
    /// Symmetric int8 weights (zero point 0), in the kernel's layout; every value fits `i8`.
    weights: [[i16; OUT]; IN],
    /// Per output: `input_scale * weight_scale_j` (the dequantisation multiplier of the `i32` sums).
    pub out_scale: [f32; OUT],
    /// Per output bias, float.
    pub bias: [f32; OUT],
}

impl<const IN: usize, const OUT: usize> Int8Layer<IN, OUT> {
    /// A layer of zeros with input scale 1.
    pub const ZERO: Self = Self {
        input_scale: 1.0,
        weights: [[0; OUT]; IN],
        out_scale: [0.0; OUT],
        bias: [0.0; OUT],
    };

    /// The weight from input `input` to output `out`, or `None` out of range.
    #[inline]
    pub fn weight(&self, out: usize, input: usize) -> Option<i8> {
        let s = kernel::slot(IN, OUT, out, input)?;
        // every stored value came from an `i8`
        self.weights.as_flattened().get(s).map(|&w| w as i8)
    }

    /// Sets the weight from input `input` to output `out`; `false` (and
    /// nothing changed) if either index is out of range.
    #[inline]
    #[must_use = "an index out of range changes nothing"]
    pub fn set_weight(&mut self, out: usize, input: usize, w: i8) -> bool {
        match kernel::slot(IN, OUT, out, input).and_then(|s| self.weights.as_flattened_mut().get_mut(s)) {
            Some(slot) => {
                *slot = i16::from(w);
                true
            }
            None => false,
        }
    }

    /// Sets every weight to `f(out, input)`, called in row-major order
    /// (`out` outer, `input` inner), the order an `out x in` matrix is stored in.
    pub fn set_weights(&mut self, mut f: impl FnMut(usize, usize) -> i8) {
        let flat = self.weights.as_flattened_mut();
        for out in 0..OUT {
            for input in 0..IN {
                let w = f(out, input);
                if let Some(slot) = kernel::slot(IN, OUT, out, input).and_then(|s| flat.get_mut(s)) {
                    *slot = i16::from(w);
                }
            }
        }
    }

    /// The weights as an `out x in` row-major matrix (`IN * OUT` values).
    pub fn weights_row_major(&self) -> impl Iterator<Item = i8> + Clone + '_ {
        (0..OUT).flat_map(move |out| (0..IN).map(move |input| self.weight(out, input).unwrap_or(0)))
    }

    /// Quantises `x` into `q` with this layer's input scale (int8 values,
    /// held widened to `i16` for the dot products).
    #[inline]
    pub fn quantize_input(&self, x: &[f32; IN], q: &mut [i16; IN]) {
        let inv = 1.0 / self.input_scale;
        for (qi, &xi) in q.iter_mut().zip(x.iter()) {
            *qi = quantize_wide(xi, inv);
        }
    }

    /// The exact `i32` sums `acc_j = sum_i q_i * w_ji` (input pairs that are both zero skipped).
    #[inline]
    pub fn accumulate(&self, q: &[i16; IN], acc: &mut [i32; OUT]) {
        let mut pairs = [0_u16; IN];
        let n = kernel::nonzero_pairs(q, &mut pairs);
        kernel::accumulate(&self.weights, q, pairs.get(..n).unwrap_or(&[]), acc);
    }

    /// `y = dequantise(W q) + b` (no activation).
    #[inline]
    pub fn affine(&self, q: &[i16; IN], y: &mut [f32; OUT]) {
        let mut acc = [0_i32; OUT];
        self.accumulate(q, &mut acc);
        dequantize(&acc, &self.out_scale, &self.bias, y);
    }
}

/// `y_j = (acc_j as f32) * out_scale_j + bias_j` (two roundings, no fused multiply-add).
#[inline]
fn dequantize<const N: usize>(acc: &[i32; N], out_scale: &[f32; N], bias: &[f32; N], y: &mut [f32; N]) {
    for (((yj, &a), &s), &b) in y.iter_mut().zip(acc).zip(out_scale).zip(bias) {
        *yj = (a as f32) * s + b;
    }
}

/// The next layer's quantised input from this layer's sums: per element
/// the steps of [`dequantize`], [`relu`] and [`Int8Layer::quantize_input`]
/// (with `1 / next_input_scale`), in that order.
#[inline]
fn requantize_relu<const N: usize>(
    acc: &[i32; N],
    out_scale: &[f32; N],
    bias: &[f32; N],
    next_input_scale: f32,
    q: &mut [i16; N],
) {
    let inv = 1.0 / next_input_scale;
    for (((qj, &a), &s), &b) in q.iter_mut().zip(acc).zip(out_scale).zip(bias) {
        let y = relu((a as f32) * s + b);
        *qj = quantize_wide(y, inv);
    }
}

/// `clamp(round_half_even(x * inv_scale), -128, 127)`; NaN gives 0.
///
/// Clamping first to the (integer) bounds does not change the result, and
/// for |v| <= 128 adding and subtracting 2^23 rounds half to even exactly
/// (IEEE round-to-nearest-even, which Rust guarantees).
#[inline]
pub fn quantize(x: f32, inv_scale: f32) -> i8 {
    // in -128..=127, so exact
    quantize_wide(x, inv_scale) as i8
}

/// [`quantize`] held in an `i16`: the same value, by a conversion that
/// vectorises (a saturating `as` does not).
///
/// The rounded `r` is NaN or an integer in `[-128, 127]`; then
/// `r + 1.5 * 2^23` is an integer in `[2^23, 2^24)`, where `f32` holds every
/// integer, so the addition is exact and its bits are `0x4B40_0000 + r`.
#[inline]
fn quantize_wide(x: f32, inv_scale: f32) -> i16 {
    const TOINT: f32 = 8_388_608.0; // 2^23
    const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23, bits 0x4B40_0000
    let v = (x * inv_scale).clamp(-128.0, 127.0);
    let r = if v >= 0.0 {
        (v + TOINT) - TOINT
    } else {
        (v - TOINT) + TOINT
    };
    let int = ((r + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    // NaN stayed NaN through both roundings: 0, as a saturating cast makes it
    if r.is_nan() { 0 } else { int as i16 }
}

/// The policy MLP in int8: `OBS_DIM -> HIDDEN -> ReLU -> HIDDEN -> ReLU -> ACT_DIM`.
#[derive(Clone, Debug, PartialEq)]
pub struct Int8Policy {
    /// Per observation entry, the multiplier applied (after
    /// [`Int8Policy::obs_offset`]) before the first layer's quantisation
    /// (`1 / step` of that entry: its calibrated `127 / max |x_i - offset_i|`);
    /// finite and > 0.
    pub obs_inv_scale: [f32; OBS_DIM],
    /// Per observation entry, the offset subtracted first (the midpoint of
    /// its calibration range, in the entry's own unit; 0 for none); finite.
    pub obs_offset: [f32; OBS_DIM],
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
        obs_inv_scale: [1.0; OBS_DIM],
        obs_offset: [0.0; OBS_DIM],
        l1: Int8Layer::ZERO,
        l2: Int8Layer::ZERO,
        l3: Int8Layer::ZERO,
    };

    /// `obs` centred per entry by [`Int8Policy::obs_offset`], then scaled by
    /// [`Int8Policy::obs_inv_scale`]: `(x_i - offset_i) * inv_scale_i`, two
    /// f32 roundings (the first layer's input before its quantisation).
    #[inline]
    pub fn scaled_obs(&self, obs: &[f32; OBS_DIM]) -> [f32; OBS_DIM] {
        let mut x = [0.0_f32; OBS_DIM];
        for (((xi, &oi), &off), &s) in x
            .iter_mut()
            .zip(obs.iter())
            .zip(self.obs_offset.iter())
            .zip(self.obs_inv_scale.iter())
        {
            let u = oi - off;
            *xi = u * s;
        }
        x
    }

    /// The logits for `obs`. Allocation-free, bounded work, never panics; a
    /// NaN observation component is quantised to 0.
    pub fn forward(&self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        let x = self.scaled_obs(obs);
        let mut q0 = [0_i16; OBS_DIM];
        let mut acc = [0_i32; HIDDEN];
        let mut qh = [0_i16; HIDDEN];
        let mut acc3 = [0_i32; ACT_DIM];
        let mut logits = [0.0_f32; ACT_DIM];
        self.l1.quantize_input(&x, &mut q0);
        self.l1.accumulate(&q0, &mut acc);
        requantize_relu(&acc, &self.l1.out_scale, &self.l1.bias, self.l2.input_scale, &mut qh);
        self.l2.accumulate(&qh, &mut acc);
        requantize_relu(&acc, &self.l2.out_scale, &self.l2.bias, self.l3.input_scale, &mut qh);
        self.l3.accumulate(&qh, &mut acc3);
        dequantize(&acc3, &self.l3.out_scale, &self.l3.bias, &mut logits);
        logits
    }
}

/// `max(x, 0)`, as ONNX Relu (a NaN stays NaN, then quantises to 0).
#[inline]
fn relu(x: f32) -> f32 {
    if x < 0.0 { 0.0 } else { x }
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
    use proptest::prelude::*;

    use super::*;

    /// The forward pass as it was before the pair kernel (row-major dot
    /// products over every input, ReLU as its own pass): the reference the
    /// new one must equal bit for bit.
    fn old_forward(p: &Int8Policy, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        fn layer<const IN: usize, const OUT: usize>(l: &Int8Layer<IN, OUT>, x: &[f32; IN], hidden: bool) -> [f32; OUT] {
            let inv = 1.0 / l.input_scale;
            let q: [i32; IN] = core::array::from_fn(|i| i32::from(quantize(x[i], inv)));
            let mut y: [f32; OUT] = core::array::from_fn(|j| {
                let acc: i32 = (0..IN).map(|i| i32::from(l.weight(j, i).unwrap()) * q[i]).sum();
                (acc as f32) * l.out_scale[j] + l.bias[j]
            });
            if hidden {
                for v in y.iter_mut() {
                    if *v < 0.0 {
                        *v = 0.0;
                    }
                }
            }
            y
        }
        let x: [f32; OBS_DIM] = core::array::from_fn(|i| (obs[i] - p.obs_offset[i]) * p.obs_inv_scale[i]);
        let h = layer(&p.l1, &x, true);
        let h = layer(&p.l2, &h, true);
        layer(&p.l3, &h, false)
    }

    fn layer_strategy<const IN: usize, const OUT: usize>() -> impl Strategy<Value = Int8Layer<IN, OUT>> {
        (
            proptest::collection::vec(any::<i8>(), IN * OUT),
            1e-3_f32..0.5,
            proptest::collection::vec(1e-5_f32..1e-2, OUT),
            proptest::collection::vec(-1.0_f32..1.0, OUT),
        )
            .prop_map(|(w, input_scale, out_scale, bias)| {
                let mut l = Int8Layer::ZERO;
                l.set_weights(|j, i| w[j * IN + i]);
                l.input_scale = input_scale;
                l.out_scale.copy_from_slice(&out_scale);
                l.bias.copy_from_slice(&bias);
                l
            })
    }

    fn policy_strategy() -> impl Strategy<Value = Box<Int8Policy>> {
        (
            proptest::array::uniform(1e-1_f32..1e3),
            proptest::array::uniform(prop_oneof![Just(0.0_f32), -2.0_f32..2.0]),
            layer_strategy(),
            layer_strategy(),
            layer_strategy(),
        )
            .prop_map(|(obs_inv_scale, obs_offset, l1, l2, l3)| {
                Box::new(Int8Policy {
                    obs_inv_scale,
                    obs_offset,
                    l1,
                    l2,
                    l3,
                })
            })
    }

    fn obs_value() -> impl Strategy<Value = f32> {
        prop_oneof![
            8 => -2.0_f32..2.0,
            1 => prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(-1e30), Just(0.0), Just(-0.0)],
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn forward_equals_the_old_row_major_pass_bit_for_bit(
            p in policy_strategy(),
            batch in proptest::collection::vec(proptest::array::uniform(obs_value()), 4),
        ) {
            for obs in &batch {
                prop_assert_eq!(p.forward(obs).map(f32::to_bits), old_forward(&p, obs).map(f32::to_bits));
            }
        }

        #[test]
        fn weights_read_back_as_set(w in proptest::collection::vec(any::<i8>(), OBS_DIM * HIDDEN)) {
            let mut l = Int8Layer::<OBS_DIM, HIDDEN>::ZERO;
            l.set_weights(|j, i| w[j * OBS_DIM + i]);
            prop_assert!(l.weights_row_major().eq(w.iter().copied()));
            prop_assert_eq!(l.weight(HIDDEN - 1, OBS_DIM - 1), w.last().copied());
            let mut m = Int8Layer::<OBS_DIM, HIDDEN>::ZERO;
            for j in 0..HIDDEN {
                for i in 0..OBS_DIM {
                    prop_assert!(m.set_weight(j, i, w[j * OBS_DIM + i]));
                }
            }
            prop_assert_eq!(m, l);
        }
    }

    #[test]
    fn weight_indices_out_of_range_are_refused() {
        let mut l = Int8Layer::<OBS_DIM, HIDDEN>::ZERO;
        assert!(!l.set_weight(HIDDEN, 0, 1));
        assert!(!l.set_weight(0, OBS_DIM, 1));
        assert_eq!(l.weight(HIDDEN, 0), None);
        assert_eq!(l.weight(0, OBS_DIM), None);
        assert_eq!(l, Int8Layer::ZERO);
    }

    /// `quantize` as it was (a saturating cast straight to `i8`).
    fn old_quantize(x: f32, inv_scale: f32) -> i8 {
        const TOINT: f32 = 8_388_608.0;
        let v = (x * inv_scale).clamp(-128.0, 127.0);
        let r = if v >= 0.0 {
            (v + TOINT) - TOINT
        } else {
            (v - TOINT) + TOINT
        };
        r as i8
    }

    proptest! {
        #[test]
        fn quantize_equals_the_old_cast(x in any::<f32>(), inv in prop_oneof![Just(1.0_f32), 1e-3_f32..1e3]) {
            prop_assert_eq!(quantize(x, inv), old_quantize(x, inv));
            prop_assert_eq!(quantize_wide(x, inv), i16::from(old_quantize(x, inv)));
        }
    }

    #[test]
    fn quantize_equals_the_old_cast_on_every_half_step() {
        for k in -600..=600 {
            let x = k as f32 * 0.5;
            for v in [x, x + f32::EPSILON * x.abs(), x - f32::EPSILON * x.abs(), -x] {
                assert_eq!(quantize(v, 1.0), old_quantize(v, 1.0), "{v}");
            }
        }
        for v in [
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            f32::MIN,
            -0.0,
        ] {
            assert_eq!(quantize(v, 1.0), old_quantize(v, 1.0), "{v}");
        }
    }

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
    fn the_offset_is_subtracted_before_the_multiplier() {
        let mut p = Int8Policy::ZERO;
        p.obs_offset[8] = 0.12;
        p.obs_inv_scale[8] = 127.0 / 0.003;
        let mut obs = [0.0; OBS_DIM];
        obs[8] = 0.123;
        let x = p.scaled_obs(&obs);
        assert_eq!(x[8].to_bits(), ((0.123_f32 - 0.12_f32) * (127.0 / 0.003_f32)).to_bits());
        assert_eq!(quantize(x[8], 1.0), 127);
        obs[8] = 0.12;
        assert_eq!(p.scaled_obs(&obs)[8], 0.0);
        // entries without an offset are only scaled
        obs[0] = 0.5;
        assert_eq!(p.scaled_obs(&obs)[0], 0.5);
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
