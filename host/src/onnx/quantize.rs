//! int8 quantisation of the policy and its int8 ONNX graph.
//!
//! Weights: symmetric int8 per output channel, `w_scale_j = max_i |W_ji| / 127`,
//! zero point 0. Observation: int8 per entry, entry `i` centred at the
//! midpoint of its calibration range, `offset_i = (min_i + max_i) / 2`, and
//! resolved at its own step `s_i = max |x_i - offset_i| / 127` over the
//! calibration batch (a TCP height of 0.12 +- 0.003 m to 0.003 m / 127, a
//! joint to its own range, a flag to 1 / 254); without a calibration batch
//! the default one, offset 0 and `s_i = max |x_i| / 127`. The graph
//! subtracts the offsets (`Sub`, [`QuantizedMlp::obs_offset`]), then
//! multiplies by `1 / s_i` per entry (`Mul`, [`QuantizedMlp::obs_inv_scale`])
//! and quantises with scale 1 (an offset is a zero point, folded as a float
//! subtraction); the first layer's weights carry the steps (`W_ji * s_i`,
//! then quantised per output channel) and its bias the offsets
//! (`b_j + sum_i W_ji * offset_i`, summed in f64, rounded once). Hidden
//! activations: symmetric int8 per tensor, each
//! layer's input scale `max |x| / 127` over the float network's hidden
//! activations for the batch. Per layer the graph is `QuantizeLinear ->
//! MatMulInteger (int8 x int8 -> int32) -> Cast(float) -> Mul(x_scale *
//! w_scale) -> Add(bias) [-> Relu]`; the last layer's `Add` gives the float
//! logits. The core's [`Int8Policy::forward`] does the same arithmetic in
//! the same order.

use std::path::Path;

use prost::Message;
use tract_onnx::pb::{GraphProto, ModelProto, tensor_proto::DataType};
use twinarm_rt_core::policy::{Int8Layer, Int8Policy};
use twinarm_rt_core::{OBS_CLEARANCE, OBS_CUBES_REL, OBS_GOAL_JOINTS, OBS_GOAL_REL, OBS_OBSTACLES_REL};
use twinarm_shared::{ACT_DIM, CLEARANCE_CAP_M, CLEARANCE_FLOOR_M, OBS_DIM, OBS_OBSTACLE_FIELDS, OBS_REL_CAP_M};

use super::export::{ExportError, ExportMeta, model_shell, write_file};
use super::mlp::{MlpError, MlpWeights};
use super::pb_build::{f32_tensor, f32_value_info, i8_tensor, int_attr, node};
use super::{INPUT_NAME, OUTPUT_NAME};
use crate::sampling::SplitMix64;

/// One int8 dense layer.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantizedDense {
    /// Inputs.
    pub in_dim: usize,
    /// Outputs.
    pub out_dim: usize,
    /// Scale of the quantised input, `x ~ q * input_scale`.
    pub input_scale: f32,
    /// int8 weights, `out_dim x in_dim` row-major.
    pub weights: Vec<i8>,
    /// Per output, `input_scale * w_scale_j` (f32), the multiplier of the `i32` sums.
    pub out_scale: Vec<f32>,
    /// Per output, the float bias.
    pub bias: Vec<f32>,
}

/// The int8 policy network.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantizedMlp {
    /// Per observation entry, the multiplier applied (after the offset)
    /// before the first layer's quantisation (`1 / s_i`, `OBS_DIM` values,
    /// finite and > 0).
    pub obs_inv_scale: Vec<f32>,
    /// Per observation entry, the offset subtracted first (the midpoint of
    /// its calibration range, in the entry's unit; `OBS_DIM` values, finite;
    /// 0 in an int8 file of format 2).
    pub obs_offset: Vec<f32>,
    /// The layers, input first.
    pub layers: Vec<QuantizedDense>,
}

/// Why a network could not be quantised.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum QuantizeError {
    /// The float network is refused.
    #[error(transparent)]
    Mlp(#[from] MlpError),
    /// The calibration batch is empty or holds a non-finite value.
    #[error("calibration batch: {0}")]
    Calibration(String),
    /// The quantised network does not have the policy's shape or a bad scale.
    #[error("quantised network: {0}")]
    Shape(String),
}

