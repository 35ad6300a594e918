//! The trainer's MLP: batched forward and backward passes over the same
//! [`MlpWeights`] the exporter writes (ReLU between layers, none after the
//! last), written out by hand with eight-lane accumulators so the compiler
//! vectorises them. `grad_check` tests hold the backward pass against
//! finite differences.

use crate::onnx::{Dense, MlpWeights};
use crate::sampling::SplitMix64;

/// Per-layer outputs of one batched forward pass (hidden layers after ReLU,
/// the last layer raw), kept for the backward pass. Buffers are reused.
#[derive(Clone, Debug, Default)]
pub struct Activations {
    /// `outs[k]` is layer `k`'s output, `n x out_dim`, row-major.
    pub outs: Vec<Vec<f32>>,
    /// Rows in the batch.
    pub n: usize,
}

impl Activations {
    /// The last layer's output, `n x out_dim`.
    pub fn output(&self) -> &[f32] {
        self.outs.last().map(Vec::as_slice).unwrap_or(&[])
    }
}

/// Gradients of every weight and bias, shaped like the network.
#[derive(Clone, Debug, PartialEq)]
pub struct Grads {
    /// One zeroed-or-accumulated [`Dense`] per layer.
    pub layers: Vec<Dense>,
}

impl Grads {
    /// Zero gradients shaped like `net`.
    pub fn zeros_like(net: &MlpWeights) -> Self {
        Self {
            layers: net.layers.iter().map(|l| Dense::zeros(l.in_dim, l.out_dim)).collect(),
        }
    }

    /// Sets every gradient to zero.
    pub fn clear(&mut self) {
        for l in &mut self.layers {
            l.w.iter_mut().for_each(|v| *v = 0.0);
            l.b.iter_mut().for_each(|v| *v = 0.0);
        }
    }

    /// Adds `other` (same shape) to `self`.
    pub fn add(&mut self, other: &Grads) {
        for (a, b) in self.layers.iter_mut().zip(&other.layers) {
            a.w.iter_mut().zip(&b.w).for_each(|(x, y)| *x += y);
            a.b.iter_mut().zip(&b.b).for_each(|(x, y)| *x += y);
        }
    }

    /// The global L2 norm over every gradient.
    pub fn norm(&self) -> f32 {
        let s: f64 = self
            .layers
            .iter()
            .flat_map(|l| l.w.iter().chain(&l.b))
            .map(|&v| f64::from(v) * f64::from(v))
            .sum();
        s.sqrt() as f32
    }

    /// Multiplies every gradient by `k`.
    pub fn scale(&mut self, k: f32) {
        for l in &mut self.layers {
            l.w.iter_mut().for_each(|v| *v *= k);
            l.b.iter_mut().for_each(|v| *v *= k);
        }
    }
}

/// `sum a[i] * b[i]` with sixteen independent accumulators (vectorises; a
/// fixed summation order, so the same inputs give the same bits).
#[inline(always)]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 16];
    let ca = a.chunks_exact(16);
    let cb = b.chunks_exact(16);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..16 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    let mut half = [0.0f32; 8];
    for l in 0..8 {
        half[l] = acc[l] + acc[l + 8];
    }
    ((half[0] + half[4]) + (half[1] + half[5])) + ((half[2] + half[6]) + (half[3] + half[7])) + tail
}

/// `y += k * x`.
#[inline(always)]
fn axpy(y: &mut [f32], x: &[f32], k: f32) {
    for (a, b) in y.iter_mut().zip(x) {
        *a += k * b;
    }
}

/// A layer initialised for training: weights uniform in
/// `+-gain * sqrt(6 / in)` (He-uniform for ReLU), biases zero.
pub fn init_layer(in_dim: usize, out_dim: usize, gain: f64, rng: &mut SplitMix64) -> Dense {
    let bound = gain * (6.0 / in_dim as f64).sqrt() / 2f64.sqrt();
    Dense {
        w: (0..in_dim * out_dim)
            .map(|_| rng.uniform(-bound, bound) as f32)
            .collect(),
        b: vec![0.0; out_dim],
        in_dim,
        out_dim,
    }
}

