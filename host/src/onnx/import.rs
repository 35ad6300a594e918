//! Loading a policy ONNX file: the protobuf, the opset, the twinarm metadata,
//! the input and output names and shapes, then tract's own check and plan.
//! Every refusal names the file and the problem.

use std::path::Path;
use std::sync::Arc;

use prost::Message;
use tract_onnx::pb::{self, ModelProto, TensorProto, ValueInfoProto, tensor_proto::DataType};
use tract_onnx::prelude::{
    DatumType, Framework, InferenceModelExt, IntoRunnable, IntoTValue, Tensor, TractError, TypedRunnableModel, tvec,
};
use twinarm_shared::{ACT_DIM, OBS_DIM};

use super::quantize::{OBS_INV_SCALE, OBS_OFFSET, QuantizedDense, QuantizedMlp};
use super::{FORMAT_VERSION, INPUT_NAME, OPSET, OUTPUT_NAME, meta_keys};

/// Why a policy file was refused: the file's name and what is wrong.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {problem}")]
pub struct ImportError {
    /// The file (its path as given, or the name passed to [`load_bytes`]).
    pub file: String,
    /// What is wrong, one line.
    pub problem: String,
}

/// Float or int8 (the file's `twinarm.kind` metadata).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyKind {
    /// f32 weights (`MatMul`).
    Float,
    /// int8 weights (`MatMulInteger`).
    Int8,
}

/// A checked policy file, with tract's optimised plan to run it.
#[derive(Debug)]
pub struct LoadedPolicy {
    /// The file's name, for errors.
    pub file: String,
    /// Float or int8.
    pub kind: PolicyKind,
    /// The `twinarm.curriculum` metadata, if present.
    pub curriculum: Option<String>,
    /// The parsed protobuf.
    pub model: ModelProto,
    plan: Arc<TypedRunnableModel>,
}

impl LoadedPolicy {
    /// The logits for one observation, run by tract.
    pub fn run(&self, obs: &[f32; OBS_DIM]) -> Result<[f32; ACT_DIM], ImportError> {
        let fail = |e: TractError| ImportError {
            file: self.file.clone(),
            problem: format!("tract could not run it: {e:#}"),
        };
        let input = Tensor::from_shape(&[1, OBS_DIM], obs).map_err(fail)?;
        let out = super::precheck::guarded(|| self.plan.run(tvec![input.into_tvalue()]))
            .map_err(|problem| ImportError {
                file: self.file.clone(),
                problem,
            })?
            .map_err(fail)?;
        let view = out[0].to_plain_array_view::<f32>().map_err(fail)?;
        let mut logits = [0.0; ACT_DIM];
        if view.len() != ACT_DIM {
            return Err(ImportError {
                file: self.file.clone(),
                problem: format!("tract gave {} outputs, expected {ACT_DIM}", view.len()),
            });
        }
        for (l, v) in logits.iter_mut().zip(view.iter()) {
            *l = *v;
        }
        finite_logits(&self.file, &logits).map_err(|mut e| {
            if let Some((name, magnitude)) = largest_weight(&self.model) {
                e.problem.push_str(&format!(
                    "; its largest weight is {magnitude:e} in initializer `{name}`"
                ));
            }
            e
        })?;
        Ok(logits)
    }

    /// The quantised network of an int8 file (its initializers).
    pub fn quantized(&self) -> Result<QuantizedMlp, ImportError> {
        quantized_from_model(&self.model).map_err(|problem| ImportError {
            file: self.file.clone(),
            problem,
        })
    }

