//! The waypoints of one pick-and-place task, from the cell and the cube.

use core::f32::consts::FRAC_PI_2;

use twinarm_shared::{CellSpec, Cube, JointVector};

/// The home pose, where every experiment starts and the default IK seed:
/// MoveIt's `pose_1` (0, pi/2, -pi/2, pi/2, pi/2, 0), flange straight down,
/// with joint 1 turned by +pi/2 so the arm faces the picking area at +y.
pub const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);

/// Heights and openings that shape a pick-and-place task, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskGeometry {
    /// TCP height at the grasp: the catch centre 5 mm above the cube's middle,
    /// so the fingertips clear the table and the palm clears the cube top.
    pub grasp_z_m: f32,
    /// How far above the grasp the pre-grasp and pre-place waypoints are (the
    /// paper's IK path: "a fixed short height above the cube").
    pub pre_height_m: f32,
    /// TCP height of the transfer between the picking and the place areas.
    pub transfer_z_m: f32,
    /// The held cube is released this far above the table.
    pub release_gap_m: f32,
    /// Finger gap while approaching a cube.
    pub approach_opening_m: f32,
    /// Joint-space spacing of waypoints along vertical moves, metres of TCP travel.
    pub vertical_step_m: f32,
}

impl TaskGeometry {
    /// The geometry for `cell`'s cubes.
    pub fn for_cell(cell: &CellSpec) -> Self {
        let cube_h = cell.cube_size_m[2];
        Self {
            grasp_z_m: cube_h / 2.0 + 0.005,
            pre_height_m: 0.05,
            transfer_z_m: 0.15,
            release_gap_m: 0.0015,
            approach_opening_m: (cell.cube_size_m[0] + 0.015).min(cell.gripper.max_opening_m),
            vertical_step_m: 0.01,
        }
    }
}

/// TCP positions of a task (tool straight down), metres, and the grasp yaw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskWaypoints {
    /// Above the cube.
    pub pre_grasp: [f32; 3],
    /// At the cube.
    pub grasp: [f32; 3],
    /// Straight up from the cube to the transfer height.
    pub lift: [f32; 3],
    /// Above the place target at the transfer height.
    pub transfer: [f32; 3],
    /// Above the place target at the pre-place height.
    pub pre_place: [f32; 3],
    /// Where the cube is released.
    pub place: [f32; 3],
    /// Up and away after the release.
    pub retreat: [f32; 3],
    /// The cube's yaw (any quarter turn of it grips the same).
    pub yaw_rad: f32,
}

impl TaskWaypoints {
    /// Waypoints for picking `cube` and placing it at `cell`'s place target.
    pub fn new(cell: &CellSpec, geometry: &TaskGeometry, cube: &Cube) -> Self {
        let [cx, cy] = cube.xy_m;
        let [px, py] = cell.place_xy_m;
        let g = geometry.grasp_z_m;
        let pre = g + geometry.pre_height_m;
        let place = g + geometry.release_gap_m;
        Self {
            pre_grasp: [cx, cy, pre],
            grasp: [cx, cy, g],
            lift: [cx, cy, geometry.transfer_z_m],
            transfer: [px, py, geometry.transfer_z_m],
            pre_place: [px, py, place + geometry.pre_height_m],
            place: [px, py, place],
            retreat: [px, py, place + geometry.pre_height_m],
            yaw_rad: cube.yaw_rad,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use twinarm_shared::PAPER_CELL;

    #[test]
    fn waypoints_go_down_to_the_cube_and_up_before_crossing() {
        let g = TaskGeometry::for_cell(&PAPER_CELL);
        let w = TaskWaypoints::new(
            &PAPER_CELL,
            &g,
            &Cube {
                id: 0,
                xy_m: [0.1, 0.4],
                yaw_rad: 0.2,
            },
        );
        assert_eq!(w.grasp[..2], [0.1, 0.4]);
        assert!(w.pre_grasp[2] > w.grasp[2] && w.lift[2] > w.pre_grasp[2]);
        assert_eq!(w.transfer[..2], PAPER_CELL.place_xy_m);
        // the held cube's bottom is above the obstacles' tops during the transfer
        let cube_bottom = w.transfer[2] - g.grasp_z_m;
        assert!(cube_bottom > PAPER_CELL.obstacle_size_m[2]);
        assert!(g.approach_opening_m > PAPER_CELL.cube_size_m[0]);
    }
}
