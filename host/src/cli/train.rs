//! `twinarm train`: PPO on the twin for one start mode, the curricula
//! chained (approach, then grab from approach's weights, then place from
//! grab's); writes per curriculum the float and int8 ONNX files, a CSV log,
//! a checkpoint and a model card into `--out`, and prints a JSON summary.

use std::path::PathBuf;

use serde::Serialize;

use crate::cli::{CmdError, Output};
use crate::env::{Curriculum, EnvConfig, StartMode};
use crate::input::InputError;
use crate::train::run::{self, CurriculumOutcome, RunSpec, TrainError};
use crate::train::{PpoConfig, plot};

/// Which curricula to train.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum CurriculumArg {
    /// Approach only.
    Approach,
    /// Grab only (from approach's checkpoint in --out, if there is one).
    Grab,
    /// Place only (from grab's checkpoint in --out, if there is one).
    Place,
    /// All three in order, each from the previous one's weights.
    All,
}

/// Arguments of `twinarm train`.
#[derive(Debug, clap::Args)]
pub(crate) struct TrainArgs {
    /// adaptive: episodes start where the IK path hands over; rl: from the home pose
    #[arg(long, value_enum)]
    start: StartMode,
    /// The curriculum (all: approach, grab, place chained)
    #[arg(long, value_enum, default_value_t = CurriculumArg::All)]
    curriculum: CurriculumArg,
    /// Environment steps per curriculum (default: the PPO settings' [steps] entry, else extra.max_steps)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    steps: Option<u64>,
    /// Output folder (refused if it holds this run's files, unless --resume)
    #[arg(long, value_name = "DIR", default_value = "train-out")]
    out: PathBuf,
    /// Carry on from the checkpoints in --out
    #[arg(long)]
    resume: bool,
    /// Seed (a run is deterministic for a seed and a thread count)
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// Threads (0: all cores)
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=256))]
    threads: u64,
    /// PPO settings (TOML; default assets/policy/ppo.toml)
    #[arg(long, value_name = "FILE")]
    ppo_config: Option<PathBuf>,
    /// Environment settings (TOML; default assets/policy/rewards.toml)
    #[arg(long, value_name = "FILE")]
    env_config: Option<PathBuf>,
    /// Held-out evaluation episodes per curriculum
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    eval_episodes: u32,
    /// Checkpoint every this many updates
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    checkpoint_every: u64,
    /// No progress bar
    #[arg(long)]
    quiet: bool,
}

#[derive(Serialize)]
struct TrainJson {
    out: PathBuf,
    curricula: Vec<CurriculumOutcome>,
}

fn refused(flag: &'static str, e: impl core::fmt::Display) -> CmdError {
    CmdError::from(InputError::new(flag, e.to_string()))
}

fn train_error(e: TrainError) -> CmdError {
    match e {
        TrainError::File { .. } => CmdError::Output(e.to_string()),
        other => refused("train", other),
    }
}

pub(crate) fn run(args: &TrainArgs) -> Result<Output, CmdError> {
    let ppo_path = args.ppo_config.clone().unwrap_or_else(PpoConfig::shipped_path);
    let ppo = PpoConfig::load(&ppo_path).map_err(|e| refused("--ppo-config", e))?;
    let env_path = args.env_config.clone().unwrap_or_else(EnvConfig::shipped_path);
    let env = EnvConfig::load(&env_path).map_err(|e| refused("--env-config", e))?;
    let curricula = match args.curriculum {
        CurriculumArg::Approach => vec![Curriculum::Approach],
        CurriculumArg::Grab => vec![Curriculum::Grab],
        CurriculumArg::Place => vec![Curriculum::Place],
        CurriculumArg::All => Curriculum::ALL.to_vec(),
    };
    let spec = RunSpec {
        start: args.start,
        curricula,
        steps: args.steps,
        out: args.out.clone(),
        seed: args.seed,
        threads: args.threads as usize,
        resume: args.resume,
        ppo,
        env,
        progress: !args.quiet,
        eval_episodes: args.eval_episodes,
        checkpoint_every: args.checkpoint_every,
        ppo_config: args.ppo_config.clone(),
        env_config: args.env_config.clone(),
    };
    let outcomes = run::run(&spec).map_err(train_error)?;
    plot::plot_dir(&args.out).map_err(train_error)?;
    Output::json(
        &TrainJson {
            out: args.out.clone(),
            curricula: outcomes,
        },
        0,
    )
}
