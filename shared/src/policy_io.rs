//! The policy's interface (paper eq. 5 and 6, plus what generalisation
//! needs): the observation layout, the action layout, and the scene snapshot
//! the real-time core builds observations from. The host's training
//! environment, the ONNX files and the core's integer inference all follow
//! these constants.

use crate::cell::CellSpec;
use crate::scene::{Cube, Scene};

/// Obstacle slots of the observation: the nearest blocks to the TCP,
/// nearest first (the cluttered scenes' 3 to 6 blocks: the three that can
/// be in reach of the gripper at once).
pub const OBS_OBSTACLES: usize = 3;
/// Entries of one obstacle slot: centre relative to the TCP in the tool
/// frame (3), size x, y, z (3), sin and cos of twice the block's yaw
/// relative to the gripper's (a block repeats every half turn).
pub const OBS_OBSTACLE_FIELDS: usize = 8;
/// Other-cube slots of the observation: the nearest cubes to the TCP
/// other than the target, nearest first, centre relative to the TCP in the
/// tool frame (3 entries each).
pub const OBS_CUBES: usize = 2;
/// Relative positions of obstacles and other cubes are clamped to this,
/// per axis, metres (the workspace is smaller; it bounds the entries).
pub const OBS_REL_CAP_M: f32 = 1.0;
/// Obstacles a snapshot carries (every obstacle of a scene).
pub const SNAPSHOT_OBSTACLES: usize = crate::scene::MAX_OBSTACLES;
/// Other cubes a snapshot carries (the nearest to the target when a scene has more).
pub const SNAPSHOT_CUBES: usize = 8;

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
/// - `24..48` the [`OBS_OBSTACLES`] obstacle blocks nearest the TCP (by the
///   TCP's distance to the block), nearest first, [`OBS_OBSTACLE_FIELDS`]
///   each: the centre relative to the TCP in the tool frame (along the
///   tool's x, y, z axes: the fingers close along one of x and y; clamped
///   to +-[`OBS_REL_CAP_M`]), the block's size x, y, z, and sin, cos of
///   2 (block yaw - gripper yaw); a slot with no block reads all zeros
/// - `48..54` the [`OBS_CUBES`] other cubes nearest the TCP (not the
///   target), nearest first, centre relative to the TCP in the tool frame
///   (clamped likewise); a slot with no cube reads all zeros
/// - `54..57` the segment goal (the hand-over point P4) relative to the TCP
/// - `57..63` the segment goal's joints relative to the joints, / pi
///   (`(q_goal - q) / pi`: the configuration the planner hands over at)
/// - `63..75` clearances, metres: for each of [`OBS_CLEARANCES`] points of
///   the gripper and the held cube (left finger tip and root, right finger
///   tip and root, the palm's four bottom corners, the held cube's four
///   bottom corners; fingers at the gripper's opening), the signed distance
///   to the nearest obstacle block (each of its own size, upright, turned
///   by its yaw) or other cube of the snapshot, clamped to
///   `[CLEARANCE_FLOOR_M, CLEARANCE_CAP_M]`
pub const OBS_DIM: usize = 75;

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
/// the place, the obstacles (with their sizes), the other cubes and the
/// goal it must hand over at.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SceneSnapshot {
    /// Target cube centre, metres.
    pub target_m: [f32; 3],
    /// Target cube yaw, radians.
    pub target_yaw_rad: f32,
    /// Place position, metres.
    pub place_m: [f32; 3],
    /// Obstacle centres, metres (unused slots far away, see [`SceneSnapshot::FAR_M`]).
    pub obstacles_m: [[f32; 3]; SNAPSHOT_OBSTACLES],
    /// Obstacle rotations about the vertical, radians (0 in unused slots).
    pub obstacle_yaw_rad: [f32; SNAPSHOT_OBSTACLES],
    /// Obstacle sizes x, y, z, metres (all 0 in unused slots).
    pub obstacle_size_m: [[f32; 3]; SNAPSHOT_OBSTACLES],
    /// The other cubes' centres (not the target; the cell's cube size),
    /// metres (unused slots at [`SceneSnapshot::FAR_M`]).
    pub cubes_m: [[f32; 3]; SNAPSHOT_CUBES],
    /// The other cubes' rotations about the vertical, radians (0 in unused slots).
    pub cube_yaw_rad: [f32; SNAPSHOT_CUBES],
    /// The segment goal (hand-over point) for the TCP, metres.
    pub goal_m: [f32; 3],
    /// The joints whose TCP is the segment goal (the plan's configuration
    /// there: the rejoin point, the grasp, the release), radians.
    pub goal_joints_rad: [f32; 6],
}