/// Plausible ranges of each observation component (the layout of
/// `twinarm_shared::OBS_DIM`), used when no calibration batch is given.
/// Obstacle and cube offsets are clamped to +-`OBS_REL_CAP_M` by the
/// observation; sizes 0..0.2 m; the goal offset beyond +-1.5 m saturates.
pub fn observation_ranges() -> [(f32, f32); OBS_DIM] {
    let mut r = [(0.0, 0.0); OBS_DIM];
    let workspace = [(-0.7, 0.7), (-0.7, 0.7), (-0.1, 0.7)];
    let rel = (-OBS_REL_CAP_M, OBS_REL_CAP_M);
    for (k, v) in r.iter_mut().enumerate() {
        *v = match k {
            k if (OBS_OBSTACLES_REL..OBS_CUBES_REL).contains(&k) => match (k - OBS_OBSTACLES_REL) % OBS_OBSTACLE_FIELDS
            {
                0..3 => rel,        // block centre relative to the TCP
                3..6 => (0.0, 0.2), // block size
                _ => (-1.0, 1.0),   // sin, cos 2 relative yaw
            },
            k if (OBS_CUBES_REL..OBS_GOAL_REL).contains(&k) => rel, // other cubes relative to the TCP
            k if (OBS_GOAL_REL..OBS_GOAL_JOINTS).contains(&k) => (-1.5, 1.5), // goal relative to the TCP
            k if (OBS_GOAL_JOINTS..OBS_CLEARANCE).contains(&k) => (-1.0, 1.0), // goal joints relative / pi
            k if k >= OBS_CLEARANCE => (CLEARANCE_FLOOR_M, CLEARANCE_CAP_M), // clearances
            0..6 => (-1.0, 1.0),                                    // joints / pi
            6..9 => workspace[k - 6],                               // TCP
            9..11 => (-1.0, 1.0),                                   // sin, cos yaw
            11 => (-1.6, 1.6),                                      // tilt
            12..15 => workspace[k - 12],                            // target
            15..17 => (-1.0, 1.0),                                  // sin, cos 4 yaw
            17 => (-0.8, 0.8),                                      // yaw error, +-pi/4
            18..21 => workspace[k - 18],                            // place
            21..24 => (0.0, 1.0),                                   // flags
            _ => (-1.5, 1.5),
        };
    }
    r
}

/// The default calibration batch: 1024 observations uniform in
/// [`observation_ranges`] (flags 0 or 1), the same every call.
pub fn default_calibration() -> Vec<[f32; OBS_DIM]> {
    let ranges = observation_ranges();
    let mut rng = SplitMix64::new(0x7477_696e_6172_6d31);
    (0..1024)
        .map(|_| {
            let mut o = [0.0; OBS_DIM];
            for (k, (v, &(lo, hi))) in o.iter_mut().zip(ranges.iter()).enumerate() {
                *v = if (21..24).contains(&k) {
                    f32::from(u8::from(rng.next_u64() & 1 == 1))
                } else {
                    rng.uniform(f64::from(lo), f64::from(hi)) as f32
                };
            }
            o
        })
        .collect()
}

/// `max |x| / 127`, or `1 / 127` for an all-zero tensor.
fn symmetric_scale(max_abs: f32) -> f32 {
    if max_abs > 0.0 { max_abs / 127.0 } else { 1.0 / 127.0 }
}

/// Round half to even and saturate to `[-127, 127]` (symmetric weights).
fn quantize_weight(w: f32, scale: f32) -> i8 {
    (w / scale).round_ties_even().clamp(-127.0, 127.0) as i8
}

/// Quantises `w` (policy-shaped) with input offsets and scales calibrated
/// on `calibration` (observations: each entry centred at the midpoint of its
/// range); if `None`, scales calibrated on [`default_calibration`] and
/// offsets 0.
pub fn quantize(w: &MlpWeights, calibration: Option<&[[f32; OBS_DIM]]>) -> Result<QuantizedMlp, QuantizeError> {
    match calibration {
        Some(b) => calibrate(w, b, true),
        None => calibrate(w, &default_calibration(), false),
    }
}

