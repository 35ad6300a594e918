//! Every collision class of the paper, detected on a hand-built scene, and
//! the contacts that are allowed. Each test shows the configuration clear
//! without the item that collides, so the pair found is that item's.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::f32::consts::FRAC_PI_2;

use crate::twin_common::{HOME, ON_CUBE, OPEN, held_at_tcp, scene, tool_down_at, twin};
use nalgebra::Vector3;
use twinarm_host::twin::{Body, Grasp, TwinState};
use twinarm_shared::{JointVector, PAPER_CELL};

/// Shoulder leaning down and the forearm almost level, low over the table.
const FOREARM_LOW: JointVector = JointVector::from_rad([FRAC_PI_2, -0.2283, 0.1867, 2.9131, FRAC_PI_2, 0.0]);

/// The elbow folded so far that the forearm dips below the table top.
const FOREARM_IN_TABLE: JointVector = JointVector::from_rad([FRAC_PI_2, 0.496, -2.1307, -0.6748, FRAC_PI_2, 0.0]);

/// A point of the forearm's axis, `t` of the way from the elbow to the wrist.
fn forearm_point(q: &JointVector, t: f32) -> Vector3<f32> {
    let f = twin(&scene(&[], &[])).chain().forward(q);
    let elbow = f.joints[2];
    elbow.r * Vector3::new(0.228 * t, 0.0, 0.0) + elbow.t
}

fn is_finger(b: Body) -> bool {
    matches!(b, Body::FingerLeft | Body::FingerRight)
}

#[test]
fn an_obstacle_where_the_forearm_passes_collides_with_link_3() {
    let s = TwinState::new(FOREARM_LOW, OPEN);
    let p = forearm_point(&FOREARM_LOW, 0.7);
    assert!(p.z < 0.09 + 0.04, "the forearm is low: {p:?}");
    assert_eq!(twin(&scene(&[], &[])).check(&s).unwrap().collision, None);
    let c = twin(&scene(&[], &[[p.x, p.y]])).check(&s).unwrap();
    assert_eq!(c.collision, Some((Body::Link(3), Body::Obstacle(0))), "{c:?}");
    assert!(c.clearance_m <= 0.0);
}

#[test]
fn a_cube_under_the_forearm_collides_with_link_3() {
    let s = TwinState::new(FOREARM_LOW, OPEN);
    let p = forearm_point(&FOREARM_LOW, 0.7);
    let c = twin(&scene(&[(3, [p.x, p.y], 0.2)], &[])).check(&s).unwrap();
    assert_eq!(c.collision, Some((Body::Link(3), Body::Cube(3))), "{c:?}");
}

#[test]
fn a_link_below_the_table_top_collides_with_the_table() {
    let c = twin(&scene(&[], &[]))
        .check(&TwinState::new(FOREARM_IN_TABLE, OPEN))
        .unwrap();
    // the forearm and the wrist's Link_4 are both in the table here; either
    // may be the pair reported (both at minus the link margin)
    assert!(matches!(c.collision, Some((Body::Link(3 | 4), Body::Table))), "{c:?}");
    assert!(c.clearance_m < -0.004);
}

#[test]
fn the_base_links_bolted_to_the_table_are_not_checked_against_it() {
    // Link_0's box reaches below the table top; it never counts
    let c = twin(&scene(&[], &[])).check(&TwinState::new(HOME, OPEN)).unwrap();
    assert_eq!(c.collision, None);
    let closest = c.closest.unwrap();
    assert!(
        !matches!(closest, (Body::Link(0) | Body::Link(1), Body::Table)),
        "{c:?}"
    );
    // the closest pair at home is the wrist against the forearm (self-collision),
    // 35 mm clear; the base's box counted against the table would be -5 mm
    assert!(c.clearance_m > 0.03, "{c:?}");
}

#[test]
fn fingers_below_the_table_top_collide_with_the_table() {
    let t = twin(&scene(&[], &[]));
    let clear = tool_down_at([0.15, 0.40, 0.03], 0.0, &HOME);
    assert_eq!(t.check(&TwinState::new(clear, OPEN)).unwrap().collision, None);
    let low = tool_down_at([0.15, 0.40, 0.005], 0.0, &HOME);
    let (a, b) = t.check(&TwinState::new(low, OPEN)).unwrap().collision.unwrap();
    assert!(is_finger(a) && b == Body::Table, "{a} / {b}");
}

