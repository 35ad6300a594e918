//! Held-out evaluation of a policy: episodes of one curriculum and start
//! mode on scenes the trainer never saw (the standard experiment groups),
//! greedy or sampled, counted by how they ended.

use std::sync::Arc;

use serde::Serialize;
use twinarm_shared::{ACT_DIM, OBS_DIM};

use super::heads;
use crate::env::{
    ACTION_SLOTS, Curriculum, Ending, Env, EnvConfig, EnvError, EnvSpec, StartMode, TaskPool, episode_seed,
    expert_action,
};
use crate::sampling::SplitMix64;
use crate::scene_gen;

/// How actions are picked from the logits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pick {
    /// The most likely choice per head (deployment).
    Greedy,
    /// A seeded draw per head (as in training and in repair tries).
    Sample,
}

/// Counts of how held-out episodes ended.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EvalReport {
    /// Episodes run.
    pub episodes: u32,
    /// Reached the curriculum's goal.
    pub success: u32,
    /// Ended in a collision.
    pub collision: u32,
    /// Tried to leave the joint limits.
    pub joint_limit: u32,
    /// Opened the gripper while holding the cube.
    pub dropped: u32,
    /// Ran out of steps.
    pub timeout: u32,
    /// Place only: ended holding the cube, collision-free, within 5 cm of the place.
    pub within_5cm: u32,
    /// `success / episodes`.
    pub success_rate: f64,
    /// `within_5cm / episodes` (place).
    pub within_5cm_rate: f64,
    /// Mean steps per episode.
    pub mean_steps: f64,
    /// Median D_gt (catch centre to cube centre) at the episode's end, metres.
    pub median_final_d_gt_m: f64,
    /// Median O_gt at the episode's end, degrees.
    pub median_final_o_gt_deg: f64,
    /// Median D_tp (held cube to place) at the episode's end, metres.
    pub median_final_d_tp_m: f64,
    /// Collisions by pair (`moving body / static body`), most first.
    pub collision_pairs: Vec<(String, u32)>,
}

/// One thread's counts, steps, and final (D_gt m, O_gt deg, D_tp m) per episode.
type ThreadResult = (EvalReport, u64, Vec<[f64; 3]>);

/// The held-out scenes: the standard experiment groups `1..=groups`.
pub fn held_out_pool(groups: u64) -> Result<TaskPool, EnvError> {
    let cell = twinarm_shared::PAPER_CELL;
    let scenes = (1..=groups)
        .map(|g| scene_gen::standard_group(&cell, g))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| EnvError::Scenes(e.to_string()))?;
    TaskPool::from_scenes(&twinarm_shared::JAKA_ZU3, &cell, &scenes)
}

/// Runs `episodes` episodes of `curriculum` from `start` on `pool` with the
/// policy `logits_of` (observation -> logits), on `threads` threads. Episode
/// `i` is seeded from `(seed, i)`, so a run repeats exactly.
#[allow(clippy::too_many_arguments)]
pub fn evaluate<F>(
    pool: Arc<TaskPool>,
    config: EnvConfig,
    curriculum: Curriculum,
    start: StartMode,
    episodes: u32,
    pick: Pick,
    seed: u64,
    threads: usize,
    logits_of: F,
) -> Result<EvalReport, EnvError>
where
    F: Fn(&[f32; OBS_DIM]) -> [f32; ACT_DIM] + Sync,
{
    let act = |_: &Env, obs: &[f32; OBS_DIM], rng: &mut SplitMix64, a: &mut [u8; ACTION_SLOTS]| {
        let z = logits_of(obs);
        match pick {
            Pick::Greedy => heads::greedy(&z, a),
            Pick::Sample => heads::sample(&z, rng, a),
        }
    };
    evaluate_with(pool, config, curriculum, start, episodes, seed, threads, act)
}

/// As [`evaluate`], acting with the scripted teacher ([`expert_action`], the
/// trainer's cloning target) instead of a policy: the ceiling cloning can reach.
pub fn evaluate_teacher(
    pool: Arc<TaskPool>,
    config: EnvConfig,
    curriculum: Curriculum,
    start: StartMode,
    episodes: u32,
    seed: u64,
    threads: usize,
) -> Result<EvalReport, EnvError> {
    let act = |env: &Env, _: &[f32; OBS_DIM], _: &mut SplitMix64, a: &mut [u8; ACTION_SLOTS]| {
        *a = expert_action(env);
    };
    evaluate_with(pool, config, curriculum, start, episodes, seed, threads, act)
}

