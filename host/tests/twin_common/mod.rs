//! Scenes, IK helpers and a pick-and-place path shared by the twin tests and
//! the collision bench.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::f32::consts::FRAC_PI_2;

use twinarm_host::twin::{Grasp, Twin, TwinConfig, TwinState};
use twinarm_rt_core::{Chain, IkConfig, IkSolver, Iso, PoseTarget};
use twinarm_shared::{Cube, JAKA_ZU3, JointVector, Obstacle, PAPER_CELL, Scene};

/// Over the picking area, flange down (joint 1 at 90 degrees).
pub(crate) const HOME: JointVector =
    JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);

/// The gripper fully open.
pub(crate) const OPEN: f32 = PAPER_CELL.gripper.max_opening_m;

/// The fingers on a 3 cm cube.
pub(crate) const ON_CUBE: f32 = 0.03;

/// A scene with these cubes `(id, xy, yaw)` and these obstacles `xy`.
pub(crate) fn scene(cubes: &[(u8, [f32; 2], f32)], obstacles: &[[f32; 2]]) -> Scene {
    let mut s = Scene::default();
    for &(id, xy_m, yaw_rad) in cubes {
        s.cubes.push(Cube { id, xy_m, yaw_rad }).unwrap();
    }
    for &xy_m in obstacles {
        s.obstacles.push(Obstacle::at(xy_m, 0.0)).unwrap();
    }
    s.validate(&PAPER_CELL).unwrap();
    s
}

/// A paper-like group: seven cubes in the picking area around the two obstacles.
pub(crate) fn paper_scene() -> Scene {
    scene(
        &[
            (0, [0.20, 0.40], 0.3),
            (1, [-0.20, 0.40], -0.4),
            (2, [0.0, 0.38], 0.1),
            (3, [0.0, 0.52], 0.7),
            (4, [-0.20, 0.52], 0.0),
            (5, [0.20, 0.53], -1.0),
            (6, [-0.08, 0.36], 0.5),
        ],
        &PAPER_CELL.paper_obstacles_xy_m,
    )
}

/// The twin of `scene` with the default config.
pub(crate) fn twin(scene: &Scene) -> Twin {
    Twin::new(&JAKA_ZU3, &PAPER_CELL, scene, TwinConfig::default()).unwrap()
}

/// The IK solver of the built-in arm.
pub(crate) fn solver() -> IkSolver {
    IkSolver::new(Chain::new(&JAKA_ZU3).unwrap(), IkConfig::default())
}

/// Joints that put the TCP at `xyz`, the tool straight down with yaw `yaw`
/// (or a quarter turn from it), starting from `seed`.
pub(crate) fn tool_down_at(xyz: [f32; 3], yaw: f32, seed: &JointVector) -> JointVector {
    let r = solver().solve_pose(&PoseTarget::tool_down(xyz, yaw), seed).unwrap();
    assert!(r.converged && !r.tilted, "no tool-down IK solution at {xyz:?}: {r:?}");
    r.joints
}

/// A held cube centred on the TCP, its axes the TCP's (as grasped at its middle).
pub(crate) fn held_at_tcp(id: u8) -> Grasp {
    Grasp::Holding(twinarm_host::twin::HeldCube {
        id,
        tcp_to_cube: Iso::identity(),
        resting: false,
    })
}

/// A pick-and-place of `cube`: the states before release in `twin`, and the
/// retreat after it in the twin whose scene has the cube at the place target.
/// Ten joint segments (straight lines in joint space between IK solutions),
/// with the closing and the attachment as still steps.
pub(crate) fn pick_and_place(twin: &Twin, cube: u8) -> (Vec<TwinState>, Twin, Vec<TwinState>) {
    let c = *twin.scene().cube(cube).unwrap();
    let [x, y] = c.xy_m;
    let place = PAPER_CELL.place_xy_m;
    let grasp_z = PAPER_CELL.cube_size_m[2] / 2.0;
    let at = |xyz: [f32; 3], yaw: f32, seed: &JointVector| tool_down_at(xyz, yaw, seed);

    let pre = at([x, y, grasp_z + 0.10], c.yaw_rad, &HOME);
    let grasp = at([x, y, grasp_z], c.yaw_rad, &pre);
    let lift = at([x, y, grasp_z + 0.12], c.yaw_rad, &grasp);
    let side = at([0.40, 0.0, 0.25], c.yaw_rad, &lift);
    let high = at([place[0], place[1] + 0.05, 0.25], c.yaw_rad, &side);
    let pre_place = at([place[0], place[1], grasp_z + 0.10], c.yaw_rad, &high);
    let place_q = at([place[0], place[1], grasp_z + 0.0015], c.yaw_rad, &pre_place);
    let retreat = at([place[0], place[1], grasp_z + 0.12], c.yaw_rad, &place_q);

    let at_cube = Grasp::AtCube(cube);
    let attached = twin.attach_cube(&grasp, cube).unwrap();
    let held = Grasp::Holding(attached);
    let on_table = Grasp::Holding(attached.with_resting(true));
    let s = |q: JointVector, opening: f32, g: Grasp| TwinState::new(q, opening).with_grasp(g);
    let before = vec![
        s(HOME, OPEN, at_cube),
        s(pre, OPEN, at_cube),
        s(grasp, OPEN, at_cube),
        s(grasp, ON_CUBE, at_cube),
        s(grasp, ON_CUBE, on_table),
        s(lift, ON_CUBE, held),
        s(side, ON_CUBE, held),
        s(high, ON_CUBE, held),
        s(pre_place, ON_CUBE, held),
        s(place_q, ON_CUBE, held),
    ];

    // released: the cube stands at the place target, turned as it was carried
    let held_pose = twin.held_cube_pose(before.last().unwrap()).unwrap().unwrap();
    let mut moved = twin.scene().clone();
    for k in moved.cubes.iter_mut() {
        if k.id == cube {
            k.xy_m = [held_pose.t.x, held_pose.t.y];
            k.yaw_rad = held_pose.r[(1, 0)].atan2(held_pose.r[(0, 0)]);
        }
    }
    let after_twin = twin.with_scene(&moved).unwrap();
    let after = vec![
        s(place_q, ON_CUBE, at_cube),
        s(place_q, OPEN, at_cube),
        s(retreat, OPEN, at_cube),
        s(HOME, OPEN, at_cube),
    ];
    (before, after_twin, after)
}

/// Sum over joints of the joint travel of consecutive states, radians.
pub(crate) fn joint_travel_rad(states: &[TwinState]) -> Vec<f32> {
    states
        .windows(2)
        .filter(|w| w[0].joints != w[1].joints)
        .map(|w| {
            w[0].joints
                .rad
                .iter()
                .zip(w[1].joints.rad.iter())
                .map(|(a, b)| (a - b).abs())
                .sum()
        })
        .collect()
}
