//! The float policy as an ONNX file: `MatMul + Add (+ Relu)` per layer,
//! opset 17, input `obs [1, OBS_DIM]`, output `logits [1, ACT_DIM]`.

use std::path::{Path, PathBuf};

use prost::Message;
use tract_onnx::pb::{GraphProto, ModelProto, OperatorSetIdProto, StringStringEntryProto};
use twinarm_shared::{ACT_DIM, OBS_DIM};

use super::mlp::{MlpError, MlpWeights};
use super::pb_build::{f32_tensor, f32_value_info, meta, node};
use super::{FORMAT_VERSION, INPUT_NAME, IR_VERSION, OPSET, OUTPUT_NAME, meta_keys};
use crate::atomic_write;

/// What the exporter writes besides the weights.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ExportMeta {
    /// The curriculum the policy was trained on (`approach`, `grab`, `place`), if known.
    pub curriculum: Option<String>,
    /// A free-text description, stored as the model's `doc_string`.
    pub doc: Option<String>,
}

/// The model-level fields both files share: IR version, opset, producer, metadata.
pub(super) fn model_shell(graph: GraphProto, kind: &str, m: &ExportMeta) -> ModelProto {
    let mut metadata_props: Vec<StringStringEntryProto> = vec![
        meta(meta_keys::FORMAT_VERSION, FORMAT_VERSION),
        meta(meta_keys::KIND, kind),
        meta(meta_keys::OBS_DIM, &OBS_DIM.to_string()),
        meta(meta_keys::ACT_DIM, &ACT_DIM.to_string()),
    ];
    if let Some(c) = &m.curriculum {
        metadata_props.push(meta(meta_keys::CURRICULUM, c));
    }
    ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        producer_name: "twinarm".to_string(),
        producer_version: env!("CARGO_PKG_VERSION").to_string(),
        doc_string: m.doc.clone().unwrap_or_default(),
        graph: Some(graph),
        metadata_props,
        ..ModelProto::default()
    }
}

/// The float ONNX model of `w` (which must have the policy's shape).
pub fn float_onnx_model(w: &MlpWeights, m: &ExportMeta) -> Result<ModelProto, MlpError> {
    w.validate_policy()?;
    let mut g = GraphProto {
        name: "twinarm_policy".to_string(),
        input: vec![f32_value_info(INPUT_NAME, &[1, OBS_DIM])],
        output: vec![f32_value_info(OUTPUT_NAME, &[1, ACT_DIM])],
        ..GraphProto::default()
    };
    let last = w.layers.len() - 1;
    let mut x = INPUT_NAME.to_string();
    for (k, l) in w.layers.iter().enumerate() {
        // MatMul takes [in, out]: the transpose of the row-major [out, in]
        let mut wt = vec![0.0_f32; l.in_dim * l.out_dim];
        for j in 0..l.out_dim {
            for i in 0..l.in_dim {
                wt[i * l.out_dim + j] = l.w[j * l.in_dim + i];
            }
        }
        let (wn, bn) = (format!("l{k}.weight"), format!("l{k}.bias"));
        g.initializer.push(f32_tensor(&wn, &[l.in_dim, l.out_dim], &wt));
        g.initializer.push(f32_tensor(&bn, &[l.out_dim], &l.b));
        let (mm, add) = (format!("l{k}.matmul"), format!("l{k}.add"));
        g.node.push(node("MatMul", &mm, &[&x, &wn], &mm));
        if k == last {
            g.node.push(node("Add", &add, &[&mm, &bn], OUTPUT_NAME));
        } else {
            let relu = format!("l{k}.relu");
            g.node.push(node("Add", &add, &[&mm, &bn], &add));
            g.node.push(node("Relu", &relu, &[&add], &relu));
            x = relu;
        }
    }
    Ok(model_shell(g, "float", m))
}

/// The float ONNX file's bytes.
pub fn float_onnx_bytes(w: &MlpWeights, m: &ExportMeta) -> Result<Vec<u8>, MlpError> {
    Ok(float_onnx_model(w, m)?.encode_to_vec())
}

/// Why a policy file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The float network is refused.
    #[error(transparent)]
    Mlp(#[from] MlpError),
    /// The quantised network is refused.
    #[error(transparent)]
    Quantize(#[from] super::QuantizeError),
    /// The file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Writes `bytes` to `path` atomically.
pub(super) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ExportError> {
    atomic_write::write_atomic(path, bytes).map_err(|source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes the float ONNX file atomically.
pub fn write_float_onnx(path: &Path, w: &MlpWeights, m: &ExportMeta) -> Result<(), ExportError> {
    write_file(path, &float_onnx_bytes(w, m)?)
}