/// [`quantize`] on `batch`, each observation entry centred at the midpoint
/// of its range in `batch` if `centre`, else at 0.
fn calibrate(w: &MlpWeights, batch: &[[f32; OBS_DIM]], centre: bool) -> Result<QuantizedMlp, QuantizeError> {
    w.validate_policy()?;
    if batch.is_empty() {
        return Err(QuantizeError::Calibration("no observations".to_string()));
    }
    if let Some(i) = batch.iter().position(|o| !o.iter().all(|v| v.is_finite())) {
        return Err(QuantizeError::Calibration(format!(
            "observation {i} holds NaN or infinity"
        )));
    }
    // each observation entry's range, and max |input| of each hidden layer, over the batch
    let mut lo_obs = [f32::INFINITY; OBS_DIM];
    let mut hi_obs = [f32::NEG_INFINITY; OBS_DIM];
    let mut max_in = vec![0.0_f32; w.layers.len()];
    for o in batch {
        for ((lo, hi), &v) in lo_obs.iter_mut().zip(hi_obs.iter_mut()).zip(o) {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
        let acts = w.activations(o);
        for (k, a) in acts.iter().take(w.layers.len() - 1).enumerate() {
            max_in[k + 1] = a.iter().fold(max_in[k + 1], |m, v| m.max(v.abs()));
        }
    }
    // entry i is quantised as (x_i - offset_i) * (1 / s_i) at scale 1; layer
    // 0's weights carry s_i and its bias the offsets. The midpoint in f64,
    // rounded once; max |x_i - offset_i| with the f32 subtraction the pass does.
    let obs_offset: Vec<f32> = lo_obs
        .iter()
        .zip(&hi_obs)
        .map(|(&lo, &hi)| {
            if centre {
                (0.5 * (f64::from(lo) + f64::from(hi))) as f32
            } else {
                0.0
            }
        })
        .collect();
    let max_obs: Vec<f32> = (0..OBS_DIM)
        .map(|i| batch.iter().fold(0.0_f32, |m, o| m.max((o[i] - obs_offset[i]).abs())))
        .collect();
    let obs_inv_scale: Vec<f32> = max_obs.iter().map(|&m| 1.0 / symmetric_scale(m)).collect();
    max_in[0] = 127.0; // layer 0's input scale: 1
    let layers = w
        .layers
        .iter()
        .zip(&max_in)
        .enumerate()
        .map(|(k, (l, &m))| {
            let input_scale = symmetric_scale(m);
            let mut weights = Vec::with_capacity(l.w.len());
            let mut out_scale = Vec::with_capacity(l.out_dim);
            for row in l.w.chunks_exact(l.in_dim) {
                let folded: Vec<f32> = if k == 0 {
                    row.iter().zip(&obs_inv_scale).map(|(&v, &inv)| v / inv).collect()
                } else {
                    row.to_vec()
                };
                let ws = symmetric_scale(folded.iter().fold(0.0_f32, |m, v| m.max(v.abs())));
                weights.extend(folded.iter().map(|&v| quantize_weight(v, ws)));
                out_scale.push(input_scale * ws);
            }
            let bias = if k == 0 {
                // b_j + sum_i W_ji * offset_i: the float weights, summed in f64, rounded once
                l.w.chunks_exact(l.in_dim)
                    .zip(&l.b)
                    .map(|(row, &b)| {
                        let shift: f64 = row
                            .iter()
                            .zip(&obs_offset)
                            .map(|(&v, &o)| f64::from(v) * f64::from(o))
                            .sum();
                        (f64::from(b) + shift) as f32
                    })
                    .collect()
            } else {
                l.b.clone()
            };
            QuantizedDense {
                in_dim: l.in_dim,
                out_dim: l.out_dim,
                input_scale,
                weights,
                out_scale,
                bias,
            }
        })
        .collect();
    let q = QuantizedMlp {
        obs_inv_scale,
        obs_offset,
        layers,
    };
    q.validate_policy()?;
    Ok(q)
}

impl QuantizedMlp {
    /// Checks the policy's shape and that every scale (and observation
    /// multiplier) is finite and positive and every bias (and observation
    /// offset) finite.
    pub fn validate_policy(&self) -> Result<(), QuantizeError> {
        if self.obs_inv_scale.len() != OBS_DIM {
            return Err(QuantizeError::Shape(format!(
                "{} observation multipliers, expected {OBS_DIM}",
                self.obs_inv_scale.len()
            )));
        }
        if let Some(i) = self.obs_inv_scale.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(QuantizeError::Shape(format!(
                "observation entry {i}'s multiplier is not finite and positive"
            )));
        }
        if self.obs_offset.len() != OBS_DIM {
            return Err(QuantizeError::Shape(format!(
                "{} observation offsets, expected {OBS_DIM}",
                self.obs_offset.len()
            )));
        }
        if let Some(i) = self.obs_offset.iter().position(|v| !v.is_finite()) {
            return Err(QuantizeError::Shape(format!(
                "observation entry {i}'s offset is not finite"
            )));
        }
        if self.layers.len() != MlpWeights::POLICY_SHAPE.len() {
            return Err(QuantizeError::Shape(format!("{} layers", self.layers.len())));
        }
        for (k, (l, &(i, o))) in self.layers.iter().zip(MlpWeights::POLICY_SHAPE.iter()).enumerate() {
            if l.in_dim != i
                || l.out_dim != o
                || l.weights.len() != i * o
                || l.out_scale.len() != o
                || l.bias.len() != o
            {
                return Err(QuantizeError::Shape(format!("layer {k} is not {i} -> {o}")));
            }
            let positive = |v: &f32| v.is_finite() && *v > 0.0;
            if !positive(&l.input_scale) || !l.out_scale.iter().all(positive) {
                return Err(QuantizeError::Shape(format!(
                    "layer {k} has a scale that is not finite and positive"
                )));
            }
            if !l.bias.iter().all(|v| v.is_finite()) {
                return Err(QuantizeError::Shape(format!("layer {k} has a non-finite bias")));
            }
        }
        Ok(())
    }
}