/// A fresh network of the given layer sizes; the last layer scaled by
/// `last_gain` (small for a policy, so it starts near uniform).
pub fn init_mlp(sizes: &[usize], last_gain: f64, seed: u64) -> MlpWeights {
    let mut rng = SplitMix64::new(seed);
    let n = sizes.len().saturating_sub(1);
    let layers = (0..n)
        .map(|k| {
            let gain = if k + 1 == n { last_gain } else { 2f64.sqrt() };
            init_layer(sizes[k], sizes[k + 1], gain, &mut rng)
        })
        .collect();
    MlpWeights { layers }
}

/// Forward pass of `n` rows of `x` (`n x in_dim`) into `act`. Uses AVX2
/// when the CPU has it (checked at run time; the same machine always takes
/// the same path, so results repeat bit for bit).
pub fn forward(net: &MlpWeights, x: &[f32], n: usize, act: &mut Activations) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        unsafe { forward_avx2(net, x, n, act) };
        return;
    }
    forward_impl(net, x, n, act);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn forward_avx2(net: &MlpWeights, x: &[f32], n: usize, act: &mut Activations) {
    forward_impl(net, x, n, act);
}

#[inline(always)]
fn forward_impl(net: &MlpWeights, x: &[f32], n: usize, act: &mut Activations) {
    act.n = n;
    act.outs.resize(net.layers.len(), Vec::new());
    let last = net.layers.len().saturating_sub(1);
    for (k, l) in net.layers.iter().enumerate() {
        let (before, rest) = act.outs.split_at_mut(k);
        let input: &[f32] = if k == 0 { x } else { &before[k - 1] };
        let out = &mut rest[0];
        out.clear();
        out.resize(n * l.out_dim, 0.0);
        for r in 0..n {
            let xr = &input[r * l.in_dim..(r + 1) * l.in_dim];
            let yr = &mut out[r * l.out_dim..(r + 1) * l.out_dim];
            for (j, y) in yr.iter_mut().enumerate() {
                let v = dot(&l.w[j * l.in_dim..(j + 1) * l.in_dim], xr) + l.b[j];
                *y = if k < last { v.max(0.0) } else { v };
            }
        }
    }
}

/// Backward pass: accumulates into `grads` the gradient of a loss whose
/// gradient with respect to the network's output is `d_out` (`n x out_dim`),
/// given the forward pass `act` of input `x`. `scratch` is reused. AVX2
/// when the CPU has it, as [`forward`].
pub fn backward(
    net: &MlpWeights,
    x: &[f32],
    act: &Activations,
    d_out: &[f32],
    grads: &mut Grads,
    scratch: &mut (Vec<f32>, Vec<f32>),
) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, checked just above.
        unsafe { backward_avx2(net, x, act, d_out, grads, scratch) };
        return;
    }
    backward_impl(net, x, act, d_out, grads, scratch);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn backward_avx2(
    net: &MlpWeights,
    x: &[f32],
    act: &Activations,
    d_out: &[f32],
    grads: &mut Grads,
    scratch: &mut (Vec<f32>, Vec<f32>),
) {
    backward_impl(net, x, act, d_out, grads, scratch);
}

