//! `twinarm experiment`: the paper's protocol on the twin; prints the Fig. 9
//! table (Markdown), optionally writes every task's record as JSON.

use std::path::PathBuf;

use serde::Serialize;
use twinarm_shared::RobotModel;

use crate::atomic_write::write_atomic;
use crate::cli::{CmdError, Output};
use crate::experiment::{self, ExperimentConfig, MethodName, Summary, TaskRecord};
use crate::input::InputError;
use crate::scene_cmd::CellArg;
use crate::scene_gen::SceneMode;

/// Arguments of `twinarm experiment`.
#[derive(Debug, clap::Args)]
pub(crate) struct ExperimentArgs {
    /// Planning method (ik: the paper's CCD baseline; rl and adaptive come with the PPO issues)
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
    /// Scenes from the front camera's rendered image, placements measured in the rear camera's
    #[arg(long)]
    perception: bool,
    #[command(flatten)]
    cell: CellArg,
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
    let perception = if args.perception {
        Some(experiment::perceived::CameraPerception::shipped(&cell).map_err(|e| InputError::new("--perception", e))?)
    } else {
        None
    };
    let records = experiment::run_with(model, &cell, &config, perception.as_ref(), |done, _| {
        bar.set_position(done)
    })
    .map_err(|e| InputError::new("--method", e.to_string()))?;
    bar.finish_and_clear();
    let summary = Summary::of(args.method, &records);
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
    out.push_str(&format!(
        "\n{} tasks; {} not planned (out of reach); {} needed a tilted tool\n",
        summary.tasks, summary.unplanned, summary.tilted
    ));
    Ok(Output {
        json: out.trim_end().to_string(),
        exit_code: 0,
    })
}