#[test]
fn fingers_on_an_obstacle_collide_with_it() {
    let q = tool_down_at([0.10, 0.45, 0.095], 0.0, &HOME);
    let s = TwinState::new(q, ON_CUBE);
    assert_eq!(twin(&scene(&[], &[])).check(&s).unwrap().collision, None);
    let (a, b) = twin(&scene(&[], &[[0.10, 0.45]])).check(&s).unwrap().collision.unwrap();
    assert!(is_finger(a) && b == Body::Obstacle(0), "{a} / {b}");
}

#[test]
fn fingers_may_touch_the_cube_they_grasp_and_no_other() {
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.0), (1, [0.0, 0.40], 0.0)], &[]));
    let q = tool_down_at([0.15, 0.40, 0.03], 0.0, &HOME);
    // squeezing the cube by half a millimetre on each side
    let s = TwinState::new(q, ON_CUBE - 0.001);
    let grasping = t.check(&s.with_grasp(Grasp::AtCube(0))).unwrap();
    assert_eq!(grasping.collision, None, "{grasping:?}");
    let (a, b) = t.check(&s).unwrap().collision.unwrap();
    assert!(is_finger(a) && b == Body::Cube(0), "Free: {a} / {b}");
    let (a, b) = t.check(&s.with_grasp(Grasp::AtCube(1))).unwrap().collision.unwrap();
    assert!(is_finger(a) && b == Body::Cube(0), "at cube 1: {a} / {b}");
}

#[test]
fn an_open_finger_hitting_a_neighbour_cube_collides_while_grasping_another() {
    let q = tool_down_at([0.15, 0.40, 0.03], 0.0, &HOME);
    let tcp = twin(&scene(&[], &[])).chain().forward(&q).tcp;
    // the neighbour 4.5 cm away along the closing direction: the open finger's
    // outer face is 3.5 cm out, the neighbour's near face 3 cm
    let n = tcp.t + tcp.x_axis() * 0.045;
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.0), (1, [n.x, n.y], 0.0)], &[]));
    let s = TwinState::new(q, OPEN).with_grasp(Grasp::AtCube(0));
    let (a, b) = t.check(&s).unwrap().collision.unwrap();
    assert!(is_finger(a) && b == Body::Cube(1), "{a} / {b}");
    // nearly closed, the fingers clear it
    assert_eq!(t.check(&s.with_opening(ON_CUBE)).unwrap().collision, None);
}

#[test]
fn the_palm_pressing_on_the_grasped_cube_collides_with_it() {
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.0)], &[]));
    let q = tool_down_at([0.15, 0.40, 0.018], 0.0, &HOME);
    let c = t
        .check(&TwinState::new(q, ON_CUBE).with_grasp(Grasp::AtCube(0)))
        .unwrap();
    assert_eq!(c.collision, Some((Body::Palm, Body::Cube(0))), "{c:?}");
}

#[test]
fn a_held_cube_carried_into_an_obstacle_collides_with_it() {
    let t = twin(&scene(&[(0, [0.20, 0.38], 0.0)], &[[0.0, 0.45]]));
    let held = held_at_tcp(0);
    // the cube hangs 1.5 cm below the fingertips: its bottom dips 5 mm into the obstacle
    let q = tool_down_at([0.0, 0.45, 0.115], 0.0, &HOME);
    let c = t.check(&TwinState::new(q, ON_CUBE).with_grasp(held)).unwrap();
    assert_eq!(c.collision, Some((Body::HeldCube(0), Body::Obstacle(0))), "{c:?}");
    // without the cube, the gripper is clear
    assert_eq!(t.check(&TwinState::new(q, ON_CUBE)).unwrap().collision, None);
}

