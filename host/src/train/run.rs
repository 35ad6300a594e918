//! A training run: the curricula chained in the paper's order (each starts
//! from the previous one's weights), with a progress bar, a CSV log per
//! update, resumable checkpoints, and at the end of each curriculum the
//! float and int8 ONNX files, a held-out evaluation and a model card.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use twinarm_shared::{ACT_DIM, JAKA_ZU3, OBS_DIM, PAPER_CELL};

use super::config::PpoConfig;
use super::eval::{EvalReport, Pick, evaluate, evaluate_teacher, held_out_pool};
use super::obs_norm::ObsNorm;
use super::trainer::{TrainState, Trainer, UpdateStats};
use crate::atomic_write::write_atomic;
use crate::env::{Curriculum, EnvConfig, EnvError, EnvSpec, StartMode, TaskPool};
use crate::onnx::{self, ExportMeta, MlpWeights};

/// What to train.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// Start mode.
    pub start: StartMode,
    /// Curricula, in order (each carries on from the one before it, or from
    /// the previous curriculum's files in `out` when it is not listed).
    pub curricula: Vec<Curriculum>,
    /// Steps per curriculum (`None`: the config's `[steps]` entry or `extra.max_steps`).
    pub steps: Option<u64>,
    /// Output folder.
    pub out: PathBuf,
    /// Seed.
    pub seed: u64,
    /// Threads (0: all cores).
    pub threads: usize,
    /// Carry on from checkpoints in `out`.
    pub resume: bool,
    /// PPO settings.
    pub ppo: PpoConfig,
    /// Environment settings.
    pub env: EnvConfig,
    /// Show a progress bar.
    pub progress: bool,
    /// Held-out evaluation episodes per curriculum.
    pub eval_episodes: u32,
    /// Checkpoint every this many updates.
    pub checkpoint_every: u64,
    /// The PPO settings file given on the command line (`None`: the shipped
    /// default), named in the model cards.
    pub ppo_config: Option<PathBuf>,
    /// The environment settings file given (`None`: the shipped default).
    pub env_config: Option<PathBuf>,
}

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The environment refused.
    #[error("environment: {0}")]
    Env(#[from] EnvError),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Training would overwrite earlier results.
    #[error("{0} exists: pass --resume to carry on from it, or choose another --out")]
    WouldOverwrite(PathBuf),
    /// A checkpoint does not belong to this run.
    #[error("{path}: {message}")]
    BadCheckpoint {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The training diverged (a non-finite weight or loss).
    #[error("{0}: training diverged (non-finite loss or weights) at update {1}")]
    Diverged(String, u64),
}

fn file_err(path: &Path, e: impl core::fmt::Display) -> TrainError {
    TrainError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The format version of checkpoints.
pub const CHECKPOINT_VERSION: u32 = 1;

/// Mixed into the seed of the teacher rollout the observation statistics come from.
const NORM_SALT: u64 = 0x6E6F_726D_5F6F_6273;

/// A checkpoint file: where a curriculum's training stands.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// Start mode.
    pub start: StartMode,
    /// Curriculum.
    pub curriculum: Curriculum,
    /// Seed of the run.
    pub seed: u64,
    /// Threads of the run (determinism holds for a seed and a thread count).
    pub threads: usize,
    /// Step budget.
    pub max_steps: u64,
    /// Wall-clock seconds spent so far.
    pub wall_clock_s: f64,
    /// The budget was spent.
    pub finished: bool,
    /// Networks, optimisers, counters.
    pub state: TrainState,
}

/// What one curriculum gave.
#[derive(Clone, Debug, Serialize)]
pub struct CurriculumOutcome {
    /// Curriculum.
    pub curriculum: Curriculum,
    /// Start mode.
    pub start: StartMode,
    /// Steps trained.
    pub steps: u64,
    /// Updates.
    pub updates: u64,
    /// Wall-clock seconds of training (this machine).
    pub wall_clock_s: f64,
    /// The last update's figures.
    pub last_update: UpdateStats,
    /// Held-out evaluation of the scripted teacher (the cloning target).
    pub eval_teacher: EvalReport,
    /// Held-out evaluation of the float policy, greedy.
    pub eval_float_greedy: EvalReport,
    /// Held-out evaluation of the int8 policy (the core's integer pass), greedy.
    pub eval_int8_greedy: EvalReport,
    /// Held-out evaluation of the int8 policy, sampled.
    pub eval_int8_sample: EvalReport,
    /// The files written.
    pub files: OutcomeFiles,
}

/// The files of one curriculum.
#[derive(Clone, Debug, Serialize)]
pub struct OutcomeFiles {
    /// Float ONNX.
    pub float_onnx: PathBuf,
    /// Int8 ONNX.
    pub int8_onnx: PathBuf,
    /// Model card.
    pub card: PathBuf,
    /// CSV log.
    pub log: PathBuf,
    /// Checkpoint.
    pub checkpoint: PathBuf,
}

/// The file stem of a curriculum's files: `adaptive_approach` etc.
pub fn stem(start: StartMode, c: Curriculum) -> String {
    format!("{}_{}", start_name(start), curriculum_name(c))
}

/// `adaptive` or `rl`.
pub fn start_name(s: StartMode) -> &'static str {
    match s {
        StartMode::Adaptive => "adaptive",
        StartMode::Rl => "rl",
    }
}

