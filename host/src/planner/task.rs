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
            release_gap_m: twinarm_shared::RELEASE_GAP_M,
            approach_opening_m: cell.approach_opening_m(),
            vertical_step_m: 0.01,
        }
    }

    /// The geometry of the high grasp, for a cube beside an obstacle taller
    /// than it: the catch centre raised until the palm's bottom face clears
    /// the obstacles' tops by [`HIGH_GRASP_CLEARANCE_M`], but no higher than
    /// leaves the finger pads [`MIN_PAD_CONTACT_M`] of the cube; the transfer
    /// is raised by as much, so the held cube (hanging lower under the
    /// fingers) crosses as high as with the standard grasp. `None` when the
    /// standard grasp is as high already. `tcp_to_fingertip_m`: how far the
    /// fingertips reach past the TCP (the robot model's tool).
    pub fn high_grasp(&self, cell: &CellSpec, tcp_to_fingertip_m: f32) -> Option<Self> {
        let finger_m = cell.gripper.finger_size_m[2];
        // palm bottom = TCP - tcp_to_fingertip + finger length
        let palm_above_tcp_m = finger_m - tcp_to_fingertip_m;
        let clear_z = cell.obstacle_size_m[2] + HIGH_GRASP_CLEARANCE_M - palm_above_tcp_m;
        let cap_z = cell.cube_size_m[2] - MIN_PAD_CONTACT_M + tcp_to_fingertip_m;
        let z = clear_z.min(cap_z);
        let raise = z - self.grasp_z_m;
        (raise > 1e-4).then_some(Self {
            grasp_z_m: z,
            transfer_z_m: self.transfer_z_m + raise,
            ..*self
        })
    }
}

/// How far the palm's bottom face stays above the obstacles' tops at the
/// high grasp, metres (the twin's gripper margin is 2 mm of it).
pub const HIGH_GRASP_CLEARANCE_M: f32 = 0.005;
/// The least length of the cube the finger pads hold at the high grasp,
/// metres (chosen: 2 cm of a 6 cm wooden block, the pads' own width).
pub const MIN_PAD_CONTACT_M: f32 = 0.02;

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

    /// The same waypoints with the TCP `shift_xy_m` off the cube's centre
    /// all the way (an off-centre grasp): the held cube rides `-shift` off
    /// the TCP at a constant tool yaw, so the place waypoints move by the
    /// same vector and the cube's centre lands on the target.
    pub fn shifted(mut self, shift_xy_m: [f32; 2]) -> Self {
        for p in [
            &mut self.pre_grasp,
            &mut self.grasp,
            &mut self.lift,
            &mut self.transfer,
            &mut self.pre_place,
            &mut self.place,
            &mut self.retreat,
        ] {
            p[0] += shift_xy_m[0];
            p[1] += shift_xy_m[1];
        }
        self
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

    #[test]
    fn the_high_grasp_clears_the_obstacles_with_the_palm_and_keeps_the_pads_on_the_cube() {
        let g = TaskGeometry::for_cell(&PAPER_CELL);
        // the paper cell: fingers 5.5 cm, fingertips 1.5 cm past the TCP
        let h = g.high_grasp(&PAPER_CELL, 0.015).unwrap();
        let palm_bottom = h.grasp_z_m - 0.015 + 0.055;
        assert!(
            (palm_bottom - (0.09 + HIGH_GRASP_CLEARANCE_M)).abs() < 1e-6,
            "{palm_bottom}"
        );
        let pad_contact = 0.06 - (h.grasp_z_m - 0.015);
        assert!(pad_contact >= MIN_PAD_CONTACT_M - 1e-6, "{pad_contact}");
        // the held cube crosses as high as with the standard grasp
        let bottom = |g: &TaskGeometry| g.transfer_z_m - g.grasp_z_m;
        assert!((bottom(&h) - bottom(&g)).abs() < 1e-6);
        assert_eq!((h.pre_height_m, h.release_gap_m), (g.pre_height_m, g.release_gap_m));
        // obstacles lower than the standard grasp's palm: nothing to raise
        let mut low = PAPER_CELL;
        low.obstacle_size_m[2] = 0.03;
        assert!(g.high_grasp(&low, 0.015).is_none());
        // short fingers: the palm cannot clear; capped by the pads' contact
        let mut short = PAPER_CELL;
        short.gripper.finger_size_m[2] = 0.02;
        let c = g.high_grasp(&short, 0.015).unwrap();
        assert!((c.grasp_z_m - (0.06 - MIN_PAD_CONTACT_M + 0.015)).abs() < 1e-6);
    }
}
