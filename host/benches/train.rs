//! The trainer's hot paths: one PPO minibatch (512 rows, forward and
//! backward of the policy and value networks) on one and two threads, the
//! batched policy forward of a rollout step (160 environments), and one
//! call of the scripted teacher.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_host::env::{Curriculum, Env, EnvConfig, EnvSpec, StartMode, TaskPool, expert_action};
use twinarm_host::train::net::{self, Activations, init_mlp};
use twinarm_host::train::ppo::{LossSettings, Minibatch, Workspace, minibatch_grads};
use twinarm_shared::{ACT_DIM, HIDDEN, JAKA_ZU3, OBS_DIM, PAPER_CELL};

fn minibatch(c: &mut Criterion) {
    let actor = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, ACT_DIM], 0.01, 1);
    let critic = init_mlp(&[OBS_DIM, HIDDEN, HIDDEN, 1], 1.0, 2);
    let mb = Minibatch::random(512, 3);
    let s = LossSettings {
        epsilon: 0.2,
        beta: 0.005,
        value_coef: 0.5,
        bc_coef: 0.0,
    };
    let mut group = c.benchmark_group("train/minibatch_512");
    for threads in [1usize, 2] {
        let mut ws: Vec<Workspace> = (0..threads).map(|_| Workspace::new(&actor, &critic)).collect();
        group.bench_function(format!("{threads}_threads"), |b| {
            b.iter(|| minibatch_grads(&actor, &critic, black_box(&mb), &s, &mut ws))
        });
    }
    group.finish();
    let mut act = Activations::default();
    c.bench_function("train/policy_forward_160", |b| {
        b.iter(|| net::forward(&actor, black_box(&mb.obs[..160 * OBS_DIM]), 160, &mut act))
    });
}

fn teacher(c: &mut Criterion) {
    let config = EnvConfig::default();
    let scenes = twinarm_host::env::config::ScenesConfig {
        count: 2,
        first_seed: 1000,
        cluttered: 0,
    };
    let pool = Arc::new(TaskPool::generate(&JAKA_ZU3, &PAPER_CELL, &scenes).unwrap());
    let spec = EnvSpec {
        curriculum: Curriculum::Approach,
        start: StartMode::Adaptive,
        config,
    };
    let mut env = Env::new(pool, spec);
    env.reset(7).unwrap();
    c.bench_function("train/teacher_label", |b| b.iter(|| expert_action(black_box(&env))));
}

criterion_group!(benches, minibatch, teacher);
criterion_main!(benches);
