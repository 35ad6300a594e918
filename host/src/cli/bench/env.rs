//! `twinarm bench env`: training-environment steps per second, one thread and
//! all threads, with random actions (episodes end and auto-reset as in training).

use std::io::{self, Write};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use twinarm_shared::{PAPER_CELL, RobotModel};

use crate::cli::bench::two_decimals;
use crate::cli::{CmdError, Output};
use crate::env::{ACTION_SLOTS, Curriculum, EnvConfig, EnvError, EnvSpec, StartMode, TaskPool, VecEnv};
use crate::input::InputError;
use crate::sampling::SplitMix64;

/// Arguments of `twinarm bench env`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchEnvArgs {
    /// Environments stepped together
    #[arg(long, value_name = "N", default_value_t = 1024,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    envs: u64,
    /// Vector steps timed per run (each steps every environment once)
    #[arg(long, value_name = "S", default_value_t = 400,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    steps: u64,
    /// The curriculum
    #[arg(long, value_enum, default_value_t = Curriculum::Approach)]
    curriculum: Curriculum,
    /// The start mode
    #[arg(long, value_enum, default_value_t = StartMode::Adaptive)]
    start: StartMode,
    /// Seed of the episodes and the random actions
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
}

#[derive(Debug, Serialize)]
struct BenchEnvJson {
    envs: u64,
    steps_per_run: u64,
    curriculum: Curriculum,
    start: StartMode,
    tasks: usize,
    single_thread_steps_per_s: f64,
    all_threads: usize,
    all_threads_steps_per_s: f64,
    /// Episodes that ended during the all-threads run (each followed by a reset, included in the time).
    episodes_ended: u64,
    /// Share of those that ended in a collision.
    collision_share: f64,
}

fn bad(e: EnvError) -> CmdError {
    CmdError::from(InputError::new("bench env", e.to_string()))
}

/// Steps/s of `threads` threads, and (episodes ended, collisions).
fn measure(
    pool: &Arc<TaskPool>,
    spec: EnvSpec,
    args: &BenchEnvArgs,
    threads: usize,
    actions: &[Vec<u8>],
) -> Result<(f64, usize, u64, u64), CmdError> {
    let n = usize::try_from(args.envs).unwrap_or(usize::MAX);
    let mut v = VecEnv::new(Arc::clone(pool), spec, n, threads, args.seed);
    v.reset().map_err(bad)?;
    // warm up once through the action batches
    for a in actions {
        v.step(a).map_err(bad)?;
    }
    let (mut ended, mut hits) = (0u64, 0u64);
    let t = Instant::now();
    for k in 0..args.steps {
        v.step(&actions[k as usize % actions.len()]).map_err(bad)?;
        for i in v.infos() {
            if i.ending.is_some() {
                ended += 1;
                hits += u64::from(i.collided);
            }
        }
    }
    let s = t.elapsed().as_secs_f64();
    Ok(((args.steps * args.envs) as f64 / s.max(1e-9), v.threads(), ended, hits))
}

pub(crate) fn run(args: &BenchEnvArgs, model: &RobotModel) -> Result<Output, CmdError> {
    if cfg!(debug_assertions) {
        let _ = writeln!(
            io::stderr(),
            "twinarm: note: debug build; for timings run the release build"
        );
    }
    let config = EnvConfig::default();
    let pool = Arc::new(TaskPool::generate(model, &PAPER_CELL, &config.scenes).map_err(bad)?);
    let spec = EnvSpec {
        curriculum: args.curriculum,
        start: args.start,
        config,
    };
    // random actions, biased to "stay" so episodes last as they do early in
    // training; the gripper kept as the curriculum starts it (open, or closed on the cube)
    let gripper = u8::from(args.curriculum == Curriculum::Place);
    let mut rng = SplitMix64::new(args.seed);
    let n = usize::try_from(args.envs).unwrap_or(usize::MAX);
    let actions: Vec<Vec<u8>> = (0..16)
        .map(|_| {
            (0..n * ACTION_SLOTS)
                .map(|k| {
                    let r = rng.next_u64() % 4;
                    if k % ACTION_SLOTS == ACTION_SLOTS - 1 {
                        gripper
                    } else {
                        [0, 1, 1, 2][r as usize]
                    }
                })
                .collect()
        })
        .collect();
    let (single, _, _, _) = measure(&pool, spec, args, 1, &actions)?;
    let (all, threads, ended, hits) = measure(&pool, spec, args, 0, &actions)?;
    Output::json(
        &BenchEnvJson {
            envs: args.envs,
            steps_per_run: args.steps * args.envs,
            curriculum: args.curriculum,
            start: args.start,
            tasks: pool.tasks().len(),
            single_thread_steps_per_s: two_decimals(single),
            all_threads: threads,
            all_threads_steps_per_s: two_decimals(all),
            episodes_ended: ended,
            collision_share: if ended == 0 { 0.0 } else { hits as f64 / ended as f64 },
        },
        0,
    )
}