/// The episodes of [`evaluate`], each step's action from `act` (the
/// environment, its observation, the episode's sampler).
#[allow(clippy::too_many_arguments)]
fn evaluate_with<A>(
    pool: Arc<TaskPool>,
    config: EnvConfig,
    curriculum: Curriculum,
    start: StartMode,
    episodes: u32,
    seed: u64,
    threads: usize,
    act: A,
) -> Result<EvalReport, EnvError>
where
    A: Fn(&Env, &[f32; OBS_DIM], &mut SplitMix64, &mut [u8; ACTION_SLOTS]) + Sync,
{
    let spec = EnvSpec {
        curriculum,
        start,
        config,
    };
    let threads = threads.max(1);
    let f = &act;
    let per_thread: Vec<Result<ThreadResult, EnvError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let pool = Arc::clone(&pool);
                s.spawn(move || -> Result<ThreadResult, EnvError> {
                    let mut env = Env::new(pool, spec);
                    let mut rep = EvalReport::default();
                    let mut steps = 0u64;
                    let mut finals = Vec::new();
                    for i in (t..episodes as usize).step_by(threads) {
                        let mut obs = env.reset(episode_seed(seed, i, 0))?;
                        let mut rng = SplitMix64::new(seed ^ (i as u64).wrapping_mul(0xD134_2543_DE82_EF95));
                        let mut a = [0u8; ACTION_SLOTS];
                        loop {
                            f(&env, &obs, &mut rng, &mut a);
                            let st = env.step(&a)?;
                            obs = st.obs;
                            if st.done {
                                rep.episodes += 1;
                                steps += u64::from(st.info.steps);
                                finals.push([
                                    f64::from(st.info.d_gt_m),
                                    f64::from(st.info.o_gt_rad).to_degrees(),
                                    f64::from(st.info.d_tp_m),
                                ]);
                                match st.info.ending {
                                    Some(Ending::Success) => rep.success += 1,
                                    Some(Ending::Collision) => {
                                        rep.collision += 1;
                                        if let Some((a, b)) = st.info.contact {
                                            let pair = format!("{a} / {b}");
                                            match rep.collision_pairs.iter_mut().find(|(p, _)| *p == pair) {
                                                Some(e) => e.1 += 1,
                                                None => rep.collision_pairs.push((pair, 1)),
                                            }
                                        }
                                    }
                                    Some(Ending::JointLimit) => rep.joint_limit += 1,
                                    Some(Ending::Dropped) => rep.dropped += 1,
                                    Some(Ending::Timeout) | None => rep.timeout += 1,
                                }
                                let kept = st.info.holding && !st.info.collided;
                                if curriculum == Curriculum::Place && kept && st.info.d_tp_m < 0.05 {
                                    rep.within_5cm += 1;
                                }
                                break;
                            }
                        }
                    }
                    Ok((rep, steps, finals))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or(Err(EnvError::Scenes("an evaluation thread panicked".into())))
            })
            .collect()
    });
    let mut total = EvalReport::default();
    let mut steps = 0u64;
    let mut finals: Vec<[f64; 3]> = Vec::new();
    for r in per_thread {
        let (rep, s, f) = r?;
        finals.extend(f);
        total.episodes += rep.episodes;
        total.success += rep.success;
        total.collision += rep.collision;
        total.joint_limit += rep.joint_limit;
        total.dropped += rep.dropped;
        total.timeout += rep.timeout;
        total.within_5cm += rep.within_5cm;
        for (pair, k) in rep.collision_pairs {
            match total.collision_pairs.iter_mut().find(|(p, _)| *p == pair) {
                Some(e) => e.1 += k,
                None => total.collision_pairs.push((pair, k)),
            }
        }
        steps += s;
    }
    let n = f64::from(total.episodes.max(1));
    total.success_rate = f64::from(total.success) / n;
    total.within_5cm_rate = f64::from(total.within_5cm) / n;
    total.mean_steps = steps as f64 / n;
    total
        .collision_pairs
        .sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    let median = |k: usize| {
        let mut v: Vec<f64> = finals.iter().map(|f| f[k]).collect();
        v.sort_by(f64::total_cmp);
        crate::stats::quantile(&v, 0.5).unwrap_or(f64::NAN)
    };
    total.median_final_d_gt_m = median(0);
    total.median_final_o_gt_deg = median(1);
    total.median_final_d_tp_m = median(2);
    Ok(total)
}