fn core_layer<const IN: usize, const OUT: usize>(l: &QuantizedDense, out: &mut Int8Layer<IN, OUT>) {
    out.input_scale = l.input_scale;
    // `validate_policy` made sure there are `IN * OUT` weights, row-major
    out.set_weights(|j, i| l.weights.get(j * IN + i).copied().unwrap_or(0));
    out.out_scale.copy_from_slice(&l.out_scale);
    out.bias.copy_from_slice(&l.bias);
}

/// The core's fixed-size network of `q`.
pub fn to_core(q: &QuantizedMlp) -> Result<Box<Int8Policy>, QuantizeError> {
    q.validate_policy()?;
    let mut p = Box::new(Int8Policy::ZERO);
    p.obs_inv_scale.copy_from_slice(&q.obs_inv_scale);
    p.obs_offset.copy_from_slice(&q.obs_offset);
    core_layer(&q.layers[0], &mut p.l1);
    core_layer(&q.layers[1], &mut p.l2);
    core_layer(&q.layers[2], &mut p.l3);
    Ok(p)
}

/// The initializer of the per-entry observation multipliers, `[1, OBS_DIM]` f32.
pub const OBS_INV_SCALE: &str = "obs_inv_scale";
/// The initializer of the per-entry observation offsets, `[1, OBS_DIM]` f32
/// (subtracted before [`OBS_INV_SCALE`] multiplies; since format 3).
pub const OBS_OFFSET: &str = "obs_offset";
/// The output of the `Sub` that centres the observation (format 3), the
/// first input of the `Mul` by [`OBS_INV_SCALE`].
const OBS_CENTRED: &str = "obs_centred";
/// The output of the `Mul` by [`OBS_INV_SCALE`], layer 0's input.
const OBS_SCALED: &str = "obs_scaled";