impl SceneSnapshot {
    /// Where an absent obstacle or cube is put: far above the cell.
    pub const FAR_M: [f32; 3] = [0.0, 0.0, 10.0];

    /// A snapshot with everything at zero and no obstacle or other cube.
    pub const EMPTY: Self = Self {
        target_m: [0.0; 3],
        target_yaw_rad: 0.0,
        place_m: [0.0; 3],
        obstacles_m: [Self::FAR_M; SNAPSHOT_OBSTACLES],
        obstacle_yaw_rad: [0.0; SNAPSHOT_OBSTACLES],
        obstacle_size_m: [[0.0; 3]; SNAPSHOT_OBSTACLES],
        cubes_m: [Self::FAR_M; SNAPSHOT_CUBES],
        cube_yaw_rad: [0.0; SNAPSHOT_CUBES],
        goal_m: [0.0; 3],
        goal_joints_rad: [0.0; 6],
    };

    /// Whether obstacle slot `k` holds a block (its size is not all zero).
    pub fn has_obstacle(&self, k: usize) -> bool {
        self.obstacle_size_m.get(k).is_some_and(|s| *s != [0.0; 3])
    }

    /// Whether cube slot `k` holds a cube (its centre is not [`SceneSnapshot::FAR_M`]).
    pub fn has_cube(&self, k: usize) -> bool {
        self.cubes_m.get(k).is_some_and(|c| *c != Self::FAR_M)
    }

    /// `self` with a block of size `size_m` centred at `centre_m`, turned
    /// by `yaw_rad`, in the first free obstacle slot (unchanged when every
    /// slot is taken).
    pub fn with_obstacle(mut self, centre_m: [f32; 3], yaw_rad: f32, size_m: [f32; 3]) -> Self {
        if let Some(k) = (0..SNAPSHOT_OBSTACLES).find(|&k| !self.has_obstacle(k)) {
            self.obstacles_m[k] = centre_m;
            self.obstacle_yaw_rad[k] = yaw_rad;
            self.obstacle_size_m[k] = size_m;
        }
        self
    }

    /// `self` with a cube centred at `centre_m`, turned by `yaw_rad`, in
    /// the first free cube slot (unchanged when every slot is taken).
    pub fn with_cube(mut self, centre_m: [f32; 3], yaw_rad: f32) -> Self {
        if let Some(k) = (0..SNAPSHOT_CUBES).find(|&k| !self.has_cube(k)) {
            self.cubes_m[k] = centre_m;
            self.cube_yaw_rad[k] = yaw_rad;
        }
        self
    }

