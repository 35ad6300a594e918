//! A policy file made ready to run, whatever its format: a float ONNX file
//! runs in tract, an int8 ONNX file or a core blob through the core's integer
//! pass (what the planners and the real-time core run).

use std::path::Path;

use twinarm_rt_core::policy::{BLOB_MAGIC, Int8Policy};

use super::{ImportError, LoadedPolicy, MAX_POLICY_FILE_BYTES, PolicyKind, load_bytes, to_core};

/// A policy file ready to run: tract for a float file, the core for int8.
pub enum PolicyRunner {
    /// A float ONNX file, run by tract.
    Float(Box<LoadedPolicy>),
    /// An int8 ONNX file or a core blob, run by the core's integer pass.
    Int8(Box<Int8Policy>),
}

/// Why a policy file is refused; the message names the file.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PolicyFileError(String);

/// Reads and checks the policy file at `path` (at most
/// [`MAX_POLICY_FILE_BYTES`]): a core blob, a float or an int8 ONNX file.
pub fn load_runner(path: &Path) -> Result<PolicyRunner, PolicyFileError> {
    let named = |e: &dyn core::fmt::Display| PolicyFileError(format!("{}: {e}", path.display()));
    let refused = |e: ImportError| PolicyFileError(e.to_string());
    let bytes = crate::bounded_read::read_max(path, MAX_POLICY_FILE_BYTES)
        .map_err(|e| PolicyFileError(format!("{}: cannot read: {e}", path.display())))?;
    if bytes.starts_with(&BLOB_MAGIC) {
        let core = Int8Policy::from_blob(&bytes).map_err(|e| named(&e))?;
        return Ok(PolicyRunner::Int8(Box::new(core)));
    }
    let file = load_bytes(&bytes, &path.display().to_string()).map_err(refused)?;
    match file.kind {
        PolicyKind::Float => Ok(PolicyRunner::Float(Box::new(file))),
        PolicyKind::Int8 => {
            let q = file.quantized().map_err(refused)?;
            let core = to_core(&q).map_err(|e| PolicyFileError(e.to_string()))?;
            Ok(PolicyRunner::Int8(core))
        }
    }
}

/// An int8 policy from a file (int8 ONNX or core blob) for the core's pass;
/// a float file is refused.
pub fn load_int8(path: &Path) -> Result<Box<Int8Policy>, PolicyFileError> {
    match load_runner(path)? {
        PolicyRunner::Int8(p) => Ok(p),
        PolicyRunner::Float(_) => Err(PolicyFileError(format!(
            "{}: a float file; the planner runs the int8 policy (the .int8.onnx file)",
            path.display()
        ))),
    }
}