#[test]
fn a_held_cube_carried_into_another_cube_collides_with_it() {
    let t = twin(&scene(&[(0, [0.20, 0.38], 0.0), (1, [0.0, 0.45], 0.0)], &[]));
    let q = tool_down_at([0.0, 0.45, 0.085], 0.0, &HOME);
    let c = t.check(&TwinState::new(q, ON_CUBE).with_grasp(held_at_tcp(0))).unwrap();
    assert_eq!(c.collision, Some((Body::HeldCube(0), Body::Cube(1))), "{c:?}");
    assert_eq!(t.check(&TwinState::new(q, ON_CUBE)).unwrap().collision, None);
}

#[test]
fn a_held_cube_pressed_into_the_table_collides_unless_it_rests_and_is_clear_just_above() {
    let t = twin(&scene(&[(0, [0.20, 0.38], 0.0)], &[]));
    let place = PAPER_CELL.place_xy_m;
    let into = tool_down_at([place[0], place[1], 0.029], 0.0, &HOME);
    let Grasp::Holding(h) = held_at_tcp(0) else {
        unreachable!()
    };
    let s = TwinState::new(into, ON_CUBE);
    let c = t.check(&s.with_grasp(Grasp::Holding(h))).unwrap();
    assert_eq!(c.collision, Some((Body::HeldCube(0), Body::Table)), "{c:?}");
    let resting = t.check(&s.with_grasp(Grasp::Holding(h.with_resting(true)))).unwrap();
    assert_eq!(resting.collision, None, "{resting:?}");
    // set down 1.5 mm above the table: clear, the table pair has no margin
    let above = tool_down_at([place[0], place[1], 0.0315], 0.0, &into);
    let c = t
        .check(&TwinState::new(above, ON_CUBE).with_grasp(Grasp::Holding(h)))
        .unwrap();
    assert_eq!(c.collision, None, "{c:?}");
    assert_eq!(c.closest, Some((Body::HeldCube(0), Body::Table)));
    assert!((c.clearance_m - 0.0015).abs() < 2e-4, "{}", c.clearance_m);
}

#[test]
fn a_grasped_cube_leaves_its_place_in_the_scene_empty() {
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.3)], &[]));
    let q = tool_down_at([0.15, 0.40, 0.03], 0.3, &HOME);
    let h = t.attach_cube(&q, 0).unwrap().with_resting(true);
    let s = TwinState::new(q, ON_CUBE).with_grasp(Grasp::Holding(h));
    // the held cube is exactly where the scene cube stands: no cube-cube pair
    let c = t.check(&s).unwrap();
    assert_eq!(c.collision, None, "{c:?}");
    assert!(c.closest.is_some_and(|(_, b)| b != Body::Cube(0)));
    // lifted, it moves with the TCP
    let up = tool_down_at([0.15, 0.40, 0.10], 0.3, &q);
    let lifted = s.with_joints(up).with_grasp(Grasp::Holding(h.with_resting(false)));
    let p = t.held_cube_pose(&lifted).unwrap().unwrap();
    assert!((p.t - Vector3::new(0.15, 0.40, 0.10)).norm() < 1e-3, "{:?}", p.t);
}

#[test]
fn the_yes_no_query_agrees_with_the_clearance_query() {
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.0)], &[[0.0, 0.45]]));
    for z in [0.0, 0.01, 0.02, 0.03, 0.06, 0.09, 0.12] {
        for (x, y) in [(0.15, 0.40), (0.0, 0.45), (0.1, 0.5)] {
            let q = tool_down_at([x, y, z], 0.0, &HOME);
            for g in [Grasp::Free, Grasp::AtCube(0), held_at_tcp(0)] {
                let s = TwinState::new(q, ON_CUBE).with_grasp(g);
                let c = t.check(&s).unwrap();
                let hit = t.collides(&s).unwrap();
                assert_eq!(
                    hit.is_some(),
                    c.collision.is_some(),
                    "{x} {y} {z} {g:?}: {c:?} vs {hit:?}"
                );
                let near = t.check_within(&s, 0.01).unwrap();
                assert_eq!(near.collision, c.collision);
                if c.clearance_m < 0.01 {
                    assert_eq!(near.clearance_m, c.clearance_m);
                } else {
                    assert_eq!(near.clearance_m, 0.01);
                }
            }
        }
    }
}
