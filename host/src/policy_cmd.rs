//! `twinarm policy run`: the network's raw outputs for one observation, so
//! any ONNX runtime can be held against them. A float ONNX file runs in
//! tract; an int8 ONNX file (or a core blob) runs through the core's integer
//! pass, whose outputs are the dequantised logits.

use std::path::{Path, PathBuf};

use serde::Serialize;
use twinarm_rt_core::policy::{BLOB_MAGIC, Int8Policy};
use twinarm_shared::{ACT_DIM, OBS_DIM};

use crate::cli::{CmdError, Output};
use crate::input::{self, InputError};
use crate::onnx::{self, PolicyKind};

/// Policy commands.
#[derive(Debug, clap::Subcommand)]
pub(crate) enum PolicyCommand {
    /// Print the policy's raw outputs (logits) for one observation as {"outputs": [...]}
    Run(PolicyRunArgs),
}

/// Arguments of `twinarm policy run`.
#[derive(Debug, clap::Args)]
pub(crate) struct PolicyRunArgs {
    /// Policy file: float or int8 ONNX (as exported by twinarm), or a core blob
    #[arg(long, value_name = "FILE")]
    policy: PathBuf,
    /// The observation, OBS_DIM comma-separated numbers (layout: twinarm_shared::OBS_DIM)
    #[arg(long, value_name = "v1,...,vn", allow_hyphen_values = true)]
    obs: String,
}

#[derive(Debug, Serialize)]
struct RunJson {
    outputs: Vec<f32>,
}

/// The logits of `policy` (a file) for `obs`.
pub(crate) fn outputs(policy: &Path, obs: &[f32; OBS_DIM]) -> Result<[f32; ACT_DIM], InputError> {
    let refused = |e: onnx::ImportError| InputError::new("--policy", e.to_string());
    let bytes = std::fs::read(policy)
        .map_err(|e| InputError::new("--policy", format!("{}: cannot read: {e}", policy.display())))?;
    if bytes.starts_with(&BLOB_MAGIC) {
        let core = Int8Policy::from_blob(&bytes)
            .map_err(|e| InputError::new("--policy", format!("{}: {e}", policy.display())))?;
        return Ok(core.forward(obs));
    }
    let file = onnx::load_bytes(&bytes, &policy.display().to_string()).map_err(refused)?;
    match file.kind {
        PolicyKind::Float => file.run(obs).map_err(refused),
        PolicyKind::Int8 => {
            let q = file.quantized().map_err(refused)?;
            let core = onnx::to_core(&q).map_err(|e| InputError::new("--policy", e.to_string()))?;
            Ok(core.forward(obs))
        }
    }
}

pub(crate) fn run(cmd: &PolicyCommand) -> Result<Output, CmdError> {
    match cmd {
        PolicyCommand::Run(args) => {
            let obs = input::finite_list::<OBS_DIM>("--obs", &args.obs, "the observation")?;
            let logits = outputs(&args.policy, &obs)?;
            Output::json(
                &RunJson {
                    outputs: logits.to_vec(),
                },
                0,
            )
        }
    }
}
