//! The policy as ONNX: the plain f32 network ([`MlpWeights`]), the float
//! ONNX file, its int8 version (symmetric per-output-channel int8 weights,
//! `MatMulInteger`), loading and checking both with tract, and the compact
//! blob the real-time core runs.
//!
//! ```
//! use twinarm_host::onnx::{self, ExportMeta, MlpWeights};
//! use twinarm_shared::OBS_DIM;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let weights = MlpWeights::random_policy(7);
//! let meta = ExportMeta::default();
//! let float_bytes = onnx::float_onnx_bytes(&weights, &meta)?;
//! let policy = onnx::load_bytes(&float_bytes, "random.onnx")?;
//! let logits = policy.run(&[0.1; OBS_DIM])?;
//! let reference = weights.forward(&[0.1; OBS_DIM]);
//! assert!(logits.iter().zip(&reference).all(|(a, b)| (a - b).abs() < 1e-5));
//!
//! let q = onnx::quantize(&weights, None)?;
//! let int8 = onnx::load_bytes(&onnx::int8_onnx_bytes(&q, &meta)?, "random.int8.onnx")?;
//! let core = onnx::to_core(&q)?;
//! assert_eq!(int8.run(&[0.1; OBS_DIM])?, core.forward(&[0.1; OBS_DIM]));
//! # Ok(())
//! # }
//! ```

mod blob;
mod export;
mod import;
mod mlp;
mod policy_file;
mod precheck;
mod quantize;

pub use blob::{blob_bytes, blob_from_onnx_file, read_blob_file};
pub use export::{ExportError, ExportMeta, float_onnx_bytes, float_onnx_model, write_float_onnx};
pub use import::{
    ImportError, LoadedPolicy, MAX_POLICY_FILE_BYTES, PolicyKind, finite_logits, load_bytes, load_file,
    quantized_from_model,
};
pub use mlp::{Dense, MlpError, MlpWeights};
pub use policy_file::{PolicyFileError, PolicyRunner, load_int8, load_runner};
pub use quantize::{
    OBS_INV_SCALE, OBS_OFFSET, QuantizeError, QuantizedDense, QuantizedMlp, default_calibration, int8_onnx_bytes,
    int8_onnx_model, observation_ranges, quantize, to_core, write_int8_onnx,
};

/// The format version written in every policy file's metadata. Version 2
/// gave the int8 file a step per observation entry (`obs_inv_scale`); an
/// int8 file of version 1 is refused, a float file of version 1 (the same
/// graph) still loads. Version 3 gave the int8 file an offset per
/// observation entry (`obs_offset`, the midpoint of its calibration range,
/// subtracted by a `Sub` before the `Mul` by `obs_inv_scale`, and folded
/// into the first layer's bias); an int8 file of version 2 (no `Sub`) still
/// loads, with offsets 0; float files of versions 1, 2 and 3 are the same graph.
pub const FORMAT_VERSION: &str = "3";
/// The opset the files are written with (and the lowest one accepted).
pub const OPSET: i64 = 17;
/// The ONNX IR version written (ONNX 1.12, the first with opset 17).
pub const IR_VERSION: i64 = 8;
/// The graph's input name: the observation `[1, OBS_DIM]` f32.
pub const INPUT_NAME: &str = "obs";
/// The graph's output name: the logits `[1, ACT_DIM]` f32.
pub const OUTPUT_NAME: &str = "logits";

/// Metadata keys of the policy files.
pub mod meta_keys {
    /// [`super::FORMAT_VERSION`].
    pub const FORMAT_VERSION: &str = "twinarm.format_version";
    /// `float` or `int8`.
    pub const KIND: &str = "twinarm.kind";
    /// `OBS_DIM` as a decimal.
    pub const OBS_DIM: &str = "twinarm.obs_dim";
    /// `ACT_DIM` as a decimal.
    pub const ACT_DIM: &str = "twinarm.act_dim";
    /// The curriculum it was trained on, if given.
    pub const CURRICULUM: &str = "twinarm.curriculum";
}

/// Small builders of the `tract_onnx::pb` messages.
mod pb_build {
    use tract_onnx::pb::{
        self, AttributeProto, NodeProto, StringStringEntryProto, TensorProto, TensorShapeProto, TypeProto,
        ValueInfoProto, tensor_proto::DataType, tensor_shape_proto, type_proto,
    };

    pub(super) fn node(op: &str, name: &str, inputs: &[&str], output: &str) -> NodeProto {
        NodeProto {
            op_type: op.to_string(),
            name: name.to_string(),
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.to_string()],
            ..NodeProto::default()
        }
    }

    pub(super) fn int_attr(name: &str, value: i64) -> AttributeProto {
        AttributeProto {
            name: name.to_string(),
            r#type: pb::attribute_proto::AttributeType::Int as i32,
            i: value,
            ..AttributeProto::default()
        }
    }

    pub(super) fn f32_tensor(name: &str, dims: &[usize], data: &[f32]) -> TensorProto {
        TensorProto {
            name: name.to_string(),
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: DataType::Float as i32,
            raw_data: data.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..TensorProto::default()
        }
    }

    pub(super) fn i8_tensor(name: &str, dims: &[usize], data: &[i8]) -> TensorProto {
        TensorProto {
            name: name.to_string(),
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: DataType::Int8 as i32,
            raw_data: data.iter().map(|&v| v as u8).collect(),
            ..TensorProto::default()
        }
    }

    pub(super) fn f32_value_info(name: &str, dims: &[usize]) -> ValueInfoProto {
        let dim = dims
            .iter()
            .map(|&d| tensor_shape_proto::Dimension {
                value: Some(tensor_shape_proto::dimension::Value::DimValue(d as i64)),
                ..Default::default()
            })
            .collect();
        ValueInfoProto {
            name: name.to_string(),
            r#type: Some(TypeProto {
                value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                    elem_type: DataType::Float as i32,
                    shape: Some(TensorShapeProto { dim }),
                })),
                ..TypeProto::default()
            }),
            ..ValueInfoProto::default()
        }
    }

    pub(super) fn meta(key: &str, value: &str) -> StringStringEntryProto {
        StringStringEntryProto {
            key: key.to_string(),
            value: value.to_string(),
        }
    }
}
