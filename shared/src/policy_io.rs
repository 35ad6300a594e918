//! The policy's interface (paper eq. 5 and 6, plus what generalisation
//! needs): the observation layout, the action layout, and the scene snapshot
//! the real-time core builds observations from. The host's training
//! environment, the ONNX files and the core's integer inference all follow
//! these constants.

use crate::cell::CellSpec;
use crate::scene::{Cube, Scene};

/// Obstacles the observation carries (the paper's two).
pub const OBS_OBSTACLES: usize = 2;

/// Length of the observation vector.
///
/// Layout (all f32; lengths in metres, angles in radians):
/// - `0..6`   joint angles / pi (J)
/// - `6..9`   gripper catch centre (TCP) position (P_g)
/// - `9..12`  gripper rotation: sin yaw, cos yaw, tilt (O_g)
/// - `12..15` target cube centre position (P_t)
/// - `15..18` target rotation: sin 4 yaw, cos 4 yaw (a square cube repeats
///   every quarter turn), and the gripper-to-cube yaw error wrapped
///   to +-pi/4 (O_t)
/// - `18..21` place position (P_p)
/// - `21`     collision flag, 0 or 1 (X_safety)
/// - `22`     gripper closed, 0 or 1
/// - `23`     cube held, 0 or 1
/// - `24..30` each obstacle's centre relative to the TCP, in the tool frame
///   (along the tool's x, y, z axes: the fingers close along one of x and y)
/// - `30..33` the segment goal (the hand-over point P4) relative to the TCP
/// - `33..39` the segment goal's joints relative to the joints, / pi
///   (`(q_goal - q) / pi`: the configuration the planner hands over at)
/// - `39..51` clearances, metres: for each of [`OBS_CLEARANCES`] points of
///   the gripper and the held cube (left finger tip and root, right finger
///   tip and root, the palm's four bottom corners, the held cube's four
///   bottom corners; fingers at the gripper's opening), the signed distance
///   to the nearest obstacle block (the cell's obstacle size, upright,
///   at the snapshot's centres and yaws), clamped to
///   `[CLEARANCE_FLOOR_M, CLEARANCE_CAP_M]`
pub const OBS_DIM: usize = 51;

/// Gripper and held-cube points whose obstacle clearance the observation carries.
pub const OBS_CLEARANCES: usize = 12;
/// Clearances above this are reported as this (far obstacles and absent ones), metres.
pub const CLEARANCE_CAP_M: f32 = 0.05;
/// Clearances below this (a point deep inside a block) are reported as this, metres.
pub const CLEARANCE_FLOOR_M: f32 = -0.02;

/// Choices per joint: -1 degree, stay, +1 degree (paper eq. 6).
pub const JOINT_CHOICES: usize = 3;
/// Choices for the gripper: open, close.
pub const GRIPPER_CHOICES: usize = 2;
/// Length of the policy's output: per joint three logits (-1, 0, +1 degree),
/// then two gripper logits (open, close).
pub const ACT_DIM: usize = 6 * JOINT_CHOICES + GRIPPER_CHOICES;
/// The joint step of one action, radians (1 degree).
pub const JOINT_STEP_RAD: f32 = core::f32::consts::PI / 180.0;
/// Hidden layer width of the policy MLP (paper Table 2: 2 x 128).
pub const HIDDEN: usize = 128;
/// How far above the table a held cube is released, metres: the place
/// point is the cube's centre this much higher than a cube on the table.
pub const RELEASE_GAP_M: f32 = 0.0015;

/// What a policy segment needs of the scene, fixed-size: the target cube,
/// the place, the obstacles and the goal it must hand over at.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct SceneSnapshot {
    /// Target cube centre, metres.
    pub target_m: [f32; 3],
    /// Target cube yaw, radians.
    pub target_yaw_rad: f32,
    /// Place position, metres.
    pub place_m: [f32; 3],
    /// Obstacle centres, metres (unused slots far away, see [`SceneSnapshot::FAR_M`]).
    pub obstacles_m: [[f32; 3]; OBS_OBSTACLES],
    /// Obstacle rotations about the vertical, radians (0 in unused slots).
    pub obstacle_yaw_rad: [f32; OBS_OBSTACLES],
    /// The segment goal (hand-over point) for the TCP, metres.
    pub goal_m: [f32; 3],
    /// The joints whose TCP is the segment goal (the plan's configuration
    /// there: the rejoin point, the grasp, the release), radians.
    pub goal_joints_rad: [f32; 6],
}

