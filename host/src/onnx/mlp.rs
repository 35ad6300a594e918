//! The policy network in plain f32: the type the trainer produces and the
//! exporter writes, with the reference forward pass everything is held against.

use serde::{Deserialize, Serialize};
use twinarm_shared::{ACT_DIM, HIDDEN, OBS_DIM};

use crate::sampling::SplitMix64;

/// One dense layer: `y = W x + b`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dense {
    /// Weights, `out_dim x in_dim`, row-major (`w[j * in_dim + i]`).
    pub w: Vec<f32>,
    /// Bias, `out_dim`.
    pub b: Vec<f32>,
    /// Inputs.
    pub in_dim: usize,
    /// Outputs.
    pub out_dim: usize,
}

impl Dense {
    /// A zero layer of the given size.
    pub fn zeros(in_dim: usize, out_dim: usize) -> Self {
        Self {
            w: vec![0.0; in_dim * out_dim],
            b: vec![0.0; out_dim],
            in_dim,
            out_dim,
        }
    }

    /// `W x + b` (f32, in input order).
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        self.w
            .chunks_exact(self.in_dim.max(1))
            .zip(&self.b)
            .map(|(row, &b)| row.iter().zip(x).map(|(w, x)| w * x).sum::<f32>() + b)
            .collect()
    }
}

/// An MLP with ReLU between layers and none after the last (the policy's logits).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MlpWeights {
    /// The layers, input first.
    pub layers: Vec<Dense>,
}

/// Why a network does not have the policy's shape or holds bad numbers.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MlpError {
    /// Not `OBS_DIM -> HIDDEN -> HIDDEN -> ACT_DIM`.
    #[error("the network is not {OBS_DIM} -> {HIDDEN} -> {HIDDEN} -> {ACT_DIM}: {0}")]
    Shape(String),
    /// A weight or bias is NaN or infinite.
    #[error("layer {0} holds a non-finite weight or bias")]
    NonFinite(usize),
}

impl MlpWeights {
    /// The policy's layer sizes: `(in, out)` per layer.
    pub const POLICY_SHAPE: [(usize, usize); 3] = [(OBS_DIM, HIDDEN), (HIDDEN, HIDDEN), (HIDDEN, ACT_DIM)];

    /// A policy-shaped network with uniform random weights in `+-1/sqrt(in)`
    /// and biases in `+-0.1`, the same for the same seed.
    pub fn random_policy(seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let layers = Self::POLICY_SHAPE
            .iter()
            .map(|&(i, o)| {
                let bound = 1.0 / (i as f64).sqrt();
                Dense {
                    w: (0..i * o).map(|_| rng.uniform(-bound, bound) as f32).collect(),
                    b: (0..o).map(|_| rng.uniform(-0.1, 0.1) as f32).collect(),
                    in_dim: i,
                    out_dim: o,
                }
            })
            .collect();
        Self { layers }
    }

    /// Checks the policy's shape and that every number is finite.
    pub fn validate_policy(&self) -> Result<(), MlpError> {
        if self.layers.len() != Self::POLICY_SHAPE.len() {
            return Err(MlpError::Shape(format!("{} layers", self.layers.len())));
        }
        for (k, (l, &(i, o))) in self.layers.iter().zip(Self::POLICY_SHAPE.iter()).enumerate() {
            if l.in_dim != i || l.out_dim != o || l.w.len() != i * o || l.b.len() != o {
                return Err(MlpError::Shape(format!(
                    "layer {k} is {} -> {} with {} weights and {} biases",
                    l.in_dim,
                    l.out_dim,
                    l.w.len(),
                    l.b.len()
                )));
            }
            if !l.w.iter().chain(&l.b).all(|v| v.is_finite()) {
                return Err(MlpError::NonFinite(k));
            }
        }
        Ok(())
    }

    /// The reference forward pass: every layer's output, ReLU after all but the last.
    pub fn activations(&self, x: &[f32]) -> Vec<Vec<f32>> {
        let mut out: Vec<Vec<f32>> = Vec::with_capacity(self.layers.len());
        let mut h = x.to_vec();
        for (k, l) in self.layers.iter().enumerate() {
            h = l.apply(&h);
            if k + 1 < self.layers.len() {
                h.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            out.push(h.clone());
        }
        out
    }

    /// The policy's logits for one observation (a policy-shaped network;
    /// missing outputs of another shape read 0).
    pub fn policy_logits(&self, obs: &[f32; OBS_DIM]) -> [f32; ACT_DIM] {
        let mut z = [0.0; ACT_DIM];
        z.iter_mut().zip(self.forward(obs)).for_each(|(a, b)| *a = b);
        z
    }

    /// The reference forward pass: the network's output for `x`.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        self.activations(x).pop().unwrap_or_else(|| x.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_policy_has_the_policy_shape() {
        let w = MlpWeights::random_policy(1);
        assert_eq!(w.validate_policy(), Ok(()));
        assert_eq!(w.forward(&[0.0; OBS_DIM]).len(), ACT_DIM);
        assert_eq!(w, MlpWeights::random_policy(1));
    }

    #[test]
    fn hand_computed_forward() {
        let w = MlpWeights {
            layers: vec![
                Dense {
                    w: vec![1.0, -1.0, 2.0, 0.5],
                    b: vec![0.0, -10.0],
                    in_dim: 2,
                    out_dim: 2,
                },
                Dense {
                    w: vec![1.0, 1.0],
                    b: vec![0.5],
                    in_dim: 2,
                    out_dim: 1,
                },
            ],
        };
        // layer 1: [1 - 2, 2 + 1 - 10] = [-1, -7] -> relu [0, 0]; layer 2: 0.5
        assert_eq!(w.forward(&[1.0, 2.0]), vec![0.5]);
        // [3 - 1, 6 + 0.5 - 10] = [2, -3.5] -> [2, 0]; 2 + 0.5
        assert_eq!(w.forward(&[3.0, 1.0]), vec![2.5]);
    }
}
