//! `twinarm plan` and `twinarm check`: plan one task in a scene and screen it
//! in the twin; check one configuration of the arm against a scene.

use std::path::PathBuf;

use serde::Serialize;
use twinarm_shared::{Cube, RobotModel};

use crate::cli::cell_arg::{CellArg, SceneCmdError};
use crate::cli::{CmdError, Output};
use crate::experiment::MethodName;
use crate::input::{self, InputError};
use crate::methods::RepairReport;
use crate::planner::Screening;
use crate::planner::TaskContext;
use crate::planner::{HOME, PlannedTask};
use crate::record::{Recorder, TaskMetrics};
use crate::scene_file;
use crate::twin::{Grasp, Twin, TwinConfig, TwinState};

/// Arguments of `twinarm plan`.
#[derive(Debug, clap::Args)]
pub(crate) struct PlanArgs {
    /// The scene file (JSON, as `twinarm scene generate` prints it)
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// The id of the cube to pick
    #[arg(long, value_name = "K")]
    cube: u8,
    /// Planning method
    #[arg(long, value_enum, default_value_t = MethodName::Ik)]
    method: MethodName,
    /// Policy rollouts a task, at most (rl, adaptive)
    #[arg(long, default_value_t = 16)]
    tries: u32,
    /// Seed of the policy's sampled tries (rl, adaptive)
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Start joints q1,...,q6 in radians (default: the home pose)
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    start: Option<String>,
    /// Write a recording (scene, plan, trajectory, screening) to this file
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    #[command(flatten)]
    cell: CellArg,
}

/// Arguments of `twinarm check`.
#[derive(Debug, clap::Args)]
pub(crate) struct CheckArgs {
    /// The scene file (JSON)
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// Joints q1,...,q6 in radians
    #[arg(long, value_name = "Q", allow_hyphen_values = true)]
    joints: String,
    /// Finger gap, metres (default: the gripper's full opening)
    #[arg(long, value_name = "M")]
    opening_m: Option<String>,
    #[command(flatten)]
    cell: CellArg,
}

#[derive(Serialize)]
#[serde(tag = "result", rename_all = "snake_case")]
enum ScreeningJson {
    Certified {
        min_clearance_m: f32,
        steps: u32,
        placed: Cube,
        placing_error_mm: f32,
    },
    Collision {
        pair: [String; 2],
        phase: twinarm_shared::Phase,
        s: f32,
        segment: usize,
        clearance_m: f32,
    },
}

#[derive(Serialize)]
struct PlanJson<'a> {
    method: MethodName,
    #[serde(flatten)]
    planned: &'a PlannedTask,
    screening: ScreeningJson,
    /// How the rl or adaptive method got there (policy tries, the grasp).
    #[serde(skip_serializing_if = "Option::is_none")]
    repair: Option<RepairReport>,
}

pub(crate) fn plan(args: &PlanArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let cell = args.cell.load().map_err(SceneCmdError::from)?;
    let scene = scene_file::load(&args.scene, &cell).map_err(SceneCmdError::from)?;
    let start = match &args.start {
        Some(t) => input::joints("--start", t, model)?,
        None => HOME,
    };
    let planner = crate::experiment::planners::build(args.method, None, args.tries, args.seed, model, &cell)?;
    let twin = Twin::new(model, &cell, &scene, TwinConfig::default())
        .map_err(|e| InputError::new("--scene", e.to_string()))?;
    let cube_err = |e: String| CmdError::from(InputError::new("--cube", e));
    let plan = planner
        .plan_task(&TaskContext {
            scene: &scene,
            twin: &twin,
            cube: args.cube,
            start: &start,
        })
        .map_err(|e| cube_err(e.to_string()))?;
    let (planned, screened, repair) = (plan.planned, plan.screening, plan.repair);
    if let Some(path) = &args.record {
        let mut rec = Recorder::new("plan", model, &cell).map_err(|e| InputError::new("--robot", e.to_string()))?;
        let scene_index = rec.add_scene(None, &scene);
        let recorded = rec.screening(&screened);
        let metrics = TaskMetrics {
            path_length_rad: planned.path_length_rad(),
            tilted: planned.tilted,
            ..TaskMetrics::default()
        };
        rec.add_task(
            scene_index,
            None,
            args.method,
            args.cube,
            Some(&planned),
            recorded,
            metrics,
        );
        rec.save(path).map_err(|e| CmdError::Output(e.to_string()))?;
    }
    let screening = match screened {
        Screening::Clear { certified, placed } => {
            let [tx, ty] = cell.place_xy_m;
            let e = ((placed.xy_m[0] - tx).powi(2) + (placed.xy_m[1] - ty).powi(2)).sqrt();
            ScreeningJson::Certified {
                min_clearance_m: certified.min_clearance_m,
                steps: certified.steps,
                placed,
                placing_error_mm: e * 1e3,
            }
        }
        Screening::Collision { collision, phase } => ScreeningJson::Collision {
            pair: [collision.pair.0.to_string(), collision.pair.1.to_string()],
            phase,
            s: collision.s,
            segment: collision.segment,
            clearance_m: collision.clearance_m,
        },
    };
    Output::json(
        &PlanJson {
            method: args.method,
            planned: &planned,
            screening,
            repair,
        },
        0,
    )
}

#[derive(Serialize)]
struct CheckJson {
    collision: bool,
    pair: Option<[String; 2]>,
    clearance_m: f32,
    closest: Option<[String; 2]>,
}

pub(crate) fn check(args: &CheckArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let cell = args.cell.load().map_err(SceneCmdError::from)?;
    let scene = scene_file::load(&args.scene, &cell).map_err(SceneCmdError::from)?;
    let joints = input::joints("--joints", &args.joints, model)?;
    let opening = match &args.opening_m {
        Some(t) => input::finite("--opening-m", t)?,
        None => cell.gripper.max_opening_m,
    };
    let twin = Twin::new(model, &cell, &scene, TwinConfig::default())
        .map_err(|e| InputError::new("--scene", e.to_string()))?;
    let c = twin
        .check(&TwinState::new(joints, opening).with_grasp(Grasp::Free))
        .map_err(|e| InputError::new("--opening-m", e.to_string()))?;
    let names = |p: Option<(crate::twin::Body, crate::twin::Body)>| p.map(|(a, b)| [a.to_string(), b.to_string()]);
    Output::json(
        &CheckJson {
            collision: c.collision.is_some(),
            pair: names(c.collision),
            clearance_m: c.clearance_m,
            closest: names(c.closest),
        },
        0,
    )
}