/// `approach`, `grab` or `place`.
pub fn curriculum_name(c: Curriculum) -> &'static str {
    match c {
        Curriculum::Approach => "approach",
        Curriculum::Grab => "grab",
        Curriculum::Place => "place",
    }
}

/// The CSV log's header.
pub const CSV_HEADER: &str = "update,steps,episodes,mean_episode_reward,success_rate,collision_rate,policy_loss,value_loss,entropy,approx_kl,clip_fraction,learning_rate,bc_weight,bc_loss,steps_per_s,wall_clock_s";

fn csv_row(u: &UpdateStats, wall_s: f64) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{:e},{},{},{:.0},{:.2}",
        u.update,
        u.steps,
        u.episodes,
        u.mean_episode_reward,
        u.success_rate,
        u.collision_rate,
        u.policy_loss,
        u.value_loss,
        u.entropy,
        u.approx_kl,
        u.clip_fraction,
        u.learning_rate,
        u.bc_weight,
        u.bc_loss,
        u.steps_per_s,
        wall_s
    )
}

/// Largest checkpoint read, bytes (one of the shipped networks is well under 10 MiB).
const MAX_CHECKPOINT_BYTES: u64 = 256 << 20;

fn read_checkpoint(path: &Path) -> Result<Checkpoint, TrainError> {
    let text = crate::bounded_read::read_text_max(path, MAX_CHECKPOINT_BYTES)
        .map_err(|e| file_err(path, format!("cannot read: {e}")))?;
    let c: Checkpoint = serde_json::from_str(&text).map_err(|e| TrainError::BadCheckpoint {
        path: path.to_path_buf(),
        message: format!("not a twinarm checkpoint: {e}"),
    })?;
    if c.version != CHECKPOINT_VERSION {
        return Err(TrainError::BadCheckpoint {
            path: path.to_path_buf(),
            message: format!(
                "checkpoint version {}, this build reads {CHECKPOINT_VERSION}",
                c.version
            ),
        });
    }
    Ok(c)
}

fn write_checkpoint(path: &Path, c: &Checkpoint) -> Result<(), TrainError> {
    let text = serde_json::to_string(c).map_err(|e| file_err(path, e))?;
    write_atomic(path, text.as_bytes()).map_err(|e| file_err(path, format!("cannot write: {e}")))
}

