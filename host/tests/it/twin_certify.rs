//! Certification of motions: guaranteed between configurations, where a
//! fixed number of samples is not.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::twin_common::{HOME, ON_CUBE, OPEN, held_at_tcp, paper_scene, pick_and_place, scene, tool_down_at, twin};
use twinarm_host::twin::{Body, CertifyError, Grasp, Twin, TwinConfig, TwinError, TwinState};
use twinarm_shared::{JAKA_ZU3, JointVector, PAPER_CELL, Scene};

/// `from + s (to - from)`, as the certifier interpolates.
fn lerp(from: &TwinState, to: &TwinState, s: f32) -> TwinState {
    let mut q = from.joints;
    for (v, (a, b)) in q.rad.iter_mut().zip(from.joints.rad.iter().zip(to.joints.rad.iter())) {
        *v = a + s * (b - a);
    }
    TwinState {
        joints: q,
        opening_m: from.opening_m + s * (to.opening_m - from.opening_m),
        grasp: from.grasp,
    }
}

/// Samples so dense that no joint moves more than 0.1 degree between them.
fn dense(from: &TwinState, to: &TwinState) -> Vec<(f32, TwinState)> {
    let step = 0.1_f32.to_radians();
    let n = (from.joints.max_abs_diff_rad(&to.joints) / step).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| k as f32 / n as f32)
        .map(|s| (s, lerp(from, to, s)))
        .collect()
}

/// The first collision along the motion under the dense re-check, if any.
fn first_dense_collision(t: &Twin, from: &TwinState, to: &TwinState) -> Option<(f32, (Body, Body))> {
    dense(from, to)
        .into_iter()
        .find_map(|(s, st)| t.check(&st).unwrap().collision.map(|p| (s, p)))
}

/// The arm over the middle of the picking area, gripper down with its
/// fingertips 8.5 cm above the table, swung about joint 1 by `half_rad` either way.
fn swing(half_rad: f32) -> (TwinState, TwinState) {
    let mid = tool_down_at([0.0, 0.45, 0.10], 0.0, &HOME);
    let (mut a, mut b) = (mid, mid);
    a.rad[0] -= half_rad;
    b.rad[0] += half_rad;
    (TwinState::new(a, ON_CUBE), TwinState::new(b, ON_CUBE))
}

#[test]
fn a_thin_wall_between_two_of_ten_samples_is_missed_by_them_and_found_by_certification() {
    // a wall 5 mm thick and 20 cm tall, radial, where the gripper passes
    // between samples 4 and 5
    let mut cell = PAPER_CELL;
    cell.obstacle_size_m = [0.005, 0.20, 0.20];
    let mut s = Scene::default();
    s.obstacles
        .push(twinarm_shared::Obstacle::at([0.0, 0.45], 0.0))
        .unwrap();
    let t = Twin::new(&JAKA_ZU3, &cell, &s, TwinConfig::default()).unwrap();
    let (from, to) = swing(1.4);

    let coarse: Vec<_> = (0..10)
        .map(|k| t.check(&lerp(&from, &to, k as f32 / 9.0)).unwrap())
        .collect();
    assert!(
        coarse.iter().all(|c| c.collision.is_none()),
        "the ten samples are all clear"
    );
    assert!(
        coarse.iter().all(|c| c.clearance_m > 0.01),
        "clear by more than a centimetre"
    );

    let err = t.certify_motion(&from, &to).unwrap_err();
    let hit = err.collision().copied().unwrap();
    assert_eq!(hit.pair.1, Body::Obstacle(0), "{err}");
    assert!(hit.s > 4.0 / 9.0 && hit.s < 5.0 / 9.0, "{err}");
    // and the collision is real
    let (s_dense, pair) = first_dense_collision(&t, &from, &to).unwrap();
    assert!(
        s_dense >= hit.s && s_dense < 5.0 / 9.0,
        "dense {s_dense} {pair:?} vs {err}"
    );
}

