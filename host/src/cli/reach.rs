//! `twinarm reach`: where over the picking area a tool-down grasp is
//! possible, tilted or impossible, and which cubes of the standard groups
//! cannot be grasped straight down, and why.

use serde::Serialize;
use twinarm_rt_core::{Chain, IkConfig, IkSolver};
use twinarm_shared::RobotModel;

use crate::cli::cell_arg::{CellArg, SceneCmdError};
use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::planner::{HOME, TaskGeometry};
use crate::reach::{GraspReach, ReachMap, grasp_reach, reach_map};
use crate::scene_gen;

/// Arguments of `twinarm reach`.
#[derive(Debug, clap::Args)]
pub(crate) struct ReachArgs {
    /// Grid spacing over the picking area, metres
    #[arg(long, value_name = "M", default_value_t = 0.01)]
    step_m: f32,
    /// Standard groups to report cube by cube (1..=N)
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(0..=1000))]
    groups: u64,
    #[command(flatten)]
    cell: CellArg,
}

#[derive(Serialize)]
struct CubeReach {
    group: u64,
    cube: u8,
    xy_m: [f32; 2],
    reach: GraspReach,
}

#[derive(Serialize)]
struct ReachJson {
    grasp_z_m: f32,
    pre_grasp_z_m: f32,
    max_tilt_rad: f32,
    map: ReachMap,
    /// Cubes of the standard groups that cannot be grasped straight down.
    not_straight: Vec<CubeReach>,
    cubes_checked: usize,
}

pub(crate) fn run(args: &ReachArgs, model: &RobotModel) -> Result<Output, CmdError> {
    if !(args.step_m.is_finite() && (0.002..=0.25).contains(&args.step_m)) {
        return Err(InputError::new("--step-m", format!("{} m: use 0.002 ..= 0.25", args.step_m)).into());
    }
    let cell = args.cell.load().map_err(SceneCmdError::from)?;
    let chain = Chain::new(model).map_err(|e| InputError::new("--robot", e.to_string()))?;
    let solver = IkSolver::new(chain, IkConfig::default());
    let geometry = TaskGeometry::for_cell(&cell);
    let map = reach_map(&solver, &cell, &geometry, args.step_m, &HOME);
    let mut not_straight = Vec::new();
    let mut cubes_checked = 0;
    for group in 1..=args.groups {
        let scene = scene_gen::standard_group(&cell, group)
            .map_err(|e| InputError::new("--groups", format!("group {group}: {e}")))?;
        for c in &scene.cubes {
            cubes_checked += 1;
            let reach = grasp_reach(&solver, &geometry, c.xy_m, c.yaw_rad, &HOME);
            if reach != GraspReach::Straight {
                not_straight.push(CubeReach {
                    group,
                    cube: c.id,
                    xy_m: c.xy_m,
                    reach,
                });
            }
        }
    }
    let json = ReachJson {
        grasp_z_m: geometry.grasp_z_m,
        pre_grasp_z_m: geometry.grasp_z_m + geometry.pre_height_m,
        max_tilt_rad: solver.config().max_tilt_rad,
        map,
        not_straight,
        cubes_checked,
    };
    Output::json(&json, 0)
}
