//! Reachability of tool-down grasps over the picking area: where the arm can
//! grasp with the tool straight down, where only tilted, and where not at all
//! (docs/cell-facts.md, "Reach").

use serde::Serialize;
use twinarm_rt_core::{IkSolver, PoseTarget};
use twinarm_shared::{CellSpec, JointVector};

use crate::planner::TaskGeometry;

/// How a grasp at one place can be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspReach {
    /// Tool straight down, at the grasp and the pre-grasp.
    Straight,
    /// Only with the tool tilted (within the solver's bounded cone).
    Tilted,
    /// Not at all: the grasp or the pre-grasp is out of reach.
    Unreachable,
}

impl GraspReach {
    /// One character for the map: `.` straight, `t` tilted, `#` unreachable.
    pub fn symbol(self) -> char {
        match self {
            Self::Straight => '.',
            Self::Tilted => 't',
            Self::Unreachable => '#',
        }
    }
}

/// How the grasp (and the pre-grasp above it) at `xy_m`, cube yaw `yaw_rad`,
/// can be made from `seed`.
pub fn grasp_reach(
    solver: &IkSolver,
    geometry: &TaskGeometry,
    xy_m: [f32; 2],
    yaw_rad: f32,
    seed: &JointVector,
) -> GraspReach {
    let mut tilted = false;
    for z in [geometry.grasp_z_m, geometry.grasp_z_m + geometry.pre_height_m] {
        match solver.solve_pose(&PoseTarget::tool_down([xy_m[0], xy_m[1], z], yaw_rad), seed) {
            Ok(r) if r.converged => tilted |= r.tilted,
            _ => return GraspReach::Unreachable,
        }
    }
    if tilted {
        GraspReach::Tilted
    } else {
        GraspReach::Straight
    }
}

/// The picking area on a grid.
#[derive(Clone, Debug, Serialize)]
pub struct ReachMap {
    /// Grid spacing, metres.
    pub step_m: f32,
    /// Grid points per row (x) and rows (y).
    pub size: [usize; 2],
    /// Points where a straight-down grasp works.
    pub straight: usize,
    /// Points that need a tilt.
    pub tilted: usize,
    /// Points out of reach.
    pub unreachable: usize,
    /// One string per row, from the far edge (largest y) to the near one,
    /// x growing to the right: `.` straight, `t` tilted, `#` unreachable.
    pub rows: Vec<String>,
}

/// Grasp reachability over `cell`'s picking area, every `step_m`, cube yaw 0.
pub fn reach_map(
    solver: &IkSolver,
    cell: &CellSpec,
    geometry: &TaskGeometry,
    step_m: f32,
    seed: &JointVector,
) -> ReachMap {
    let a = &cell.picking_area;
    let nx = ((a.max_xy_m[0] - a.min_xy_m[0]) / step_m).round() as usize + 1;
    let ny = ((a.max_xy_m[1] - a.min_xy_m[1]) / step_m).round() as usize + 1;
    let mut map = ReachMap {
        step_m,
        size: [nx, ny],
        straight: 0,
        tilted: 0,
        unreachable: 0,
        rows: Vec::with_capacity(ny),
    };
    for j in (0..ny).rev() {
        let y = a.min_xy_m[1] + j as f32 * step_m;
        let mut row = String::with_capacity(nx);
        for i in 0..nx {
            let x = a.min_xy_m[0] + i as f32 * step_m;
            let r = grasp_reach(solver, geometry, [x, y], 0.0, seed);
            match r {
                GraspReach::Straight => map.straight += 1,
                GraspReach::Tilted => map.tilted += 1,
                GraspReach::Unreachable => map.unreachable += 1,
            }
            row.push(r.symbol());
        }
        map.rows.push(row);
    }
    map
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::planner::HOME;
    use twinarm_rt_core::{Chain, IkConfig};
    use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

    #[test]
    fn the_centre_is_straight_and_the_far_corner_is_not() {
        let solver = IkSolver::new(Chain::new(&JAKA_ZU3).unwrap(), IkConfig::default());
        let g = TaskGeometry::for_cell(&PAPER_CELL);
        assert_eq!(grasp_reach(&solver, &g, [0.0, 0.45], 0.3, &HOME), GraspReach::Straight);
        assert_ne!(grasp_reach(&solver, &g, [0.25, 0.55], 0.0, &HOME), GraspReach::Straight);
        assert_eq!(
            grasp_reach(&solver, &g, [0.9, 0.9], 0.0, &HOME),
            GraspReach::Unreachable
        );
    }

    #[test]
    fn the_map_counts_every_grid_point() {
        let solver = IkSolver::new(Chain::new(&JAKA_ZU3).unwrap(), IkConfig::default());
        let g = TaskGeometry::for_cell(&PAPER_CELL);
        let m = reach_map(&solver, &PAPER_CELL, &g, 0.05, &HOME);
        assert_eq!(m.size, [11, 5]);
        assert_eq!(m.straight + m.tilted + m.unreachable, 55);
        assert_eq!(m.rows.len(), 5);
        assert!(
            m.rows[0].ends_with('t') || m.rows[0].ends_with('#'),
            "far right corner: {}",
            m.rows[0]
        );
    }
}