    /// The f32 network of a float file (its initializers `l{k}.weight`,
    /// `l{k}.bias`), e.g. to run it on many threads (tract plans are not
    /// shared across threads here). Equal to what tract runs.
    pub fn weights(&self) -> Result<super::MlpWeights, ImportError> {
        let fail = |problem: String| ImportError {
            file: self.file.clone(),
            problem,
        };
        if self.kind != PolicyKind::Float {
            return Err(fail("an int8 file holds no f32 weights".to_string()));
        }
        let mut layers = Vec::new();
        for (k, &(i, o)) in super::MlpWeights::POLICY_SHAPE.iter().enumerate() {
            let wt = f32_data(
                initializer(&self.model, &format!("l{k}.weight")).map_err(fail)?,
                &[i, o],
            )
            .map_err(fail)?;
            let b = f32_data(initializer(&self.model, &format!("l{k}.bias")).map_err(fail)?, &[o]).map_err(fail)?;
            let mut w = vec![0.0_f32; i * o];
            for a in 0..i {
                for c in 0..o {
                    w[c * i + a] = wt[a * o + c];
                }
            }
            layers.push(super::Dense {
                w,
                b,
                in_dim: i,
                out_dim: o,
            });
        }
        let net = super::MlpWeights { layers };
        net.validate_policy().map_err(|e| fail(e.to_string()))?;
        Ok(net)
    }

    /// The tract plan (e.g. to time it).
    pub fn plan(&self) -> &Arc<TypedRunnableModel> {
        &self.plan
    }
}

/// Refuses `logits` (a policy's outputs for one observation, from `file`)
/// when one is NaN or infinite: finite weights can still overflow f32 (a
/// flipped exponent bit makes a weight 1e38), and such outputs must never
/// be taken for actions.
pub fn finite_logits(file: &str, logits: &[f32]) -> Result<(), ImportError> {
    match logits.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(k) => Err(ImportError {
            file: file.to_string(),
            problem: format!(
                "output `{OUTPUT_NAME}` is not finite for this observation ({} of its {} entries; entry {k} is {}): \
                 the weights overflow f32",
                logits.iter().filter(|v| !v.is_finite()).count(),
                logits.len(),
                logits[k]
            ),
        }),
    }
}

/// The float initializer holding the largest magnitude, and that magnitude.
fn largest_weight(model: &ModelProto) -> Option<(String, f32)> {
    let graph = model.graph.as_ref()?;
    graph
        .initializer
        .iter()
        .filter(|t| t.data_type == DataType::Float as i32)
        .map(|t| {
            let max = if t.raw_data.is_empty() {
                t.float_data.iter().map(|v| v.abs()).fold(0.0_f32, f32::max)
            } else {
                t.raw_data
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]).abs())
                    .fold(0.0_f32, f32::max)
            };
            (t.name.clone(), max)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// Largest policy file read, bytes (a shipped float policy is about 100 KiB).
pub const MAX_POLICY_FILE_BYTES: u64 = 64 << 20;

/// Loads and checks a policy file.
pub fn load_file(path: &Path) -> Result<LoadedPolicy, ImportError> {
    let file = path.display().to_string();
    let bytes = crate::bounded_read::read_max(path, MAX_POLICY_FILE_BYTES).map_err(|e| ImportError {
        file: file.clone(),
        problem: format!("cannot read: {e}"),
    })?;
    load_bytes(&bytes, &file)
}

/// Loads and checks a policy file's bytes; `file` names it in errors.
pub fn load_bytes(bytes: &[u8], file: &str) -> Result<LoadedPolicy, ImportError> {
    let err = |problem: String| ImportError {
        file: file.to_string(),
        problem,
    };
    if bytes.is_empty() {
        return Err(err("empty file, not an ONNX model".to_string()));
    }
    let model =
        ModelProto::decode(bytes).map_err(|e| err(format!("not an ONNX model, or truncated (protobuf: {e})")))?;
    let kind = check_model(&model).map_err(err)?;
    super::precheck::check(&model).map_err(err)?;
    let curriculum = meta(&model, meta_keys::CURRICULUM).map(str::to_string);
    if kind == PolicyKind::Int8 {
        quantized_from_model(&model).map_err(err)?;
    }
    let tract_err = |e: TractError| err(format!("tract refused it: {e:#}"));
    let typed = super::precheck::guarded(|| tract_onnx::onnx().model_for_proto_model(&model)?.into_optimized())
        .map_err(err)?
        .map_err(tract_err)?;
    for (what, fact, dim) in [
        ("input", typed.input_fact(0).map_err(tract_err)?, OBS_DIM),
        ("output", typed.output_fact(0).map_err(tract_err)?, ACT_DIM),
    ] {
        let ok = fact.datum_type == DatumType::F32 && fact.shape.as_concrete() == Some(&[1, dim][..]);
        if !ok {
            return Err(err(format!(
                "tract sees the {what} as {fact:?}, expected [1, {dim}] f32"
            )));
        }
    }
    let plan = super::precheck::guarded(|| typed.into_runnable())
        .map_err(err)?
        .map_err(tract_err)?;
    Ok(LoadedPolicy {
        file: file.to_string(),
        kind,
        curriculum,
        model,
        plan,
    })
}