/// The int8 ONNX model of `q`.
pub fn int8_onnx_model(q: &QuantizedMlp, m: &ExportMeta) -> Result<ModelProto, QuantizeError> {
    q.validate_policy()?;
    let mut g = GraphProto {
        name: "twinarm_policy_int8".to_string(),
        input: vec![f32_value_info(INPUT_NAME, &[1, OBS_DIM])],
        output: vec![f32_value_info(OUTPUT_NAME, &[1, ACT_DIM])],
        ..GraphProto::default()
    };
    let last = q.layers.len() - 1;
    // the observation centred, then scaled per entry, then layer 0 quantises it at its scale (1)
    g.initializer.push(f32_tensor(OBS_OFFSET, &[1, OBS_DIM], &q.obs_offset));
    g.initializer
        .push(f32_tensor(OBS_INV_SCALE, &[1, OBS_DIM], &q.obs_inv_scale));
    g.node
        .push(node("Sub", "obs_centre", &[INPUT_NAME, OBS_OFFSET], OBS_CENTRED));
    g.node
        .push(node("Mul", "obs_scale", &[OBS_CENTRED, OBS_INV_SCALE], OBS_SCALED));
    let mut x = OBS_SCALED.to_string();
    for (k, l) in q.layers.iter().enumerate() {
        let mut wt = vec![0_i8; l.in_dim * l.out_dim];
        for j in 0..l.out_dim {
            for i in 0..l.in_dim {
                wt[i * l.out_dim + j] = l.weights[j * l.in_dim + i];
            }
        }
        let n = |s: &str| format!("l{k}.{s}");
        g.initializer.push(f32_tensor(&n("x_scale"), &[], &[l.input_scale]));
        g.initializer.push(i8_tensor(&n("x_zero_point"), &[], &[0]));
        g.initializer
            .push(i8_tensor(&n("weight_q"), &[l.in_dim, l.out_dim], &wt));
        g.initializer
            .push(f32_tensor(&n("out_scale"), &[l.out_dim], &l.out_scale));
        g.initializer.push(f32_tensor(&n("bias"), &[l.out_dim], &l.bias));
        g.node.push(node(
            "QuantizeLinear",
            &n("quantize"),
            &[&x, &n("x_scale"), &n("x_zero_point")],
            &n("xq"),
        ));
        g.node.push(node(
            "MatMulInteger",
            &n("matmul"),
            &[&n("xq"), &n("weight_q")],
            &n("acc"),
        ));
        let mut cast = node("Cast", &n("cast"), &[&n("acc")], &n("accf"));
        cast.attribute.push(int_attr("to", DataType::Float as i64));
        g.node.push(cast);
        g.node
            .push(node("Mul", &n("mul"), &[&n("accf"), &n("out_scale")], &n("scaled")));
        if k == last {
            g.node
                .push(node("Add", &n("add"), &[&n("scaled"), &n("bias")], OUTPUT_NAME));
        } else {
            g.node
                .push(node("Add", &n("add"), &[&n("scaled"), &n("bias")], &n("add")));
            g.node.push(node("Relu", &n("relu"), &[&n("add")], &n("relu")));
            x = n("relu");
        }
    }
    Ok(model_shell(g, "int8", m))
}

/// The int8 ONNX file's bytes.
pub fn int8_onnx_bytes(q: &QuantizedMlp, m: &ExportMeta) -> Result<Vec<u8>, QuantizeError> {
    Ok(int8_onnx_model(q, m)?.encode_to_vec())
}