#[test]
fn the_reported_collision_is_not_after_the_first_real_one_and_nothing_before_it_collides() {
    let t = twin(&scene(&[], &[[0.133, 0.43]]));
    let (from, to) = swing(0.6);
    let hit = *t.certify_motion(&from, &to).unwrap_err().collision().unwrap();
    let (s_dense, _) = first_dense_collision(&t, &from, &to).unwrap();
    assert!(
        hit.s <= s_dense,
        "reported {} after the first collision {s_dense}",
        hit.s
    );
    assert!(hit.s > 0.0);
    // at the reported place the pair is within epsilon of colliding
    let at = t.check(&lerp(&from, &to, hit.s)).unwrap();
    assert!(
        at.clearance_m < TwinConfig::default().certify_epsilon_m + 1e-5,
        "{at:?}"
    );
    assert_eq!(hit.joints, lerp(&from, &to, hit.s).joints);
}

#[test]
fn a_swing_over_an_empty_table_is_certified_and_dense_samples_agree() {
    let t = twin(&scene(&[], &[]));
    let (from, to) = swing(0.6);
    let c = t.certify_motion(&from, &to).unwrap();
    assert!(c.steps >= 2 && c.min_clearance_m > 0.0, "{c:?}");
    assert_eq!(first_dense_collision(&t, &from, &to), None);
}

#[test]
fn a_whole_pick_and_place_path_is_certified_and_every_dense_sample_is_clear() {
    let t = twin(&paper_scene());
    let (before, t_after, after) = pick_and_place(&t, 0);
    let a = t.certify_path(&before).unwrap();
    let b = t_after.certify_path(&after).unwrap();
    assert!(a.steps > 9 && b.steps > 3, "{a:?} {b:?}");
    assert!(
        a.min_clearance_m > 0.0 && a.min_clearance_m < 0.003,
        "set down 1.5 mm above the table: {a:?}"
    );
    for (tw, states) in [(&t, &before), (&t_after, &after)] {
        for w in states.windows(2) {
            if Grasp::along_motion(&w[0].grasp, &w[1].grasp).is_some() {
                let g = Grasp::along_motion(&w[0].grasp, &w[1].grasp).unwrap();
                let (a, b) = (w[0].with_grasp(g), w[1].with_grasp(g));
                assert_eq!(first_dense_collision(tw, &a, &b), None);
            }
        }
    }
}

#[test]
fn a_motion_starting_in_collision_is_refused_at_its_start() {
    let t = twin(&scene(&[], &[]));
    let low = tool_down_at([0.15, 0.40, 0.0], 0.0, &HOME);
    let err = t
        .certify_motion(&TwinState::new(low, OPEN), &TwinState::new(HOME, OPEN))
        .unwrap_err();
    let hit = err.collision().unwrap();
    assert_eq!(hit.s, 0.0);
    assert_eq!(hit.pair.1, Body::Table);
    assert!(err.to_string().contains("table"), "{err}");
}

#[test]
fn opening_the_fingers_into_a_neighbour_cube_is_found() {
    let q = tool_down_at([0.15, 0.40, 0.03], 0.0, &HOME);
    let tcp = twin(&scene(&[], &[])).chain().forward(&q).tcp;
    let n = tcp.t + tcp.x_axis() * 0.045;
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.0), (1, [n.x, n.y], 0.0)], &[]));
    let closed = TwinState::new(q, ON_CUBE).with_grasp(Grasp::AtCube(0));
    let err = t.certify_motion(&closed, &closed.with_opening(OPEN)).unwrap_err();
    let hit = err.collision().unwrap();
    assert!(
        matches!(hit.pair.0, Body::FingerLeft | Body::FingerRight) && hit.pair.1 == Body::Cube(1),
        "{err}"
    );
    assert!(hit.s > 0.0 && hit.s < 1.0);
    // closing on the grasped cube alone is fine
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.0)], &[]));
    t.certify_motion(&closed.with_opening(OPEN), &closed).unwrap();
}