    /// The snapshot the planner, the training environment and the executor
    /// use for `cube` of `scene`: the cube's centre on the table, the place
    /// point [`RELEASE_GAP_M`] above the table's cube height, every
    /// obstacle (standing on the table, at its own size), the other cubes
    /// (the [`SNAPSHOT_CUBES`] nearest `cube` when there are more, nearest
    /// first), and the grasp (TCP at `grasp_z_m` above the cube's
    /// footprint centre) as the segment goal, with zero goal joints (a
    /// policy segment's goal replaces both).
    pub fn for_cube(cell: &CellSpec, scene: &Scene, cube: &Cube, grasp_z_m: f32) -> Self {
        let half = cell.cube_size_m[2] / 2.0;
        let mut s = Self {
            target_m: [cube.xy_m[0], cube.xy_m[1], half],
            target_yaw_rad: cube.yaw_rad,
            place_m: [cell.place_xy_m[0], cell.place_xy_m[1], half + RELEASE_GAP_M],
            goal_m: [cube.xy_m[0], cube.xy_m[1], grasp_z_m],
            ..Self::EMPTY
        };
        for o in scene.obstacles.iter().take(SNAPSHOT_OBSTACLES) {
            let size = o.size_in(cell);
            s = s.with_obstacle([o.xy_m[0], o.xy_m[1], size[2] / 2.0], o.yaw_rad, size);
        }
        // the other cubes, nearest the target first: a selection over at
        // most MAX_CUBES, no allocation
        let d2 = |c: &Cube| {
            let (dx, dy) = (c.xy_m[0] - cube.xy_m[0], c.xy_m[1] - cube.xy_m[1]);
            dx * dx + dy * dy
        };
        let mut taken = [false; crate::scene::MAX_CUBES];
        for _ in 0..SNAPSHOT_CUBES {
            let mut best: Option<usize> = None;
            for (i, c) in scene.cubes.iter().enumerate() {
                if c.id == cube.id || taken[i] {
                    continue;
                }
                if best.is_none_or(|b| d2(c) < d2(&scene.cubes[b])) {
                    best = Some(i);
                }
            }
            let Some(i) = best else { break };
            taken[i] = true;
            let c = &scene.cubes[i];
            s = s.with_cube([c.xy_m[0], c.xy_m[1], half], c.yaw_rad);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::cell::PAPER_CELL;
    use crate::scene::Obstacle;

    #[test]
    fn a_snapshot_carries_every_obstacle_at_its_size_and_the_other_cubes_nearest_first() {
        let mut scene = Scene::default();
        scene.obstacles.push(Obstacle::at([0.1, 0.45], 0.2)).unwrap();
        let big = Obstacle {
            size_m: Some([0.08, 0.05, 0.12]),
            ..Obstacle::at([-0.1, 0.4], 0.5)
        };
        scene.obstacles.push(big).unwrap();
        let cube = |id, x: f32| Cube {
            id,
            xy_m: [x, 0.4],
            yaw_rad: 0.25 * f32::from(id),
        };
        for (id, x) in [(0, 0.0), (1, 0.2), (2, 0.05), (3, -0.3)] {
            scene.cubes.push(cube(id, x)).unwrap();
        }
        let s = SceneSnapshot::for_cube(&PAPER_CELL, &scene, &cube(0, 0.0), 0.035);
        assert_eq!(s.obstacles_m[..2], [[0.1, 0.45, 0.045], [-0.1, 0.4, 0.06]]);
        assert_eq!(s.obstacle_yaw_rad[..2], [0.2, 0.5]);
        assert_eq!(s.obstacle_size_m[..2], [PAPER_CELL.obstacle_size_m, [0.08, 0.05, 0.12]]);
        assert!(s.has_obstacle(1) && !s.has_obstacle(2));
        assert_eq!(s.obstacles_m[2..], [SceneSnapshot::FAR_M; SNAPSHOT_OBSTACLES - 2]);
        // the target is not among them; the others by distance from it
        let half = PAPER_CELL.cube_size_m[2] / 2.0;
        assert_eq!(s.cubes_m[..3], [[0.05, 0.4, half], [0.2, 0.4, half], [-0.3, 0.4, half]]);
        assert_eq!(s.cube_yaw_rad[..3], [0.5, 0.25, 0.75]);
        assert!(s.has_cube(2) && !s.has_cube(3));
    }

    #[test]
    fn a_full_scene_keeps_the_nearest_cubes() {
        let mut scene = Scene::default();
        for id in 0..crate::scene::MAX_CUBES as u8 {
            let c = Cube {
                id,
                xy_m: [0.02 * f32::from(id), 0.4],
                yaw_rad: 0.0,
            };
            scene.cubes.push(c).unwrap();
        }
        let s = SceneSnapshot::for_cube(&PAPER_CELL, &scene, &scene.cubes[0], 0.035);
        for (k, c) in s.cubes_m.iter().enumerate() {
            assert!((c[0] - 0.02 * (k as f32 + 1.0)).abs() < 1e-6, "{k}: {c:?}");
        }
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
        assert_eq!(s.obstacles_m, [SceneSnapshot::FAR_M; SNAPSHOT_OBSTACLES]);
        assert_eq!(s.cubes_m, [SceneSnapshot::FAR_M; SNAPSHOT_CUBES]);
    }
}