/// Keeps the log's rows up to `updates` (a resumed run rewrites what came after its checkpoint).
fn trim_log(path: &Path, updates: u64) -> Result<(), TrainError> {
    let Ok(f) = File::open(path) else {
        return Ok(());
    };
    let mut kept = Vec::new();
    for line in BufReader::new(f).lines() {
        let line = line.map_err(|e| file_err(path, e))?;
        let n: Option<u64> = line.split(',').next().and_then(|v| v.parse().ok());
        if line == CSV_HEADER || n.is_some_and(|n| n <= updates) {
            kept.push(line);
        }
    }
    let mut text = kept.join("\n");
    text.push('\n');
    write_atomic(path, text.as_bytes()).map_err(|e| file_err(path, e))
}

/// Reads a log back: `(steps, mean episode reward)` per update.
pub fn read_log(path: &Path) -> Result<Vec<(u64, f32)>, TrainError> {
    let f = File::open(path).map_err(|e| file_err(path, format!("cannot read: {e}")))?;
    let mut out = Vec::new();
    for (i, line) in BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| file_err(path, e))?;
        if i == 0 {
            if line != CSV_HEADER {
                return Err(file_err(path, "not a twinarm training log (header differs)"));
            }
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        let steps = cols.get(1).and_then(|v| v.parse().ok());
        let reward = cols.get(3).and_then(|v| v.parse().ok());
        match (steps, reward) {
            (Some(s), Some(r)) => out.push((s, r)),
            _ => return Err(file_err(path, format!("line {}: not a log row", i + 1))),
        }
    }
    Ok(out)
}

fn finite(net: &MlpWeights) -> bool {
    net.layers.iter().all(|l| l.w.iter().chain(&l.b).all(|v| v.is_finite()))
}

/// Trains `spec.curricula` in order; returns what each gave.
pub fn run(spec: &RunSpec) -> Result<Vec<CurriculumOutcome>, TrainError> {
    std::fs::create_dir_all(&spec.out).map_err(|e| file_err(&spec.out, format!("cannot create: {e}")))?;
    let pool = Arc::new(TaskPool::generate(&JAKA_ZU3, &PAPER_CELL, &spec.env.scenes)?);
    let held_out = Arc::new(held_out_pool(10)?);
    let mut outcomes = Vec::new();
    let mut carried: Option<(MlpWeights, MlpWeights)> = None;
    for (k, &c) in spec.curricula.iter().enumerate() {
        if k == 0 {
            carried = previous_weights(spec, c)?;
        }
        let max_steps = spec.steps.unwrap_or_else(|| spec.ppo.max_steps_for(c));
        let outcome = train_one(spec, c, max_steps, &pool, &held_out, carried.take())?;
        carried = Some(outcome.1);
        outcomes.push(outcome.0);
    }
    Ok(outcomes)
}

/// The weights a curriculum starts from when the one before it is not in
/// this run: that one's checkpoint in `out`, if there is one.
fn previous_weights(spec: &RunSpec, c: Curriculum) -> Result<Option<(MlpWeights, MlpWeights)>, TrainError> {
    let prev = match c {
        Curriculum::Approach => return Ok(None),
        Curriculum::Grab => Curriculum::Approach,
        Curriculum::Place => Curriculum::Grab,
    };
    let path = spec.out.join(format!("{}.ckpt.json", stem(spec.start, prev)));
    if !path.exists() {
        return Ok(None);
    }
    let ck = read_checkpoint(&path)?;
    if !ck.finished {
        return Err(TrainError::BadCheckpoint {
            path,
            message: format!("{} is not finished: train it first", curriculum_name(prev)),
        });
    }
    Ok(Some((ck.state.actor, ck.state.critic)))
}

