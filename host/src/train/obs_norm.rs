//! Observation normalisation for training (as ML-Agents' `normalize`): the
//! trainer's networks see `z_i = (x_i - mean_i) * inv_std_i`, the statistics
//! fixed per curriculum from the teacher's own states, so millimetre-scale
//! features (obstacles and the goal relative to the TCP) are on the scale of
//! the joint angles. Normalisation is affine, so it folds exactly into the
//! first layer: the exported policy (and the core's int8 pass) takes the raw
//! observation, and the ONNX layout is unchanged.
//!
//! Chained curricula carry the networks in normalised units (the trainer's
//! own weights, not the folded ones): re-expressing grab's policy for
//! place's statistics kept its millimetre sensitivities to features place
//! moves over 30 cm, its hidden activations grew heavy-tailed (p50 2.5, p99
//! 122) and the int8 place file fell to 35 % held-out against 77.5 % float;
//! in normalised units it tracks the float file (69 / 72.5 %).

use serde::{Deserialize, Serialize};
use twinarm_shared::OBS_DIM;

use crate::env::{ACTION_SLOTS, EnvError, EnvSpec, TaskPool, VecEnv, expert_action};
use crate::onnx::MlpWeights;
use std::sync::Arc;

/// A feature whose spread is below this is left unscaled (only centred): it
/// is constant in the curriculum's states, and a large factor would blow up
/// any deviation met later.
const MIN_STD: f64 = 1e-3;

/// Per-entry mean and inverse spread.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsNorm {
    /// Subtracted from each entry.
    pub mean: Vec<f32>,
    /// Multiplies each centred entry.
    pub inv_std: Vec<f32>,
}

impl Default for ObsNorm {
    fn default() -> Self {
        Self::identity()
    }
}

impl ObsNorm {
    /// No normalisation: mean 0, scale 1 (checkpoints from before it).
    pub fn identity() -> Self {
        Self {
            mean: vec![0.0; OBS_DIM],
            inv_std: vec![1.0; OBS_DIM],
        }
    }

    /// The statistics of `obs` (`n x OBS_DIM`, row-major), in f64; an entry
    /// with a spread below [`MIN_STD`] keeps scale 1.
    pub fn from_rows(obs: &[f32]) -> Self {
        let n = obs.len() / OBS_DIM;
        if n == 0 {
            return Self::identity();
        }
        let mut sum = [0.0f64; OBS_DIM];
        for row in obs.chunks_exact(OBS_DIM) {
            for (s, &x) in sum.iter_mut().zip(row) {
                *s += f64::from(x);
            }
        }
        let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
        let mut var = [0.0f64; OBS_DIM];
        for row in obs.chunks_exact(OBS_DIM) {
            for ((v, &x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (f64::from(x) - m).powi(2);
            }
        }
        let inv_std = var
            .iter()
            .map(|v| {
                let sd = (v / n as f64).sqrt();
                if sd < MIN_STD { 1.0 } else { (1.0 / sd) as f32 }
            })
            .collect();
        Self {
            mean: mean.iter().map(|&m| m as f32).collect(),
            inv_std,
        }
    }

    /// The statistics of the states the teacher visits: `envs` environments
    /// of `spec` over `pool`, `steps` teacher steps each (auto-reset), on
    /// `threads` threads; deterministic for the seed.
    pub fn from_teacher(
        pool: Arc<TaskPool>,
        spec: EnvSpec,
        envs: usize,
        steps: usize,
        threads: usize,
        seed: u64,
    ) -> Result<Self, EnvError> {
        let mut v = VecEnv::new(pool, spec, envs, threads, seed);
        v.reset()?;
        let mut rows = Vec::with_capacity(envs * steps * OBS_DIM);
        let mut actions = vec![0u8; envs * ACTION_SLOTS];
        for _ in 0..steps {
            rows.extend_from_slice(v.obs());
            for (e, a) in v.envs().iter().zip(actions.chunks_mut(ACTION_SLOTS)) {
                a.copy_from_slice(&expert_action(e));
            }
            v.step(&actions)?;
        }
        Ok(Self::from_rows(&rows))
    }

    /// `obs` (`n x OBS_DIM`) normalised into `out` (cleared first).
    pub fn apply_rows(&self, obs: &[f32], out: &mut Vec<f32>) {
        out.clear();
        for row in obs.chunks_exact(OBS_DIM) {
            out.extend(
                row.iter()
                    .zip(&self.mean)
                    .zip(&self.inv_std)
                    .map(|((x, m), s)| (x - m) * s),
            );
        }
    }

    /// Checks the lengths and that every number is finite, the scales positive.
    pub fn validate(&self) -> Result<(), String> {
        if self.mean.len() != OBS_DIM || self.inv_std.len() != OBS_DIM {
            return Err(format!(
                "observation normaliser: {} means and {} scales, want {OBS_DIM} each",
                self.mean.len(),
                self.inv_std.len()
            ));
        }
        if !self.mean.iter().all(|m| m.is_finite()) || !self.inv_std.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err("observation normaliser: a non-finite mean or a scale not > 0".into());
        }
        Ok(())
    }

