//! `twinarm experiment`: the paper's protocol on the twin; prints the Fig. 9
//! table (Markdown), optionally writes every task's record as JSON.

use std::path::PathBuf;

use serde::Serialize;
use twinarm_shared::RobotModel;

use crate::atomic_write::write_atomic;
use crate::cli::{CmdError, Output};
use crate::experiment::report::{self, MethodRun};
use crate::experiment::{self, ExperimentConfig, FailureKind, MethodName, Summary, TaskRecord};
use crate::input::InputError;
use crate::planner::PlanMethod;

use crate::cli::cell_arg::CellArg;
use crate::record::{Recorder, default_path};
use crate::scene_gen::SceneMode;

/// Arguments of `twinarm experiment`.
#[derive(Debug, clap::Args)]
pub(crate) struct ExperimentArgs {
    /// Planning method (ik: the paper's CCD baseline; ik-grasps: IK with the cube's other grasps, no policy (the
    /// ablation); adaptive: IK with the colliding approach span repaired by the policy; rl: the policies alone
    /// from the home pose; all: the four on the same scenes)
    #[arg(long, value_enum, default_value_t = MethodChoice::Ik)]
    method: MethodChoice,
    /// Write a report (Markdown, the Fig. 9 bars, per repaired task the IK path against the repaired one seen
    /// from above and from the side, and the JSON records) into this folder
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// Number of groups of seven tasks
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    groups: u64,
    /// Group g uses scene seed S + g - 1 (the default 1 gives the standard groups)
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
    /// paper: the paper's fixed obstacles; random-obstacles: obstacles placed at random; cluttered: 3-6 obstacles
    /// of varied sizes, cubes beside them, the place area partly obstructed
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
    /// Error models for the cube pose, the grasp and the robot (none: the twin's truth; realistic: see
    /// host/src/experiment/noise.rs), so placing accuracy reads against the paper's physical cell
    #[arg(long, value_enum, default_value_t = NoiseChoice::None, conflicts_with = "perception")]
    noise: NoiseChoice,
    /// Write the recording of every task (scene, plan, trajectory, screening, figures) to this file (default:
    /// DIR/recording.json with --report, else a new file in ./recordings/)
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Write no recording (unless --record or --report names where)
    #[arg(long, conflicts_with = "record")]
    no_record: bool,
    #[command(flatten)]
    cell: CellArg,
}

/// `--method`: one of the paper's methods or the ablation, or all four.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum MethodChoice {
    /// CCD inverse kinematics through the task's waypoints (the paper's baseline)
    Ik,
    /// IK with the cube's other grasps, no policy (the ablation)
    IkGrasps,
    /// The PPO policies from the home pose (the paper's pure-RL method)
    Rl,
    /// IK first, the colliding span re-planned by the policy (the paper's method)
    Adaptive,
    /// The four methods on the same scenes
    All,
}

impl MethodChoice {
    fn methods(self) -> Vec<MethodName> {
        match self {
            Self::Ik => vec![MethodName::Ik],
            Self::IkGrasps => vec![MethodName::IkGrasps],
            Self::Rl => vec![MethodName::Rl],
            Self::Adaptive => vec![MethodName::Adaptive],
            Self::All => vec![
                MethodName::Ik,
                MethodName::IkGrasps,
                MethodName::Adaptive,
                MethodName::Rl,
            ],
        }
    }
}

/// `--noise`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum NoiseChoice {
    /// No error: the twin's truth
    None,
    /// Perception 1 mm / 0.5 degree, grasp offset 1 mm, repeatability 0.02 mm (chosen figures)
    Realistic,
}

impl NoiseChoice {
    pub(crate) fn model(self) -> Option<experiment::noise::NoiseModel> {
        match self {
            Self::None => None,
            Self::Realistic => Some(experiment::noise::NoiseModel::REALISTIC),
        }
    }
}

fn planner(
    args: &ExperimentArgs,
    method: MethodName,
    model: &RobotModel,
    cell: &twinarm_shared::CellSpec,
) -> Result<Box<dyn PlanMethod>, CmdError> {
    Ok(experiment::planners::build(
        method,
        args.policy.as_deref(),
        args.tries,
        args.seed,
        model,
        cell,
    )?)
}

/// Where the recording goes.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Destination {
    /// This file (`--record`, or the report folder's `recording.json`).
    File(PathBuf),
    /// A new file in `./recordings/`.
    Default,
}

/// Every experiment leaves a recording: at `--record`, in the `--report`
/// folder, else (without `--no-record`) in `./recordings/`.
fn recording_destinations(args: &ExperimentArgs) -> Vec<Destination> {
    let mut out = Vec::new();
    if let Some(path) = &args.record {
        out.push(Destination::File(path.clone()));
    }
    if let Some(dir) = &args.report {
        out.push(Destination::File(dir.join("recording.json")));
    }
    if out.is_empty() && !args.no_record {
        out.push(Destination::Default);
    }
    out
}

