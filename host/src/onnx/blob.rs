//! The blob the core loads, made from an int8 ONNX file (see
//! [`twinarm_rt_core::policy`] for its layout).

use std::path::Path;

use twinarm_rt_core::policy::{BLOB_MAX_BYTES, Int8Policy};

use super::import::{ImportError, PolicyKind, load_file};
use super::quantize::{QuantizedMlp, to_core};

/// The blob of `q`.
pub fn blob_bytes(q: &QuantizedMlp) -> Result<Vec<u8>, super::QuantizeError> {
    let core = to_core(q)?;
    let mut buf = vec![0_u8; BLOB_MAX_BYTES];
    let n = core
        .encode(&mut buf)
        .map_err(|e| super::QuantizeError::Shape(e.to_string()))?;
    buf.truncate(n);
    Ok(buf)
}

/// The blob of an int8 ONNX file (checked by tract first).
pub fn blob_from_onnx_file(path: &Path) -> Result<Vec<u8>, ImportError> {
    let policy = load_file(path)?;
    if policy.kind != PolicyKind::Int8 {
        return Err(ImportError {
            file: policy.file,
            problem: "a float policy: quantise it first (the core runs int8 files only)".to_string(),
        });
    }
    let q = policy.quantized()?;
    blob_bytes(&q).map_err(|e| ImportError {
        file: path.display().to_string(),
        problem: e.to_string(),
    })
}

/// Reads and decodes a blob file into the core's network.
pub fn read_blob_file(path: &Path) -> Result<Box<Int8Policy>, ImportError> {
    let err = |problem: String| ImportError {
        file: path.display().to_string(),
        problem,
    };
    let bytes =
        crate::bounded_read::read_max(path, BLOB_MAX_BYTES as u64).map_err(|e| err(format!("cannot read: {e}")))?;
    let mut p = Box::new(Int8Policy::ZERO);
    p.decode_into(&bytes).map_err(|e| err(e.to_string()))?;
    Ok(p)
}