    /// The network on raw observations equal to `net` on normalised ones:
    /// the first layer's weights times the scales, its bias less the mean's share.
    pub fn fold(&self, net: &MlpWeights) -> MlpWeights {
        let mut out = net.clone();
        if let Some(l) = out.layers.first_mut() {
            let n = l.in_dim;
            for (row, b) in l.w.chunks_exact_mut(n.max(1)).zip(l.b.iter_mut()) {
                let mut shift = 0.0f64;
                for ((w, s), m) in row.iter_mut().zip(&self.inv_std).zip(&self.mean) {
                    *w *= s;
                    shift += f64::from(*w) * f64::from(*m);
                }
                *b = (f64::from(*b) - shift) as f32;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::sampling::SplitMix64;
    use crate::train::net::init_mlp;
    use twinarm_shared::{ACT_DIM, HIDDEN};

    fn rows(n: usize, seed: u64) -> Vec<f32> {
        let mut r = SplitMix64::new(seed);
        (0..n * OBS_DIM)
            .map(|k| {
                let i = k % OBS_DIM;
                match i {
                    0 => 0.25,                                     // a constant
                    1 => 0.3 + 0.04 * r.uniform(-1.0, 1.0) as f32, // a centimetre feature
                    _ => (i as f32 * 0.1) + r.uniform(-1.0, 1.0) as f32,
                }
            })
            .collect()
    }

    #[test]
    fn statistics_match_a_hand_computed_case() {
        // two rows: entry 2 is 1 and 3 (mean 2, spread 1); entry 0 constant
        let mut obs = vec![0.5f32; 2 * OBS_DIM];
        obs[2] = 1.0;
        obs[OBS_DIM + 2] = 3.0;
        // entry 5: 0 and 0.004, spread 0.002
        obs[5] = 0.0;
        obs[OBS_DIM + 5] = 0.004;
        let n = ObsNorm::from_rows(&obs);
        assert_eq!(n.mean[2], 2.0);
        assert_eq!(n.inv_std[2], 1.0);
        assert!((n.inv_std[5] - 500.0).abs() < 1e-2, "{}", n.inv_std[5]);
        assert_eq!((n.mean[0], n.inv_std[0]), (0.5, 1.0)); // constant: centred, not scaled
        let mut z = Vec::new();
        n.apply_rows(&obs, &mut z);
        assert_eq!((z[2], z[OBS_DIM + 2], z[0]), (-1.0, 1.0, 0.0));
        n.validate().unwrap();
    }

    #[test]
    fn the_folded_network_on_raw_inputs_equals_the_network_on_normalised_ones() {
        let obs = rows(256, 7);
        let norm = ObsNorm::from_rows(&obs);
        assert!(norm.inv_std[1] > 40.0, "the centimetre feature is scaled up");
        let net = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, ACT_DIM], 1.0, 3);
        let folded = norm.fold(&net);
        let mut z = Vec::new();
        norm.apply_rows(&obs, &mut z);
        for (x, zn) in obs.chunks_exact(OBS_DIM).zip(z.chunks_exact(OBS_DIM)).take(16) {
            let (a, b) = (folded.forward(x), net.forward(zn));
            for (p, q) in a.iter().zip(&b) {
                assert!((p - q).abs() <= 1e-3 * (1.0 + q.abs()), "{p} vs {q}");
            }
        }
    }

    #[test]
    fn a_bad_normaliser_is_refused() {
        let mut n = ObsNorm::identity();
        n.inv_std[3] = 0.0;
        assert!(n.validate().is_err());
        n.inv_std.pop();
        assert!(n.validate().unwrap_err().contains(&format!("{} scales", OBS_DIM - 1)));
    }
}
