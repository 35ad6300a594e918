//! `twinarm policy run`: the network's raw outputs for one observation, so
//! any ONNX runtime can be held against them. A float ONNX file runs in
//! tract; an int8 ONNX file (or a core blob) runs through the core's integer
//! pass, whose outputs are the dequantised logits.

use std::path::{Path, PathBuf};

use serde::Serialize;
use twinarm_shared::{ACT_DIM, OBS_DIM};

use crate::cli::{CmdError, Output};
use crate::env::{Curriculum, EnvConfig, StartMode};
use crate::input::{self, InputError};
use crate::onnx::{self, PolicyRunner as Runner};
use crate::train::eval::{EvalReport, Pick, evaluate, evaluate_teacher, held_out_pool};
use std::sync::Arc;

/// Policy commands.
#[derive(Debug, clap::Subcommand)]
pub(crate) enum PolicyCommand {
    /// Print the policy's raw outputs (logits) for one observation as {"outputs": [...]}
    Run(PolicyRunArgs),
    /// Success rate of a policy on held-out scenes (the standard groups), one curriculum
    Eval(PolicyEvalArgs),
    /// Measure model cards' held-out sections again from their files and rewrite them (--check: compare only)
    Card(super::policy_card::PolicyCardArgs),
}

/// Arguments of `twinarm policy eval`.
#[derive(Debug, clap::Args)]
pub(crate) struct PolicyEvalArgs {
    /// Policy file: float or int8 ONNX, or a core blob (int8 runs through the core's integer pass)
    #[arg(long, value_name = "FILE", required_unless_present = "teacher")]
    policy: Option<PathBuf>,
    /// Act with the scripted teacher (the trainer's cloning target) instead of a policy: the ceiling
    #[arg(long, conflicts_with_all = ["policy", "pick"])]
    teacher: bool,
    /// The curriculum to evaluate
    #[arg(long, value_enum)]
    curriculum: Curriculum,
    /// Start mode of the episodes
    #[arg(long, value_enum, default_value_t = StartMode::Adaptive)]
    start: StartMode,
    /// Episodes
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    episodes: u32,
    /// greedy: the most likely action; sample: seeded draws
    #[arg(long, value_enum, default_value_t = Pick::Greedy)]
    pick: Pick,
    /// Held-out standard groups 1..=G
    #[arg(long, value_name = "G", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    groups: u64,
    /// Seed of the episodes
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Environment settings (TOML; default assets/policy/rewards.toml)
    #[arg(long, value_name = "FILE")]
    env_config: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct EvalJson {
    #[serde(skip_serializing_if = "Option::is_none")]
    policy: Option<PathBuf>,
    kind: &'static str,
    curriculum: Curriculum,
    start: StartMode,
    /// How the policy's actions were picked (absent for the teacher).
    #[serde(skip_serializing_if = "Option::is_none")]
    pick: Option<Pick>,
    report: EvalReport,
}

fn load_runner(policy: &Path) -> Result<Runner, InputError> {
    onnx::load_runner(policy).map_err(|e| InputError::new("--policy", e.to_string()))
}

fn eval(args: &PolicyEvalArgs) -> Result<Output, CmdError> {
    let runner = match &args.policy {
        Some(p) if !args.teacher => Some(load_runner(p)?),
        _ => None,
    };
    let env_path = args.env_config.clone().unwrap_or_else(EnvConfig::shipped_path);
    let config = EnvConfig::load(&env_path).map_err(|e| InputError::new("--env-config", e.to_string()))?;
    let bad = |e: crate::env::EnvError| InputError::new("policy eval", e.to_string());
    let pool = Arc::new(held_out_pool(args.groups).map_err(bad)?);
    let threads = std::thread::available_parallelism().map_or(1, core::num::NonZeroUsize::get);
    let run = |logits_of: &(dyn Fn(&[f32; OBS_DIM]) -> [f32; ACT_DIM] + Sync)| {
        let (c, s) = (args.curriculum, args.start);
        evaluate(
            Arc::clone(&pool),
            config,
            c,
            s,
            args.episodes,
            args.pick,
            args.seed,
            threads,
            logits_of,
        )
        .map_err(bad)
    };
    let (kind, report) = match &runner {
        None => (
            "teacher",
            evaluate_teacher(
                Arc::clone(&pool),
                config,
                args.curriculum,
                args.start,
                args.episodes,
                args.seed,
                threads,
            )
            .map_err(bad)?,
        ),
        Some(Runner::Float(p)) => {
            // tract plans are not Sync: the file's f32 weights run in the reference pass
            // on every thread, first held against tract on one observation
            let w = p.weights().map_err(|e| InputError::new("--policy", e.to_string()))?;
            let probe = [0.1; OBS_DIM];
            let tract = p.run(&probe).map_err(|e| InputError::new("--policy", e.to_string()))?;
            if tract
                .iter()
                .zip(w.policy_logits(&probe))
                .any(|(a, b)| (a - b).abs() > 1e-4)
            {
                return Err(InputError::new("--policy", "its weights and tract's run disagree").into());
            }
            ("float", run(&|o| w.policy_logits(o))?)
        }
        Some(Runner::Int8(core)) => ("int8", run(&|o| core.forward(o))?),
    };
    Output::json(
        &EvalJson {
            policy: args.policy.clone(),
            kind,
            curriculum: args.curriculum,
            start: args.start,
            pick: (!args.teacher).then_some(args.pick),
            report,
        },
        0,
    )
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
    let logits = match load_runner(policy)? {
        Runner::Int8(core) => core.forward(obs),
        Runner::Float(file) => file.run(obs).map_err(|e| InputError::new("--policy", e.to_string()))?,
    };
    onnx::finite_logits(&policy.display().to_string(), &logits)
        .map_err(|e| InputError::new("--policy", e.to_string()))?;
    Ok(logits)
}

pub(crate) fn run(cmd: &PolicyCommand) -> Result<Output, CmdError> {
    match cmd {
        PolicyCommand::Eval(args) => eval(args),
        PolicyCommand::Card(args) => super::policy_card::run(args),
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