/// Writes the int8 ONNX file atomically.
pub fn write_int8_onnx(path: &Path, q: &QuantizedMlp, m: &ExportMeta) -> Result<(), ExportError> {
    write_file(path, &int8_onnx_bytes(q, m)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_calibration_lies_in_the_ranges() {
        let ranges = observation_ranges();
        for o in default_calibration() {
            for (v, (lo, hi)) in o.iter().zip(ranges) {
                assert!((lo..=hi).contains(v));
            }
        }
    }

    #[test]
    fn weights_use_the_full_symmetric_range() {
        let q = quantize(&MlpWeights::random_policy(3), None).unwrap();
        for l in &q.layers {
            for row in l.weights.chunks_exact(l.in_dim) {
                assert_eq!(row.iter().map(|w| w.unsigned_abs()).max(), Some(127));
            }
        }
    }

    #[test]
    fn each_observation_entry_gets_its_own_step() {
        let w = MlpWeights::random_policy(5);
        let mut batch = default_calibration();
        // entry 6 (TCP x) never beyond 0.25 m, entry 21 (a flag) never set
        for o in &mut batch {
            o[6] = o[6].clamp(-0.25, 0.25);
            o[21] = 0.0;
        }
        batch[0][6] = 0.25;
        let q = quantize(&w, Some(&batch)).unwrap();
        assert!(
            (q.obs_inv_scale[6] - 127.0 / 0.25).abs() < 1e-3,
            "{}",
            q.obs_inv_scale[6]
        );
        assert_eq!(q.obs_inv_scale[21], 127.0);
        assert_eq!((q.obs_offset[6], q.obs_offset[21]), (0.0, 0.0));
        // every entry centred at the midpoint of its range in the batch, its step half that range / 127
        for i in 0..OBS_DIM {
            let lo = batch.iter().map(|o| o[i]).fold(f32::INFINITY, f32::min);
            let hi = batch.iter().map(|o| o[i]).fold(f32::NEG_INFINITY, f32::max);
            assert!((q.obs_offset[i] - 0.5 * (lo + hi)).abs() <= 1e-6, "{i}");
            if hi > lo {
                let step = 1.0 / q.obs_inv_scale[i];
                assert!(
                    (step - 0.5 * (hi - lo) / 127.0).abs() <= 1e-5 * step.max(1e-3),
                    "{i}: {step}"
                );
            }
        }
        assert_eq!(q.layers[0].input_scale, 1.0);
        // layer 0 carries the steps: its dequantised weight times the step is the float weight
        let l = &q.layers[0];
        for j in 0..4 {
            let ws = l.out_scale[j];
            for i in 0..OBS_DIM {
                let got = f32::from(l.weights[j * OBS_DIM + i]) * ws * q.obs_inv_scale[i];
                let want = w.layers[0].w[j * OBS_DIM + i];
                assert!(
                    (got - want).abs() <= 0.51 * ws * q.obs_inv_scale[i] + 1e-6,
                    "{j} {i}: {got} vs {want}"
                );
            }
            // and its bias the offsets: b_j + sum_i W_ji offset_i
            let shift: f64 = (0..OBS_DIM)
                .map(|i| f64::from(w.layers[0].w[j * OBS_DIM + i]) * f64::from(q.obs_offset[i]))
                .sum();
            let want = f64::from(w.layers[0].b[j]) + shift;
            assert!(
                (f64::from(l.bias[j]) - want).abs() <= 1e-6,
                "{j}: {} vs {want}",
                l.bias[j]
            );
        }
        // the other layers' biases are the float ones
        assert_eq!(q.layers[1].bias, w.layers[1].b);
    }

    #[test]
    fn a_bad_observation_multiplier_is_refused() {
        let mut q = quantize(&MlpWeights::random_policy(3), None).unwrap();
        q.obs_inv_scale[4] = f32::NAN;
        assert!(matches!(q.validate_policy(), Err(QuantizeError::Shape(m)) if m.contains("entry 4")));
        q.obs_inv_scale.pop();
        assert!(q.validate_policy().is_err());
    }

    #[test]
    fn a_bad_observation_offset_is_refused() {
        let mut q = quantize(&MlpWeights::random_policy(3), None).unwrap();
        q.obs_offset[9] = f32::INFINITY;
        assert!(
            matches!(q.validate_policy(), Err(QuantizeError::Shape(m)) if m == "observation entry 9's offset is not finite")
        );
        q.obs_offset[9] = 0.0;
        q.obs_offset.pop();
        assert!(
            matches!(q.validate_policy(), Err(QuantizeError::Shape(m)) if m.contains(&format!("{} observation offsets, expected {OBS_DIM}", OBS_DIM - 1)))
        );
    }

    #[test]
    fn without_a_calibration_batch_the_offsets_are_0() {
        let q = quantize(&MlpWeights::random_policy(3), None).unwrap();
        assert_eq!(q.obs_offset, vec![0.0; OBS_DIM]);
        assert_eq!(q.layers[0].bias, MlpWeights::random_policy(3).layers[0].b);
    }

    /// Entries with a large mean and a small spread (a TCP at 0.12 +- 0.003 m),
    /// their first-layer weights folded for raw inputs as the trainer's
    /// normalisation makes them (`W / std`, bias `b - W mean / std`): the
    /// network and its calibration batch.
    fn narrow_entries_network(seed: u64) -> (MlpWeights, Vec<[f32; OBS_DIM]>, Vec<[f32; OBS_DIM]>) {
        // (entry, mean, half spread)
        const NARROW: [(usize, f32, f32); 6] = [
            (6, 0.31, 0.004),
            (7, -0.22, 0.004),
            (8, 0.12, 0.003),
            (12, 0.33, 0.005),
            (13, -0.18, 0.005),
            (14, 0.045, 0.002),
        ];
        let mut w = MlpWeights::random_policy(seed);
        let l0 = &mut w.layers[0];
        for (row, b) in l0.w.chunks_exact_mut(OBS_DIM).zip(l0.b.iter_mut()) {
            for &(i, mean, half) in &NARROW {
                row[i] /= half;
                *b -= row[i] * mean;
            }
        }
        let mut rng = SplitMix64::new(seed ^ 0x5eed);
        let mut draw = |n: usize| -> Vec<[f32; OBS_DIM]> {
            let mut batch = default_calibration();
            batch.truncate(n);
            for o in &mut batch {
                for &(i, mean, half) in &NARROW {
                    o[i] = mean + half * rng.uniform(-1.0, 1.0) as f32;
                }
            }
            batch
        };
        let calibration = draw(512);
        let held_out = draw(256);
        (w, calibration, held_out)
    }

    /// Max |int8 - float| over `batch` of layer 0's pre-activation and of the logits.
    fn int8_errors(w: &MlpWeights, q: &QuantizedMlp, batch: &[[f32; OBS_DIM]]) -> (f32, f32) {
        let p = to_core(q).unwrap();
        let (mut pre, mut logits) = (0.0_f32, 0.0_f32);
        for o in batch {
            let mut q0 = [0_i16; OBS_DIM];
            p.l1.quantize_input(&p.scaled_obs(o), &mut q0);
            let mut y = [0.0_f32; twinarm_shared::HIDDEN];
            p.l1.affine(&q0, &mut y);
            let float_pre = w.layers[0].apply(o);
            pre = y.iter().zip(&float_pre).fold(pre, |m, (a, b)| m.max((a - b).abs()));
            let float = w.forward(o);
            logits = p
                .forward(o)
                .iter()
                .zip(&float)
                .fold(logits, |m, (a, b)| m.max((a - b).abs()));
        }
        (pre, logits)
    }

    #[test]
    fn centred_entries_track_the_float_network_much_better_than_offset_0() {
        for seed in [1, 2] {
            let (w, calibration, held_out) = narrow_entries_network(seed);
            let centred = quantize(&w, Some(&calibration)).unwrap();
            let old = calibrate(&w, &calibration, false).unwrap();
            assert!(
                (centred.obs_offset[8] - 0.12).abs() < 0.0005,
                "{}",
                centred.obs_offset[8]
            );
            assert!(old.obs_offset.iter().all(|&o| o == 0.0));
            let (pre, logits) = int8_errors(&w, &centred, &held_out);
            let (old_pre, old_logits) = int8_errors(&w, &old, &held_out);
            println!(
                "seed {seed}: layer-0 pre-activation max error {pre} (offset 0: {old_pre}), \
                 logits {logits} (offset 0: {old_logits})"
            );
            // the old quantiser (offset 0) misses both bounds
            assert!(pre < 0.02 && 10.0 * pre < old_pre, "{pre} vs {old_pre}");
            assert!(logits < 0.02 && 5.0 * logits < old_logits, "{logits} vs {old_logits}");
        }
    }

    #[test]
    fn empty_calibration_is_refused() {
        let e = quantize(&MlpWeights::random_policy(3), Some(&[])).unwrap_err();
        assert!(matches!(e, QuantizeError::Calibration(_)));
    }
}
