//! The robot against itself: a folded arm is refused by every query (check,
//! collides, certify), the usual configurations are clear, and a motion into
//! a fold stops where the links meet.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::twin_common::{HOME, OPEN, paper_scene, scene, twin};
use twinarm_host::twin::{Body, TwinState};
use twinarm_shared::JointVector;

/// HOME with the shoulder leaning back a little and the elbow folded until
/// the wrist lies against the upper arm (joint 3 at 2.9 rad, within its
/// +-3.05 rad limits), the gripper high above the table.
fn folded() -> JointVector {
    let mut q = HOME;
    q.rad[1] = 1.6;
    q.rad[2] = 2.9;
    q
}

fn is_self_pair(pair: (Body, Body)) -> bool {
    matches!(pair.1, Body::Link(_)) && pair.0.is_moving()
}

#[test]
fn a_folded_arm_is_refused_by_check_and_collides() {
    // no scene at all: nothing but the arm itself can collide
    let t = twin(&scene(&[], &[]));
    let s = TwinState::new(folded(), OPEN);
    let c = t.check(&s).unwrap();
    let pair = c.collision.expect("a folded arm collides with itself");
    assert!(is_self_pair(pair), "{pair:?}");
    assert!(
        matches!(pair, (Body::Link(3), Body::Link(1)) | (Body::Link(4), Body::Link(2))),
        "{pair:?}"
    );
    assert!(c.clearance_m < 0.0, "{c:?}");
    assert!(t.collides(&s).unwrap().is_some_and(is_self_pair));
}

#[test]
fn home_and_the_stretched_arm_are_clear_of_themselves() {
    let t = twin(&scene(&[], &[]));
    for q in [
        HOME,
        JointVector::from_rad([
            0.0,
            core::f32::consts::FRAC_PI_2,
            0.0,
            core::f32::consts::FRAC_PI_2,
            0.0,
            0.0,
        ]),
    ] {
        let c = t.check(&TwinState::new(q, OPEN)).unwrap();
        assert_eq!(c.collision, None, "{q:?}: {c:?}");
    }
}

#[test]
fn a_motion_into_the_fold_is_not_certified_and_names_the_pair() {
    let t = twin(&paper_scene());
    // the elbow folds from where the gripper is still well above the table
    let mut start = folded();
    start.rad[2] = 2.0;
    let from = TwinState::new(start, OPEN);
    assert!(t.check(&from).unwrap().collision.is_none());
    let mut end = start;
    end.rad[2] = 2.95;
    let to = TwinState::new(end, OPEN);
    let e = t.certify_motion(&from, &to).unwrap_err();
    let c = e.collision().expect("a collision, not an input error");
    assert!(is_self_pair(c.pair), "{c:?}");
    assert!(c.s > 0.0 && c.s < 1.0, "{c:?}");
    // where the certifier stopped, the twin's own check agrees the pair is close
    let there = t.check(&TwinState::new(c.joints, OPEN)).unwrap();
    assert!(there.clearance_m < 0.005, "{there:?}");
    // and half way to there the arm is still clear
    let mut before = start;
    before.rad[2] = start.rad[2] + 0.5 * c.s * (end.rad[2] - start.rad[2]);
    let mid = t.check(&TwinState::new(before, OPEN)).unwrap();
    assert!(mid.collision.is_none(), "{mid:?}");
}

#[test]
fn the_gripper_is_checked_against_the_arm() {
    // from HOME, turn the wrist (joint 5) and fold the elbow until the gripper
    // meets the arm; the first refused state must name a gripper part or the
    // held-cube-free flange against a link
    let t = twin(&scene(&[], &[]));
    let mut found = None;
    'search: for q4 in [-1.4_f32, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 4.5] {
        for q5 in [-2.5_f32, -1.5, 0.0, 1.5, 2.5] {
            let mut q = HOME;
            q.rad[3] = q4;
            q.rad[4] = q5;
            if let Some(pair) = t.check(&TwinState::new(q, OPEN)).unwrap().collision
                && pair.0.is_gripper()
            {
                found = Some((q, pair));
                break 'search;
            }
        }
    }
    let (q, pair) = found.expect("some wrist configuration brings the gripper against the arm");
    assert!(matches!(pair.1, Body::Link(k) if k <= 4), "{q:?}: {pair:?}");
}