fn meta<'m>(model: &'m ModelProto, key: &str) -> Option<&'m str> {
    model
        .metadata_props
        .iter()
        .find(|p| p.key == key)
        .map(|p| p.value.as_str())
}

/// The file-level checks: opset, metadata, graph input and output.
fn check_model(model: &ModelProto) -> Result<PolicyKind, String> {
    let opset = model
        .opset_import
        .iter()
        .find(|o| o.domain.is_empty() || o.domain == "ai.onnx")
        .map(|o| o.version)
        .ok_or_else(|| "no default-domain opset import (truncated, or not a policy file)".to_string())?;
    if opset < OPSET {
        return Err(format!("opset {opset} is below the required {OPSET}"));
    }
    let required = |key: &str| {
        meta(model, key).ok_or_else(|| format!("missing metadata `{key}` (truncated, or not a twinarm policy file)"))
    };
    let version = required(meta_keys::FORMAT_VERSION)?;
    if !READ_FORMAT_VERSIONS.contains(&version) {
        return Err(format!(
            "format version {version} is not supported (expected {FORMAT_VERSION})"
        ));
    }
    for (key, dim) in [(meta_keys::OBS_DIM, OBS_DIM), (meta_keys::ACT_DIM, ACT_DIM)] {
        let v = required(key)?;
        if v != dim.to_string() {
            return Err(format!("metadata `{key}` is {v}, this build expects {dim}"));
        }
    }
    let kind = match required(meta_keys::KIND)? {
        "float" => PolicyKind::Float,
        "int8" => PolicyKind::Int8,
        other => {
            return Err(format!(
                "metadata `{}` is `{other}`, expected float or int8",
                meta_keys::KIND
            ));
        }
    };
    if kind == PolicyKind::Int8 && version == FLOAT_FORMAT_VERSION_1 {
        return Err(format!(
            "an int8 file of format version {version} (one input scale for every observation entry) \
             is not supported (expected {INT8_FORMAT_VERSION_2} or {FORMAT_VERSION}, a step per entry): \
             quantise its float file again"
        ));
    }
    let graph = model.graph.as_ref().ok_or_else(|| "no graph".to_string())?;
    let initializers: Vec<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let inputs: Vec<&ValueInfoProto> = graph
        .input
        .iter()
        .filter(|i| !initializers.contains(&i.name.as_str()))
        .collect();
    check_io("input", &inputs, INPUT_NAME, OBS_DIM)?;
    let outputs: Vec<&ValueInfoProto> = graph.output.iter().collect();
    check_io("output", &outputs, OUTPUT_NAME, ACT_DIM)?;
    Ok(kind)
}

fn check_io(what: &str, values: &[&ValueInfoProto], name: &str, dim: usize) -> Result<(), String> {
    let [v] = values else {
        return Err(format!(
            "the graph has {} {what}s, expected one, `{name}`",
            values.len()
        ));
    };
    if v.name != name {
        return Err(format!("the graph's {what} is named `{}`, expected `{name}`", v.name));
    }
    let tensor = match v.r#type.as_ref().and_then(|t| t.value.as_ref()) {
        Some(pb::type_proto::Value::TensorType(t)) => t,
        None => return Err(format!("the {what} `{name}` has no tensor type")),
    };
    if tensor.elem_type != DataType::Float as i32 {
        return Err(format!(
            "the {what} `{name}` is not float (element type {})",
            tensor.elem_type
        ));
    }
    let dims: Vec<Option<i64>> = tensor
        .shape
        .as_ref()
        .map(|s| {
            s.dim
                .iter()
                .map(|d| match d.value {
                    Some(pb::tensor_shape_proto::dimension::Value::DimValue(v)) => Some(v),
                    _ => None,
                })
                .collect()
        })
        .unwrap_or_default();
    if dims != [Some(1), Some(dim as i64)] {
        let shown: Vec<String> = dims
            .iter()
            .map(|d| d.map_or("?".to_string(), |v| v.to_string()))
            .collect();
        return Err(format!(
            "the {what} `{name}` has shape [{}], expected [1, {dim}]",
            shown.join(", ")
        ));
    }
    Ok(())
}