#[inline(always)]
fn backward_impl(
    net: &MlpWeights,
    x: &[f32],
    act: &Activations,
    d_out: &[f32],
    grads: &mut Grads,
    scratch: &mut (Vec<f32>, Vec<f32>),
) {
    let n = act.n;
    let (delta, next) = scratch;
    delta.clear();
    delta.extend_from_slice(d_out);
    for k in (0..net.layers.len()).rev() {
        let l = &net.layers[k];
        let g = &mut grads.layers[k];
        let input: &[f32] = if k == 0 { x } else { &act.outs[k - 1] };
        for r in 0..n {
            let dr = &delta[r * l.out_dim..(r + 1) * l.out_dim];
            let xr = &input[r * l.in_dim..(r + 1) * l.in_dim];
            for (j, &d) in dr.iter().enumerate() {
                if d != 0.0 {
                    axpy(&mut g.w[j * l.in_dim..(j + 1) * l.in_dim], xr, d);
                    g.b[j] += d;
                }
            }
        }
        if k == 0 {
            break;
        }
        // delta for the layer below: W^T delta, masked by its ReLU
        next.clear();
        next.resize(n * l.in_dim, 0.0);
        for r in 0..n {
            let dr = &delta[r * l.out_dim..(r + 1) * l.out_dim];
            let nr = &mut next[r * l.in_dim..(r + 1) * l.in_dim];
            for (j, &d) in dr.iter().enumerate() {
                if d != 0.0 {
                    axpy(nr, &l.w[j * l.in_dim..(j + 1) * l.in_dim], d);
                }
            }
            let hr = &input[r * l.in_dim..(r + 1) * l.in_dim];
            for (v, &h) in nr.iter_mut().zip(hr) {
                if h <= 0.0 {
                    *v = 0.0;
                }
            }
        }
        core::mem::swap(delta, next);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_forward_equals_the_reference_forward() {
        let net = init_mlp(&[5, 7, 6, 3], 0.5, 3);
        let x: Vec<f32> = (0..4 * 5).map(|i| ((i * 37 % 11) as f32 - 5.0) / 4.0).collect();
        let mut act = Activations::default();
        forward(&net, &x, 4, &mut act);
        for r in 0..4 {
            let want = net.forward(&x[r * 5..(r + 1) * 5]);
            for (a, b) in act.output()[r * 3..(r + 1) * 3].iter().zip(&want) {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
    }

    /// A loss `sum c_j y_j + 0.5 sum y_j^2` over the batch, in f64.
    fn loss(net: &MlpWeights, x: &[f32], n: usize, c: &[f32]) -> f64 {
        let mut act = Activations::default();
        forward(net, x, n, &mut act);
        act.output()
            .iter()
            .zip(c.iter().cycle())
            .map(|(&y, &c)| f64::from(c) * f64::from(y) + 0.5 * f64::from(y) * f64::from(y))
            .sum()
    }

    #[test]
    fn grad_check_against_finite_differences() {
        let net = init_mlp(&[6, 9, 8, 4], 1.0, 11);
        let n = 5;
        let mut rng = SplitMix64::new(5);
        let x: Vec<f32> = (0..n * 6).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let c = [0.3f32, -0.7, 1.1, 0.2];
        let mut act = Activations::default();
        forward(&net, &x, n, &mut act);
        let d_out: Vec<f32> = act
            .output()
            .iter()
            .zip(c.iter().cycle())
            .map(|(&y, &c)| c + y)
            .collect();
        let mut g = Grads::zeros_like(&net);
        backward(&net, &x, &act, &d_out, &mut g, &mut Default::default());
        let eps = 1e-3f32;
        let mut worst = 0.0f64;
        for k in 0..net.layers.len() {
            for idx in (0..net.layers[k].w.len()).step_by(7).chain(0..1) {
                let mut p = net.clone();
                p.layers[k].w[idx] += eps;
                let mut m = net.clone();
                m.layers[k].w[idx] -= eps;
                let fd = (loss(&p, &x, n, &c) - loss(&m, &x, n, &c)) / (2.0 * f64::from(eps));
                let an = f64::from(g.layers[k].w[idx]);
                worst = worst.max((fd - an).abs() / (1e-3 + fd.abs().max(an.abs())));
            }
            for idx in 0..net.layers[k].b.len() {
                let mut p = net.clone();
                p.layers[k].b[idx] += eps;
                let mut m = net.clone();
                m.layers[k].b[idx] -= eps;
                let fd = (loss(&p, &x, n, &c) - loss(&m, &x, n, &c)) / (2.0 * f64::from(eps));
                let an = f64::from(g.layers[k].b[idx]);
                worst = worst.max((fd - an).abs() / (1e-3 + fd.abs().max(an.abs())));
            }
        }
        assert!(worst < 2e-2, "worst relative gradient error {worst}");
    }

    #[test]
    fn dot_matches_a_plain_sum() {
        let a: Vec<f32> = (0..37).map(|i| i as f32 * 0.25).collect();
        let b: Vec<f32> = (0..37).map(|i| 1.0 - i as f32 * 0.125).collect();
        let plain: f32 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - plain).abs() < 1e-3);
    }
}
