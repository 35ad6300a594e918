//! `twinarm experiment`: the paper's protocol on the twin; prints the Fig. 9
//! table (Markdown), optionally writes every task's record as JSON.

use std::path::PathBuf;

use serde::Serialize;
use twinarm_shared::RobotModel;

use crate::atomic_write::write_atomic;
use crate::cli::{CmdError, Output};
use crate::experiment::protocol::Planner;
use crate::experiment::{self, ExperimentConfig, MethodName, Summary, TaskRecord};
use crate::input::InputError;
use crate::planner::AdaptiveMethod;
use crate::record::Recorder;
use crate::scene_cmd::CellArg;
use crate::scene_gen::SceneMode;

/// Arguments of `twinarm experiment`.
#[derive(Debug, clap::Args)]
pub(crate) struct ExperimentArgs {
    /// Planning method (ik: the paper's CCD baseline; adaptive: IK with the approach span repaired by the
    /// policy; rl is not available yet)
    #[arg(long, value_enum, default_value_t = MethodName::Ik)]
    method: MethodName,
    /// Number of groups of seven tasks
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    groups: u64,
    /// Group g uses scene seed S + g - 1 (the default 1 gives the standard groups)
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// paper: the paper's fixed obstacles; random-obstacles: obstacles placed at random
    #[arg(long, value_enum, default_value_t = SceneMode::Paper)]
    scenes: SceneMode,
    /// Write the per-task records and the summary as JSON to this file
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// The approach policy of the adaptive method (int8 ONNX or core blob; default policies/adaptive_approach.int8.onnx)
    #[arg(long, value_name = "FILE")]
    policy: Option<PathBuf>,
    /// Most repair rollouts per task (the first greedy, the rest sampled)
    #[arg(long, value_name = "N", default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=1000))]
    tries: u32,
    /// Scenes from the front camera's rendered image, placements measured in the rear camera's
    #[arg(long)]
    perception: bool,
    /// Write a recording of every task (scene, plan, trajectory, screening, figures) to this file
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    #[command(flatten)]
    cell: CellArg,
}

/// The shipped approach policy of the adaptive start.
fn shipped_policy() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/adaptive_approach.int8.onnx")
}

fn planner(args: &ExperimentArgs, model: &RobotModel, cell: &twinarm_shared::CellSpec) -> Result<Planner, CmdError> {
    let ik = || crate::planner::IkMethod::new(model, cell).map_err(|e| InputError::new("--robot", e.to_string()));
    match args.method {
        MethodName::Ik => Ok(Planner::Ik(Box::new(ik()?))),
        MethodName::Rl => Err(InputError::new(
            "--method",
            "rl (the policy from the home pose for the whole task) is not available yet; use ik or adaptive",
        )
        .into()),
        MethodName::Adaptive => {
            let path = args.policy.clone().unwrap_or_else(shipped_policy);
            let policy = crate::policy_cmd::load_int8(&path)?;
            let env = crate::env::EnvConfig::load(&crate::env::EnvConfig::shipped_path())
                .map_err(|e| InputError::new("--method", e.to_string()))?;
            let a = AdaptiveMethod::new(model, cell, policy, env, args.tries, args.seed)
                .map_err(|e| InputError::new("--robot", e.to_string()))?;
            Ok(Planner::Adaptive(Box::new(a)))
        }
    }
}

#[derive(Serialize)]
struct Report<'a> {
    config: &'a ExperimentConfig,
    summary: &'a Summary,
    tasks: &'a [TaskRecord],
}