fn initializer<'m>(model: &'m ModelProto, name: &str) -> Result<&'m TensorProto, String> {
    model
        .graph
        .as_ref()
        .and_then(|g| g.initializer.iter().find(|t| t.name == name))
        .ok_or_else(|| format!("missing initializer `{name}`"))
}

fn tensor_dims(t: &TensorProto, expected: &[usize]) -> Result<(), String> {
    let want: Vec<i64> = expected.iter().map(|&d| d as i64).collect();
    if t.dims != want {
        return Err(format!(
            "initializer `{}` has dims {:?}, expected {:?}",
            t.name, t.dims, want
        ));
    }
    Ok(())
}

fn f32_data(t: &TensorProto, expected: &[usize]) -> Result<Vec<f32>, String> {
    tensor_dims(t, expected)?;
    let n: usize = expected.iter().product();
    if t.data_type != DataType::Float as i32 {
        return Err(format!("initializer `{}` is not float", t.name));
    }
    let v: Vec<f32> = if !t.raw_data.is_empty() {
        t.raw_data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    } else {
        t.float_data.clone()
    };
    if v.len() != n {
        return Err(format!(
            "initializer `{}` holds {} values, expected {n}",
            t.name,
            v.len()
        ));
    }
    Ok(v)
}

fn i8_data(t: &TensorProto, expected: &[usize]) -> Result<Vec<i8>, String> {
    tensor_dims(t, expected)?;
    let n: usize = expected.iter().product();
    if t.data_type != DataType::Int8 as i32 {
        return Err(format!("initializer `{}` is not int8", t.name));
    }
    let v: Vec<i8> = if !t.raw_data.is_empty() {
        t.raw_data.iter().map(|&b| b as i8).collect()
    } else {
        t.int32_data.iter().map(|&v| v as i8).collect()
    };
    if v.len() != n {
        return Err(format!(
            "initializer `{}` holds {} values, expected {n}",
            t.name,
            v.len()
        ));
    }
    Ok(v)
}

/// Float files of format version 1 have the same graph as versions 2 and
/// 3 and load; int8 files of version 1 are refused.
const FLOAT_FORMAT_VERSION_1: &str = "1";
/// int8 files of format version 2 (no observation offsets: the `Mul` by
/// `obs_inv_scale` takes `obs` itself) load with offsets 0, the same graph;
/// float files of version 2 are those of version 3.
const INT8_FORMAT_VERSION_2: &str = "2";
/// Every format version read (float: all; int8: 2 and [`FORMAT_VERSION`]).
const READ_FORMAT_VERSIONS: [&str; 3] = [FLOAT_FORMAT_VERSION_1, INT8_FORMAT_VERSION_2, FORMAT_VERSION];

