//! The planner of a method, built with its policies and the shipped
//! environment settings: the one factory behind `experiment`, `plan`, `run`
//! and the page.

use std::path::{Path, PathBuf};

use twinarm_shared::{CellSpec, RobotModel};

use super::protocol::MethodName;
use crate::env::EnvConfig;
use crate::methods::{AdaptiveMethod, RlMethod};
use crate::onnx::{self, PolicyFileError};
use crate::planner::PlanMethod;
use crate::planner::{IkGraspsMethod, IkMethod};

/// The shipped policy file `name` (in `policies/`).
pub fn shipped_policy(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies").join(name)
}

/// The shipped approach policy of the adaptive start.
pub fn shipped_adaptive_policy() -> PathBuf {
    shipped_policy("adaptive_approach.int8.onnx")
}

/// A shipped policy of the rl start (`policies/rl_{curriculum}.int8.onnx`).
pub fn shipped_rl_policy(curriculum: &str) -> PathBuf {
    shipped_policy(&format!("rl_{curriculum}.int8.onnx"))
}

/// Why a method's planner cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum PlannerSetupError {
    /// A policy file is refused (the message names it).
    #[error(transparent)]
    Policy(#[from] PolicyFileError),
    /// The shipped environment settings are refused.
    #[error("{0}")]
    Env(String),
    /// The robot model or cell does not suit the method.
    #[error("{0}")]
    Model(String),
}

fn shipped_env() -> Result<EnvConfig, PlannerSetupError> {
    EnvConfig::load(&EnvConfig::shipped_path()).map_err(|e| PlannerSetupError::Env(e.to_string()))
}

/// The adaptive method with the int8 approach policy at `policy`, up to
/// `tries` policy rollouts a task, seeded by `seed`.
pub fn adaptive(
    model: &RobotModel,
    cell: &CellSpec,
    policy: &Path,
    tries: u32,
    seed: u64,
) -> Result<AdaptiveMethod, PlannerSetupError> {
    let policy = onnx::load_int8(policy)?;
    AdaptiveMethod::new(model, cell, policy, shipped_env()?, tries, seed)
        .map_err(|e| PlannerSetupError::Model(e.to_string()))
}

/// The pure-RL method with the shipped approach, grab and place policies of
/// the rl start.
pub fn rl(model: &RobotModel, cell: &CellSpec, tries: u32, seed: u64) -> Result<RlMethod, PlannerSetupError> {
    let load = |c: &str| onnx::load_int8(&shipped_rl_policy(c));
    let policies = [load("approach")?, load("grab")?, load("place")?];
    RlMethod::new(model, cell, policies, shipped_env()?, tries, seed)
        .map_err(|e| PlannerSetupError::Model(e.to_string()))
}

/// The planner of `method` with the shipped policies (`policy`, when given,
/// in place of the adaptive method's approach policy), up to `tries` policy
/// rollouts a task, seeded by `seed`.
pub fn build(
    method: MethodName,
    policy: Option<&Path>,
    tries: u32,
    seed: u64,
    model: &RobotModel,
    cell: &CellSpec,
) -> Result<Box<dyn PlanMethod>, PlannerSetupError> {
    match method {
        MethodName::Ik => Ok(Box::new(
            IkMethod::new(model, cell).map_err(|e| PlannerSetupError::Model(e.to_string()))?,
        )),
        MethodName::IkGrasps => Ok(Box::new(IkGraspsMethod::new(
            IkMethod::new(model, cell).map_err(|e| PlannerSetupError::Model(e.to_string()))?,
        ))),
        MethodName::Rl => Ok(Box::new(rl(model, cell, tries, seed)?)),
        MethodName::Adaptive => {
            let path = policy.map_or_else(shipped_adaptive_policy, Path::to_path_buf);
            Ok(Box::new(adaptive(model, cell, &path, tries, seed)?))
        }
    }
}

#[cfg(test)]
mod tests {
    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    use super::*;

    #[test]
    fn every_method_builds_with_the_shipped_policies() {
        for method in [
            MethodName::Ik,
            MethodName::IkGrasps,
            MethodName::Rl,
            MethodName::Adaptive,
        ] {
            let planner = build(method, None, 4, 1, &JAKA_ZU3, &PAPER_CELL);
            assert!(planner.is_ok(), "{method:?}: {:?}", planner.err());
            assert_eq!(planner.map(|p| p.name()).ok(), Some(method));
        }
    }

    #[test]
    fn a_missing_policy_is_refused_naming_the_file() {
        let missing = Path::new("/nonexistent/approach.int8.onnx");
        let err = build(MethodName::Adaptive, Some(missing), 4, 1, &JAKA_ZU3, &PAPER_CELL).unwrap_err();
        assert!(matches!(err, PlannerSetupError::Policy(_)), "{err:?}");
        assert!(err.to_string().contains("/nonexistent/approach.int8.onnx"), "{err}");
    }
}
