//! Adam (Kingma & Ba 2015) over a network's weights and biases, with the
//! learning rate given per step (the trainer decays it linearly).

use serde::{Deserialize, Serialize};

use super::net::Grads;
use crate::onnx::MlpWeights;

/// Adam's moments and step count for one network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// First moments, flat over layers (w then b per layer).
    pub m: Vec<f32>,
    /// Second moments, same layout.
    pub v: Vec<f32>,
    /// Steps taken.
    pub t: u64,
    /// beta1.
    pub beta1: f32,
    /// beta2.
    pub beta2: f32,
    /// epsilon.
    pub eps: f32,
}

fn param_count(net: &MlpWeights) -> usize {
    net.layers.iter().map(|l| l.w.len() + l.b.len()).sum()
}

impl Adam {
    /// Fresh moments for `net` (beta1 0.9, beta2 0.999, eps 1e-8).
    pub fn new(net: &MlpWeights) -> Self {
        let n = param_count(net);
        Self {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }

    /// True when the moments fit `net` (a checkpoint check).
    pub fn fits(&self, net: &MlpWeights) -> bool {
        self.m.len() == param_count(net) && self.v.len() == self.m.len()
    }

    /// One step of `lr` along `g` (descent).
    pub fn step(&mut self, net: &mut MlpWeights, g: &Grads, lr: f32) {
        self.t += 1;
        let t = self.t as i32;
        let c1 = 1.0 - self.beta1.powi(t);
        let c2 = 1.0 - self.beta2.powi(t);
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        let mut k = 0;
        for (l, gl) in net.layers.iter_mut().zip(&g.layers) {
            for (p, &gv) in l.w.iter_mut().chain(l.b.iter_mut()).zip(gl.w.iter().chain(&gl.b)) {
                let m = &mut self.m[k];
                let v = &mut self.v[k];
                *m = b1 * *m + (1.0 - b1) * gv;
                *v = b2 * *v + (1.0 - b2) * gv * gv;
                *p -= lr * (*m / c1) / ((*v / c2).sqrt() + eps);
                k += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::onnx::Dense;

    #[test]
    fn the_first_step_moves_each_weight_by_the_learning_rate_against_its_gradient_sign() {
        let mut net = MlpWeights {
            layers: vec![Dense {
                w: vec![1.0, 1.0],
                b: vec![0.0],
                in_dim: 2,
                out_dim: 1,
            }],
        };
        let g = Grads {
            layers: vec![Dense {
                w: vec![0.5, -3.0],
                b: vec![0.0],
                in_dim: 2,
                out_dim: 1,
            }],
        };
        let mut a = Adam::new(&net);
        a.step(&mut net, &g, 0.1);
        assert!((net.layers[0].w[0] - 0.9).abs() < 1e-6);
        assert!((net.layers[0].w[1] - 1.1).abs() < 1e-6);
        assert_eq!(net.layers[0].b[0], 0.0);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut net = MlpWeights {
            layers: vec![Dense {
                w: vec![3.0, -2.0],
                b: vec![1.0],
                in_dim: 2,
                out_dim: 1,
            }],
        };
        let mut a = Adam::new(&net);
        for _ in 0..2000 {
            let l = &net.layers[0];
            let g = Grads {
                layers: vec![Dense {
                    w: l.w.iter().map(|w| 2.0 * w).collect(),
                    b: l.b.iter().map(|b| 2.0 * b).collect(),
                    in_dim: 2,
                    out_dim: 1,
                }],
            };
            a.step(&mut net, &g, 0.01);
        }
        assert!(net.layers[0].w.iter().chain(&net.layers[0].b).all(|v| v.abs() < 1e-2));
    }
}