/// Checks where an int8 file's graph centres and scales the observation:
/// format 3, exactly one node reads `obs`, `Sub(obs, obs_offset)`, and
/// exactly one reads its output, `Mul(obs_centred, obs_inv_scale)`;
/// format 2, exactly one node reads `obs`, `Mul(obs, obs_inv_scale)`. The
/// `Mul`'s output is read by layer 0's `QuantizeLinear` and nothing else.
/// So the graph tract runs does what the core's pass does.
fn check_int8_input_nodes(model: &ModelProto, centred: bool) -> Result<(), String> {
    let nodes = model.graph.as_ref().map(|g| g.node.as_slice()).unwrap_or(&[]);
    let readers =
        |value: &str| -> Vec<&pb::NodeProto> { nodes.iter().filter(|n| n.input.iter().any(|i| i == value)).collect() };
    let expect = |value: &str, op: &str, inputs: [&str; 2]| -> Result<String, String> {
        let found = readers(value);
        let wanted = format!("`{op}({})`", inputs.join(", "));
        match found.as_slice() {
            [n] if n.op_type == op && n.input == inputs && n.output.len() == 1 => Ok(n.output[0].clone()),
            [n] => Err(format!(
                "`{value}` is read by `{}({})`, expected {wanted} (format {})",
                n.op_type,
                n.input.join(", "),
                if centred { FORMAT_VERSION } else { INT8_FORMAT_VERSION_2 }
            )),
            other => Err(format!(
                "`{value}` is read by {} nodes, expected one, {wanted} (format {})",
                other.len(),
                if centred { FORMAT_VERSION } else { INT8_FORMAT_VERSION_2 }
            )),
        }
    };
    let scaled = if centred {
        let centred_out = expect(INPUT_NAME, "Sub", [INPUT_NAME, OBS_OFFSET])?;
        expect(&centred_out, "Mul", [centred_out.as_str(), OBS_INV_SCALE])?
    } else {
        expect(INPUT_NAME, "Mul", [INPUT_NAME, OBS_INV_SCALE])?
    };
    match readers(&scaled).as_slice() {
        [n] if n.op_type == "QuantizeLinear" && n.input.first() == Some(&scaled) => Ok(()),
        _ => Err(format!(
            "the scaled observation `{scaled}` is not read by layer 0's `QuantizeLinear` alone"
        )),
    }
}

/// The quantised network held by an int8 file's initializers (the names the
/// quantiser writes: `obs_offset` (format 3; 0 in format 2), `obs_inv_scale`,
/// `l{k}.x_scale`, `l{k}.weight_q`, `l{k}.out_scale`, `l{k}.bias`), after
/// checking the nodes that centre and scale the observation.
pub fn quantized_from_model(model: &ModelProto) -> Result<QuantizedMlp, String> {
    let centred = match meta(model, meta_keys::FORMAT_VERSION) {
        Some(FORMAT_VERSION) => true,
        Some(INT8_FORMAT_VERSION_2) => false,
        Some(v) => {
            return Err(format!(
                "an int8 file of format version {v} is not supported (expected {INT8_FORMAT_VERSION_2} or {FORMAT_VERSION})"
            ));
        }
        None => return Err(format!("missing metadata `{}`", meta_keys::FORMAT_VERSION)),
    };
    let obs_inv_scale = f32_data(initializer(model, OBS_INV_SCALE)?, &[1, OBS_DIM])?;
    let obs_offset = if centred {
        f32_data(initializer(model, OBS_OFFSET)?, &[1, OBS_DIM])?
    } else {
        vec![0.0; OBS_DIM]
    };
    check_int8_input_nodes(model, centred)?;
    let mut layers = Vec::new();
    for (k, &(i, o)) in super::MlpWeights::POLICY_SHAPE.iter().enumerate() {
        let n = |s: &str| format!("l{k}.{s}");
        let zp = i8_data(initializer(model, &n("x_zero_point"))?, &[])?;
        if zp != [0] {
            return Err(format!(
                "initializer `{}` is not 0 (symmetric int8 expected)",
                n("x_zero_point")
            ));
        }
        let wt = i8_data(initializer(model, &n("weight_q"))?, &[i, o])?;
        let mut weights = vec![0_i8; i * o];
        for a in 0..i {
            for b in 0..o {
                weights[b * i + a] = wt[a * o + b];
            }
        }
        layers.push(QuantizedDense {
            in_dim: i,
            out_dim: o,
            input_scale: f32_data(initializer(model, &n("x_scale"))?, &[])?[0],
            weights,
            out_scale: f32_data(initializer(model, &n("out_scale"))?, &[o])?,
            bias: f32_data(initializer(model, &n("bias"))?, &[o])?,
        });
    }
    let q = QuantizedMlp {
        obs_inv_scale,
        obs_offset,
        layers,
    };
    q.validate_policy().map_err(|e| e.to_string())?;
    Ok(q)
}