/// A new file in `./recordings/` named after the run (created with the folder; an existing file is never reused).
fn default_recording_path(args: &ExperimentArgs) -> Result<PathBuf, CmdError> {
    let method = format!("{:?}", args.method).to_lowercase();
    let unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let stem = default_path::experiment_stem(1, args.groups, args.seed, &method, unix_s);
    let dir = PathBuf::from(default_path::DEFAULT_DIR);
    default_path::reserve(&dir, &stem).map_err(|e| {
        CmdError::Output(format!(
            "the default recording in {}/: {e} (--record FILE names another place, --no-record writes none)",
            dir.display()
        ))
    })
}

#[derive(Serialize)]
struct Report<'a> {
    config: &'a ExperimentConfig,
    summary: &'a Summary,
    tasks: &'a [TaskRecord],
}

pub(crate) fn run(args: &ExperimentArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let cell = args.cell.load().map_err(crate::cli::cell_arg::SceneCmdError::from)?;
    let methods = args.method.methods();
    // every planner is loaded first: a bad policy file fails before any work
    let planners = methods
        .iter()
        .map(|&m| planner(args, m, model, &cell))
        .collect::<Result<Vec<_>, _>>()?;
    let perception = if args.perception {
        Some(experiment::perceived::CameraPerception::shipped(&cell).map_err(|e| InputError::new("--perception", e))?)
    } else {
        None
    };
    let mut destinations = recording_destinations(args);
    let mut recorder = if destinations.is_empty() {
        None
    } else {
        Some(Recorder::new("experiment", model, &cell).map_err(|e| InputError::new("--robot", e.to_string()))?)
    };
    let chain = twinarm_rt_core::Chain::new(model).map_err(|e| InputError::new("--robot", e.to_string()))?;
    let mut runs: Vec<MethodRun> = Vec::new();
    for (&method, planner) in methods.iter().zip(planners.iter()) {
        let config = ExperimentConfig {
            method,
            groups: args.groups,
            seed: args.seed,
            scenes: args.scenes,
            noise: args.noise.model(),
        };
        let total = args.groups * u64::from(cell.cubes_per_group);
        let mut bar = crate::progress::Progress::tasks(
            &format!("experiment {}", format!("{method:?}").to_lowercase()),
            total,
            u64::from(cell.cubes_per_group),
        );
        let ik = planner.repairs_ik_path().then(|| planner.ik());
        let mut paths: Vec<report::TaskPaths> = Vec::new();
        let records = experiment::run_observed(
            model,
            &cell,
            &config,
            planner.as_ref(),
            perception.as_ref(),
            |done, _| bar.set(done),
            |obs| {
                if let Some(r) = recorder.as_mut() {
                    r.add_observed(method, &obs, ik);
                }
                if args.report.is_some()
                    && let Some(p) = report::TaskPaths::of(&chain, model, &cell, method, &obs, ik)
                {
                    paths.push(p);
                }
            },
        )
        .map_err(|e| InputError::new("--method", e.to_string()))?;
        bar.finish();
        let summary = Summary::of(method, &records);
        runs.push(MethodRun {
            config,
            summary,
            records,
            paths,
        });
    }
    let summaries: Vec<Summary> = runs.iter().map(|r| r.summary.clone()).collect();
    let mut recorded: Vec<PathBuf> = Vec::new();
    if let Some(r) = recorder.as_mut() {
        match summaries.as_slice() {
            [one] => r.set_summary(one),
            many => r.set_summaries(many),
        }
        if let Some(dir) = &args.report {
            std::fs::create_dir_all(dir).map_err(|e| CmdError::Output(format!("{}: {e}", dir.display())))?;
        }
        for d in destinations.drain(..) {
            let path = match d {
                Destination::File(path) => path,
                Destination::Default => default_recording_path(args)?,
            };
            r.save(&path).map_err(|e| CmdError::Output(e.to_string()))?;
            eprintln!("twinarm: recording written to {}", path.display());
            recorded.push(path);
        }
    }
    if let Some(path) = &args.json {
        let mut text = json_report(&runs)?;
        text.push('\n');
        write_atomic(path, text.as_bytes()).map_err(|e| CmdError::Output(format!("{}: {e}", path.display())))?;
    }
    let mut out = experiment::table(&summaries);
    out.push('\n');
    out.push_str(&experiment::summary::planning_table(&summaries));
    for run in &runs {
        if runs.len() > 1 {
            out.push_str(&format!("\n{}:\n", experiment::summary::name(run.summary.method)));
        }
        if !run.summary.collisions_by_pair.is_empty() {
            out.push_str("\ncollisions by pair (moving / static):\n");
            for (pair, n) in &run.summary.collisions_by_pair {
                out.push_str(&format!("  {n:3}  {pair}\n"));
            }
        }
        out.push_str(&failure_breakdown(run.summary.method, &run.summary, &run.records));
    }
    if let Some(dir) = &args.report {
        let written = report::write(dir, &runs, &out).map_err(|e| CmdError::Output(e.to_string()))?;
        out.push_str(&format!("\nreport: {}\n", written.display()));
    }
    for path in &recorded {
        out.push_str(&format!("\nrecording: {}\n", path.display()));
    }
    Ok(Output {
        json: out.trim_end().to_string(),
        exit_code: 0,
    })
}