impl SceneSnapshot {
    /// Where an absent obstacle is put: far above the cell.
    pub const FAR_M: [f32; 3] = [0.0, 0.0, 10.0];

    /// The snapshot's obstacle slots for `scene`: the first
    /// [`OBS_OBSTACLES`] blocks' centres (standing on the table, `cell`'s
    /// height) and yaws; unused slots at [`SceneSnapshot::FAR_M`], yaw 0.
    pub fn obstacle_slots(cell: &CellSpec, scene: &Scene) -> ([[f32; 3]; OBS_OBSTACLES], [f32; OBS_OBSTACLES]) {
        let mut centres = [Self::FAR_M; OBS_OBSTACLES];
        let mut yaws = [0.0; OBS_OBSTACLES];
        for ((c, y), o) in centres.iter_mut().zip(yaws.iter_mut()).zip(scene.obstacles.iter()) {
            *c = [o.xy_m[0], o.xy_m[1], o.size_in(cell)[2] / 2.0];
            *y = o.yaw_rad;
        }
        (centres, yaws)
    }

    /// The snapshot the planner, the training environment and the executor
    /// use for `cube` of `scene`: the cube's centre on the table, the place
    /// point [`RELEASE_GAP_M`] above the table's cube height, the obstacle
    /// slots, and the grasp (TCP at `grasp_z_m` above the cube's footprint
    /// centre) as the segment goal, with zero goal joints (a policy
    /// segment's goal replaces both).
    pub fn for_cube(cell: &CellSpec, scene: &Scene, cube: &Cube, grasp_z_m: f32) -> Self {
        let half = cell.cube_size_m[2] / 2.0;
        let (obstacles_m, obstacle_yaw_rad) = Self::obstacle_slots(cell, scene);
        Self {
            target_m: [cube.xy_m[0], cube.xy_m[1], half],
            target_yaw_rad: cube.yaw_rad,
            place_m: [cell.place_xy_m[0], cell.place_xy_m[1], half + RELEASE_GAP_M],
            obstacles_m,
            obstacle_yaw_rad,
            goal_m: [cube.xy_m[0], cube.xy_m[1], grasp_z_m],
            goal_joints_rad: [0.0; 6],
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::cell::PAPER_CELL;
    use crate::scene::Obstacle;

    #[test]
    fn obstacle_slots_carry_centres_and_yaws_and_pad_far_away() {
        let mut scene = Scene::default();
        scene.obstacles.push(Obstacle::at([0.1, 0.45], 0.2)).unwrap();
        let (centres, yaws) = SceneSnapshot::obstacle_slots(&PAPER_CELL, &scene);
        assert_eq!(centres, [[0.1, 0.45, 0.045], SceneSnapshot::FAR_M]);
        assert_eq!(yaws, [0.2, 0.0]);
    }

    #[test]
    fn a_cube_snapshot_puts_target_place_and_goal_where_the_cell_says() {
        let mut scene = Scene::default();
        let cube = Cube {
            id: 3,
            xy_m: [0.05, 0.4],
            yaw_rad: 0.3,
        };
        scene.cubes.push(cube).unwrap();
        let s = SceneSnapshot::for_cube(&PAPER_CELL, &scene, &cube, 0.035);
        let half = PAPER_CELL.cube_size_m[2] / 2.0;
        assert_eq!(s.target_m, [0.05, 0.4, half]);
        assert_eq!(s.target_yaw_rad, 0.3);
        assert_eq!(s.place_m[2], half + RELEASE_GAP_M);
        assert_eq!(s.goal_m, [0.05, 0.4, 0.035]);
        assert_eq!(s.obstacles_m, [SceneSnapshot::FAR_M; OBS_OBSTACLES]);
    }
}