#[test]
fn a_held_cube_lifted_off_the_table_must_start_resting() {
    let t = twin(&scene(&[(0, [0.15, 0.40], 0.0)], &[]));
    let grasp = tool_down_at([0.15, 0.40, 0.03], 0.0, &HOME);
    let lift = tool_down_at([0.15, 0.40, 0.13], 0.0, &grasp);
    let h = t.attach_cube(&grasp, 0).unwrap();
    let on_table = TwinState::new(grasp, ON_CUBE).with_grasp(Grasp::Holding(h.with_resting(true)));
    let lifted = TwinState::new(lift, ON_CUBE).with_grasp(Grasp::Holding(h));
    t.certify_motion(&on_table, &lifted).unwrap();
    let err = t
        .certify_motion(&on_table.with_grasp(Grasp::Holding(h)), &lifted)
        .unwrap_err();
    assert_eq!(err.collision().unwrap().pair, (Body::HeldCube(0), Body::Table), "{err}");
}

#[test]
fn a_held_cube_carried_through_an_obstacle_is_found() {
    let t = twin(&scene(&[(0, [0.20, 0.38], 0.0)], &[[0.0, 0.45]]));
    let a = tool_down_at([-0.12, 0.45, 0.115], 0.0, &HOME);
    let b = tool_down_at([0.12, 0.45, 0.115], 0.0, &a);
    let (from, to) = (
        TwinState::new(a, ON_CUBE).with_grasp(held_at_tcp(0)),
        TwinState::new(b, ON_CUBE).with_grasp(held_at_tcp(0)),
    );
    assert_eq!(t.check(&from).unwrap().collision, None);
    assert_eq!(t.check(&to).unwrap().collision, None);
    let err = t.certify_motion(&from, &to).unwrap_err();
    assert_eq!(
        err.collision().unwrap().pair,
        (Body::HeldCube(0), Body::Obstacle(0)),
        "{err}"
    );
}

#[test]
fn a_still_motion_is_certified_like_a_check() {
    let t = twin(&paper_scene());
    let s = TwinState::new(HOME, OPEN).with_grasp(Grasp::AtCube(0));
    let c = t.certify_motion(&s, &s).unwrap();
    assert_eq!(c.steps, 1);
    assert_eq!(c.min_clearance_m, t.check(&s).unwrap().clearance_m);
    t.certify_path(&[s]).unwrap();
}

#[test]
fn a_grasp_that_changes_while_the_arm_moves_is_refused() {
    let t = twin(&paper_scene());
    let a = TwinState::new(HOME, OPEN);
    let mut q = HOME;
    q.rad[0] += 0.1;
    let b = TwinState::new(q, OPEN).with_grasp(Grasp::AtCube(0));
    assert_eq!(
        t.certify_motion(&a, &b),
        Err(CertifyError::Input(TwinError::GraspChangesInMotion { from: 0 }))
    );
    assert_eq!(
        t.certify_path(&[a, a, b]),
        Err(CertifyError::Input(TwinError::GraspChangesInMotion { from: 1 }))
    );
    // standing still, it may change
    t.certify_path(&[a, a.with_grasp(Grasp::AtCube(0)), b]).unwrap();
    assert_eq!(t.certify_path(&[]), Err(CertifyError::Input(TwinError::EmptyPath)));
}

#[test]
fn a_path_names_the_segment_that_collides() {
    let t = twin(&scene(&[], &[[0.133, 0.43]]));
    let (from, to) = swing(0.6);
    let back = from.with_joints(JointVector::from_rad(from.joints.rad));
    let err = t.certify_path(&[back, from, to]).unwrap_err();
    assert_eq!(err.collision().unwrap().segment, 1, "{err}");
    assert!(err.to_string().starts_with("segment 1 at s = "), "{err}");
}
