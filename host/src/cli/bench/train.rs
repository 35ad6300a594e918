//! `twinarm bench train`: the trainer's speed. One PPO minibatch (forward,
//! backward of policy and value networks, 512 rows) on one thread and on
//! all threads, and whole updates (collect `buffer_size` steps, then
//! `num_epoch` passes) as training steps per second.

use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use twinarm_shared::{ACT_DIM, HIDDEN, JAKA_ZU3, OBS_DIM, PAPER_CELL};

use crate::cli::{CmdError, Output};
use crate::env::{Curriculum, EnvConfig, EnvSpec, StartMode, TaskPool};
use crate::input::InputError;
use crate::stats::quantile;
use crate::train::net::init_mlp;
use crate::train::ppo::{LossSettings, Minibatch, Workspace, minibatch_grads};
use crate::train::{PpoConfig, TrainState, Trainer};

/// Arguments of `twinarm bench train`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchTrainArgs {
    /// Minibatches timed per thread count
    #[arg(long, value_name = "N", default_value_t = 60,
          value_parser = clap::value_parser!(u64).range(1..=100_000))]
    minibatches: u64,
    /// Whole PPO updates timed (each collects buffer_size steps)
    #[arg(long, value_name = "N", default_value_t = 3,
          value_parser = clap::value_parser!(u64).range(0..=1000))]
    updates: u64,
}

#[derive(Debug, Serialize)]
struct BenchTrainJson {
    batch_size: usize,
    minibatch_ms_1_thread_median: f64,
    threads: usize,
    minibatch_ms_all_threads_median: f64,
    avx2: bool,
    updates: u64,
    update_s_median: f64,
    collect_s_median: f64,
    learn_s_median: f64,
    training_steps_per_s: f64,
}

fn time_minibatches(threads: usize, n: u64, batch: usize) -> f64 {
    let actor = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, ACT_DIM], 0.01, 1);
    let critic = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, 1], 1.0, 2);
    let mb = Minibatch::random(batch, 3);
    let s = LossSettings {
        epsilon: 0.2,
        beta: 0.005,
        value_coef: 0.5,
        bc_coef: 0.0,
    };
    let mut ws: Vec<Workspace> = (0..threads).map(|_| Workspace::new(&actor, &critic)).collect();
    minibatch_grads(&actor, &critic, &mb, &s, &mut ws);
    let mut t: Vec<f64> = (0..n)
        .map(|_| {
            let t0 = Instant::now();
            minibatch_grads(&actor, &critic, &mb, &s, &mut ws);
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    quantile(&t, 0.5).unwrap_or(f64::NAN)
}

pub(crate) fn run(args: &BenchTrainArgs) -> Result<Output, CmdError> {
    let cfg = PpoConfig::default();
    let threads = std::thread::available_parallelism().map_or(1, core::num::NonZeroUsize::get);
    let one = time_minibatches(1, args.minibatches, cfg.ppo.batch_size);
    let all = time_minibatches(threads, args.minibatches, cfg.ppo.batch_size);
    let env = EnvConfig::default();
    let bad = |e: crate::env::EnvError| CmdError::from(InputError::new("bench train", e.to_string()));
    let pool = Arc::new(TaskPool::generate(&JAKA_ZU3, &PAPER_CELL, &env.scenes).map_err(bad)?);
    let spec = EnvSpec {
        curriculum: Curriculum::Approach,
        start: StartMode::Adaptive,
        config: env,
    };
    let max_steps = (args.updates.max(1) + 1) * cfg.ppo.buffer_size as u64;
    let state = TrainState::new(None, cfg.envs(), 1, crate::train::obs_norm::ObsNorm::identity());
    let mut trainer = Trainer::new(pool, spec, cfg, max_steps, 1, 0, state).map_err(bad)?;
    let (mut upd, mut col, mut learn) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..args.updates {
        let t0 = Instant::now();
        let u = trainer.update().map_err(bad)?;
        upd.push(t0.elapsed().as_secs_f64());
        col.push(f64::from(u.collect_s));
        learn.push(f64::from(u.learn_s));
    }
    for v in [&mut upd, &mut col, &mut learn] {
        v.sort_by(f64::total_cmp);
    }
    let med = |v: &[f64]| quantile(v, 0.5).unwrap_or(f64::NAN);
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let avx2 = false;
    Output::json(
        &BenchTrainJson {
            batch_size: cfg.ppo.batch_size,
            minibatch_ms_1_thread_median: one,
            threads,
            minibatch_ms_all_threads_median: all,
            avx2,
            updates: args.updates,
            update_s_median: med(&upd),
            collect_s_median: med(&col),
            learn_s_median: med(&learn),
            training_steps_per_s: cfg.ppo.buffer_size as f64 / med(&upd),
        },
        0,
    )
}