fn train_one(
    spec: &RunSpec,
    c: Curriculum,
    max_steps: u64,
    pool: &Arc<TaskPool>,
    held_out: &Arc<TaskPool>,
    init: Option<(MlpWeights, MlpWeights)>,
) -> Result<(CurriculumOutcome, (MlpWeights, MlpWeights)), TrainError> {
    let name = stem(spec.start, c);
    let files = OutcomeFiles {
        float_onnx: spec.out.join(format!("{name}.onnx")),
        int8_onnx: spec.out.join(format!("{name}.int8.onnx")),
        card: spec.out.join(format!("{name}.md")),
        log: spec.out.join(format!("{name}.csv")),
        checkpoint: spec.out.join(format!("{name}.ckpt.json")),
    };
    let envs = spec.ppo.envs();
    let seed = spec.seed ^ ((c as u64 + 1) << 40) ^ ((spec.start as u64 + 1) << 48);
    let env_spec = EnvSpec {
        curriculum: c,
        start: spec.start,
        config: spec.env,
    };
    let (state, mut wall_s) = if files.checkpoint.exists() {
        if !spec.resume {
            return Err(TrainError::WouldOverwrite(files.checkpoint.clone()));
        }
        let ck = read_checkpoint(&files.checkpoint)?;
        if ck.start != spec.start || ck.curriculum != c || ck.seed != spec.seed {
            return Err(TrainError::BadCheckpoint {
                path: files.checkpoint.clone(),
                message: format!(
                    "made for start {:?}, curriculum {:?}, seed {}; this run is {:?}, {:?}, seed {}",
                    ck.start, ck.curriculum, ck.seed, spec.start, c, spec.seed
                ),
            });
        }
        ck.state.validate(envs).map_err(|m| TrainError::BadCheckpoint {
            path: files.checkpoint.clone(),
            message: m,
        })?;
        trim_log(&files.log, ck.state.updates)?;
        (ck.state, ck.wall_clock_s)
    } else {
        let norm = if spec.ppo.extra.normalize_observations {
            ObsNorm::from_teacher(
                Arc::clone(pool),
                env_spec,
                envs,
                spec.ppo.ppo.time_horizon,
                spec.threads,
                seed ^ NORM_SALT,
            )?
        } else {
            ObsNorm::identity()
        };
        (TrainState::new(init, envs, seed, norm), 0.0)
    };
    let mut trainer = Trainer::new(
        Arc::clone(pool),
        env_spec,
        spec.ppo,
        max_steps,
        seed,
        spec.threads,
        state,
    )?;
    let fresh_log = !files.log.exists() || trainer.state.updates == 0;
    let mut log = OpenOptions::new()
        .create(true)
        .append(!fresh_log)
        .write(true)
        .truncate(fresh_log)
        .open(&files.log)
        .map_err(|e| file_err(&files.log, format!("cannot open: {e}")))?;
    if fresh_log {
        writeln!(log, "{CSV_HEADER}").map_err(|e| file_err(&files.log, e))?;
    }
    let bar = if spec.progress {
        indicatif::ProgressBar::new(max_steps)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix:>18} [{bar:30}] {pos}/{len} steps {elapsed} eta {eta} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(name.clone());
    bar.set_position(trainer.state.steps.min(max_steps));
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let start_steps = trainer.state.steps;
    let mut last_tenth = (start_steps.min(max_steps) * 10) / max_steps.max(1);
    let mut last = UpdateStats::default();
    let t0 = Instant::now();
    let base_wall = wall_s;
    while !trainer.finished() {
        let u = trainer.update()?;
        wall_s = base_wall + t0.elapsed().as_secs_f64();
        if !u.policy_loss.is_finite() || !finite(&trainer.state.actor) || !finite(&trainer.state.critic) {
            return Err(TrainError::Diverged(name, u.update));
        }
        writeln!(log, "{}", csv_row(&u, wall_s)).map_err(|e| file_err(&files.log, e))?;
        bar.set_position(u.steps.min(max_steps));
        // without a terminal: a line at each tenth of the curriculum's steps
        let tenth = (u.steps.min(max_steps) * 10) / max_steps.max(1);
        if spec.progress && !terminal && tenth > last_tenth {
            last_tenth = tenth;
            let elapsed_s = t0.elapsed().as_secs_f64();
            let done = u.steps.saturating_sub(start_steps).max(1) as f64;
            let left = max_steps.saturating_sub(u.steps) as f64;
            eprintln!(
                "train {name}: {}/{max_steps} steps, {:.0} s elapsed, about {:.0} s left, reward {:.1}, success {:.0} %",
                u.steps.min(max_steps),
                elapsed_s,
                elapsed_s / done * left,
                u.mean_episode_reward,
                u.success_rate * 100.0
            );
        }
        bar.set_message(format!(
            "reward {:.1} success {:.0}% {:.0} steps/s",
            u.mean_episode_reward,
            u.success_rate * 100.0,
            u.steps_per_s
        ));
        last = u;
        if u.update % spec.checkpoint_every.max(1) == 0 || trainer.finished() {
            write_checkpoint(
                &files.checkpoint,
                &Checkpoint {
                    version: CHECKPOINT_VERSION,
                    start: spec.start,
                    curriculum: c,
                    seed: spec.seed,
                    threads: spec.threads,
                    max_steps,
                    wall_clock_s: wall_s,
                    finished: trainer.finished(),
                    state: trainer.state.clone(),
                },
            )?;
        }
    }
    bar.finish_and_clear();
    if trainer.state.updates > 0 && last.update == 0 {
        // resumed a finished checkpoint: nothing trained now; last stays the default
    }
    let calibration = trainer.calibration_observations(4096);
    let meta = ExportMeta {
        curriculum: Some(curriculum_name(c).to_string()),
        doc: Some(format!(
            "twinarm PPO policy, curriculum {}, start {}, {} steps, seed {}",
            curriculum_name(c),
            start_name(spec.start),
            trainer.state.steps,
            spec.seed
        )),
    };
    let actor = trainer.state.policy();
    onnx::write_float_onnx(&files.float_onnx, &actor, &meta).map_err(|e| file_err(&files.float_onnx, e))?;
    let calib = if calibration.is_empty() {
        None
    } else {
        Some(calibration.as_slice())
    };
    let q = onnx::quantize(&actor, calib).map_err(|e| file_err(&files.int8_onnx, e))?;
    onnx::write_int8_onnx(&files.int8_onnx, &q, &meta).map_err(|e| file_err(&files.int8_onnx, e))?;
    let core = onnx::to_core(&q).map_err(|e| file_err(&files.int8_onnx, e))?;
    let threads = spec.threads.max(1);
    let episodes = spec.eval_episodes;
    let held_out_eval = |pick: Pick, logits_of: &(dyn Fn(&[f32; OBS_DIM]) -> [f32; ACT_DIM] + Sync)| {
        evaluate(
            Arc::clone(held_out),
            spec.env,
            c,
            spec.start,
            episodes,
            pick,
            1,
            threads,
            logits_of,
        )
    };
    let eval_teacher = evaluate_teacher(Arc::clone(held_out), spec.env, c, spec.start, episodes, 1, threads)?;
    let eval_float_greedy = held_out_eval(Pick::Greedy, &|o| actor.policy_logits(o))?;
    let eval_int8_greedy = held_out_eval(Pick::Greedy, &|o| core.forward(o))?;
    let eval_int8_sample = held_out_eval(Pick::Sample, &|o| core.forward(o))?;
    let outcome = CurriculumOutcome {
        curriculum: c,
        start: spec.start,
        steps: trainer.state.steps,
        updates: trainer.state.updates,
        wall_clock_s: wall_s,
        last_update: last,
        eval_teacher,
        eval_float_greedy,
        eval_int8_greedy,
        eval_int8_sample,
        files: files.clone(),
    };
    let card = super::card::model_card(spec, &outcome)?;
    write_atomic(&files.card, card.as_bytes()).map_err(|e| file_err(&files.card, e))?;
    Ok((outcome, (trainer.state.actor, trainer.state.critic)))
}