/// The JSON of `--json`: one method's config, summary and tasks, or a list of them.
fn json_report(runs: &[MethodRun]) -> Result<String, CmdError> {
    fn one(r: &MethodRun) -> Report<'_> {
        Report {
            config: &r.config,
            summary: &r.summary,
            tasks: &r.records,
        }
    }
    let text = match runs {
        [r] => serde_json::to_string_pretty(&one(r)),
        many => serde_json::to_string_pretty(&many.iter().map(one).collect::<Vec<_>>()),
    };
    text.map_err(|e| CmdError::Output(e.to_string()))
}

/// Which grasps `method` tries before it finds no clear grasp.
fn grasps_tried(method: MethodName) -> &'static str {
    match method {
        MethodName::Rl => {
            "each quarter turn at the standard grasp, the one the policies were trained on, hits an obstacle or is \
             out of reach"
        }
        MethodName::Adaptive => {
            "every grasp tried, each quarter turn at the standard and the high grasp, centred and off-centre, hits an \
             obstacle"
        }
        // the IK method plans the standard grasp and screens it; ik-grasps reports its own kind
        MethodName::Ik | MethodName::IkGrasps => "not a failure this method reports",
    }
}

/// The lines under the table: why tasks were not planned, the repairs and
/// their failures.
fn failure_breakdown(method: MethodName, summary: &Summary, records: &[TaskRecord]) -> String {
    let count = |k: FailureKind| records.iter().filter(|r| r.failure_kind == Some(k)).count();
    let failed = records.iter().filter(|r| r.failure.is_some()).count();
    let mut out = format!(
        "\n{} tasks; {failed} not planned or not measured: {} out of reach, {} with no clear grasp ({}), {} without \
         a collision-free repair, {} with no grasp's IK path clear (no policy to repair one), {} not finished by the \
         policies, {} not seen by a camera; {} needed a tilted tool\n",
        summary.tasks,
        count(FailureKind::Unreachable),
        count(FailureKind::NoClearGrasp),
        grasps_tried(method),
        count(FailureKind::RepairFailed),
        count(FailureKind::NoClearIkPath),
        count(FailureKind::PolicyFailed),
        count(FailureKind::NotSeen),
        summary.tilted
    );
    if method == MethodName::Ik {
        return out;
    }
    let repaired: Vec<_> = records
        .iter()
        .filter(|r| r.failure.is_none())
        .filter_map(|r| r.repair.as_ref())
        .filter(|r| r.needed)
        .collect();
    let tries: u32 = repaired.iter().map(|r| r.tries).sum();
    let turned = repaired.iter().filter(|r| r.grasp_turns != 0).count();
    let high = repaired.iter().filter(|r| r.grasp_high).count();
    let off_centre = repaired.iter().filter(|r| r.grasp_offset_mm != 0).count();
    // (an off-centre grasp's IK path may come after the policy's failed tries)
    let by_policy = repaired.iter().filter(|r| r.policy_steps > 0).count();
    out.push_str(&format!(
        "{}: {} tasks needed more than the IK path: {} planned by the policy ({} tries in all); {} with another quarter turn of the grasp, {} with the high grasp, {} with the pads off the faces' middle\n",
        if method == MethodName::Rl { "rl" } else { "repairs" },
        repaired.len(),
        by_policy,
        tries,
        turned,
        high,
        off_centre
    ));
    let mut reasons: Vec<(String, usize)> = Vec::new();
    for r in records {
        let Some(f) = r.failure.as_deref() else { continue };
        if !matches!(
            r.failure_kind,
            Some(FailureKind::RepairFailed | FailureKind::PolicyFailed)
        ) {
            continue;
        }
        let key = f.split(';').next().unwrap_or(f).to_string();
        match reasons.iter_mut().find(|(k, _)| *k == key) {
            Some(e) => e.1 += 1,
            None => reasons.push((key, 1)),
        }
    }
    reasons.sort_by_key(|r| core::cmp::Reverse(r.1));
    for (k, n) in reasons {
        out.push_str(&format!("  {n:3}  {k}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_method_names_the_grasps_it_tries() {
        let rl = grasps_tried(MethodName::Rl);
        assert!(rl.contains("standard grasp") && !rl.contains("high"), "{rl}");
        assert!(grasps_tried(MethodName::Adaptive).contains("the high grasp"));
        assert!(grasps_tried(MethodName::Ik).contains("not a failure"));
    }
}