pub(crate) fn run(args: &ExperimentArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let cell = args.cell.load().map_err(crate::scene_cmd::SceneCmdError::from)?;
    let config = ExperimentConfig {
        method: args.method,
        groups: args.groups,
        seed: args.seed,
        scenes: args.scenes,
    };
    let total = args.groups * u64::from(cell.cubes_per_group);
    // draws only on a terminal
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} tasks {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(format!("{:?}", args.method));
    let planner = planner(args, model, &cell)?;
    let perception = if args.perception {
        Some(experiment::perceived::CameraPerception::shipped(&cell).map_err(|e| InputError::new("--perception", e))?)
    } else {
        None
    };
    let mut recorder = match &args.record {
        Some(_) => {
            Some(Recorder::new("experiment", model, &cell).map_err(|e| InputError::new("--robot", e.to_string()))?)
        }
        None => None,
    };
    let ik = match &planner {
        Planner::Adaptive(a) => Some(a.ik()),
        Planner::Ik(_) => None,
    };
    let records = experiment::run_observed(
        model,
        &cell,
        &config,
        &planner,
        perception.as_ref(),
        |done, _| bar.set_position(done),
        |obs| {
            if let Some(r) = recorder.as_mut() {
                r.add_observed(args.method, &obs, ik);
            }
        },
    )
    .map_err(|e| InputError::new("--method", e.to_string()))?;
    bar.finish_and_clear();
    let summary = Summary::of(args.method, &records);
    if let (Some(path), Some(r)) = (&args.record, recorder.as_mut()) {
        r.set_summary(&summary);
        r.save(path).map_err(|e| CmdError::Output(e.to_string()))?;
    }
    if let Some(path) = &args.json {
        let report = Report {
            config: &config,
            summary: &summary,
            tasks: &records,
        };
        let mut text = serde_json::to_string_pretty(&report).map_err(|e| CmdError::Output(e.to_string()))?;
        text.push('\n');
        write_atomic(path, text.as_bytes()).map_err(|e| CmdError::Output(format!("{}: {e}", path.display())))?;
    }
    let mut out = experiment::table(core::slice::from_ref(&summary));
    if !summary.collisions_by_pair.is_empty() {
        out.push_str("\ncollisions by pair (moving / static):\n");
        for (pair, n) in &summary.collisions_by_pair {
            out.push_str(&format!("  {n:3}  {pair}\n"));
        }
    }
    let is_repair_failure = |f: &str| f.contains("repair") || f.contains("hand-over");
    let repair_failed = records
        .iter()
        .filter(|r| r.failure.as_deref().is_some_and(is_repair_failure))
        .count();
    let unseen = records
        .iter()
        .filter(|r| r.failure.as_deref().is_some_and(|f| f.contains("camera did not see")))
        .count();
    let failed = records.iter().filter(|r| r.failure.is_some()).count();
    let unplanned = failed - repair_failed - unseen;
    let _ = summary.unplanned;
    out.push_str(&format!(
        "\n{} tasks; {failed} not planned or not measured: {unplanned} out of reach, {repair_failed} without a \
         collision-free repair (not executed), {unseen} not seen by a camera; {} needed a tilted tool\n",
        summary.tasks, summary.tilted
    ));
    if args.method == MethodName::Adaptive {
        let repaired: Vec<_> = records
            .iter()
            .filter_map(|r| r.repair.as_ref())
            .filter(|r| r.needed)
            .collect();
        let tries: u32 = repaired.iter().map(|r| r.tries).sum();
        out.push_str(&format!(
            "repairs: {} tasks repaired by the policy ({} tries in all)\n",
            repaired.len(),
            tries
        ));
        let mut reasons: Vec<(String, usize)> = Vec::new();
        for r in records.iter() {
            if let Some(f) = r.failure.as_deref().filter(|f| is_repair_failure(f)) {
                let key = f.split(';').next().unwrap_or(f).to_string();
                match reasons.iter_mut().find(|(k, _)| *k == key) {
                    Some(e) => e.1 += 1,
                    None => reasons.push((key, 1)),
                }
            }
        }
        reasons.sort_by_key(|r| core::cmp::Reverse(r.1));
        for (k, n) in reasons {
            out.push_str(&format!("  {n:3}  {k}\n"));
        }
    }
    Ok(Output {
        json: out.trim_end().to_string(),
        exit_code: 0,
    })
}
