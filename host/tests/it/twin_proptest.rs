//! Property: no certified motion collides under a dense re-check (no joint
//! moving more than 0.1 degree between samples), over random scenes, grasps
//! and joint motions; and where certification reports a collision, nothing
//! before it collides and the pair is within epsilon there.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::twin_common::held_at_tcp;
use proptest::prelude::*;
use twinarm_host::sampling::SplitMix64;
use twinarm_host::twin::{CertifyError, Grasp, Twin, TwinConfig, TwinState};
use twinarm_shared::{Cube, JAKA_ZU3, JointVector, Obstacle, PAPER_CELL, Scene};

/// A random scene: up to six cubes and two obstacles in the picking area
/// (a draw that would overlap is dropped).
fn random_scene(r: &mut SplitMix64) -> Scene {
    let a = PAPER_CELL.picking_area;
    let mut s = Scene::default();
    let xy = |r: &mut SplitMix64| {
        [
            r.uniform(f64::from(a.min_xy_m[0]), f64::from(a.max_xy_m[0])) as f32,
            r.uniform(f64::from(a.min_xy_m[1]), f64::from(a.max_xy_m[1])) as f32,
        ]
    };
    for id in 0..(r.next_u64() % 7) as u8 {
        let c = Cube {
            id,
            xy_m: xy(r),
            yaw_rad: r.uniform(-3.2, 3.2) as f32,
        };
        if s.cubes.push(c).is_ok() && s.validate(&PAPER_CELL).is_err() {
            s.cubes.pop();
        }
    }
    for _ in 0..r.next_u64() % 3 {
        let o = Obstacle::at(xy(r), r.uniform(-0.8, 0.8) as f32);
        if s.obstacles.push(o).is_ok() && s.validate(&PAPER_CELL).is_err() {
            s.obstacles.pop();
        }
    }
    s
}

/// A random motion of the arm working over the picking area: up to 0.7
/// radian per joint, a random opening change, a random grasp.
fn random_motion(r: &mut SplitMix64, scene: &Scene) -> (TwinState, TwinState) {
    let ranges = [
        (0.6, 2.5),
        (0.5, 1.9),
        (-2.6, -0.6),
        (0.3, 2.8),
        (0.9, 2.2),
        (-3.1, 3.1),
    ];
    let mut q0 = [0.0_f32; 6];
    let mut q1 = [0.0_f32; 6];
    for j in 0..6 {
        q0[j] = r.uniform(ranges[j].0, ranges[j].1) as f32;
        q1[j] = q0[j] + r.uniform(-0.7, 0.7) as f32;
    }
    let q0 = JAKA_ZU3.clamp(&JointVector::from_rad(q0));
    let q1 = JAKA_ZU3.clamp(&JointVector::from_rad(q1));
    let max = PAPER_CELL.gripper.max_opening_m;
    let o0 = r.uniform(0.02, f64::from(max)) as f32;
    let o1 = if r.next_u64().is_multiple_of(2) {
        o0
    } else {
        r.uniform(0.02, f64::from(max)) as f32
    };
    let grasp = match (scene.cubes.first(), r.next_u64() % 3) {
        (Some(c), 1) => Grasp::AtCube(c.id),
        (Some(c), 2) => held_at_tcp(c.id),
        _ => Grasp::Free,
    };
    (
        TwinState::new(q0, o0).with_grasp(grasp),
        TwinState::new(q1, o1).with_grasp(grasp),
    )
}

fn lerp(from: &TwinState, to: &TwinState, s: f32) -> TwinState {
    let mut q = from.joints;
    for (v, (a, b)) in q.rad.iter_mut().zip(from.joints.rad.iter().zip(to.joints.rad.iter())) {
        *v = a + s * (b - a);
    }
    TwinState {
        joints: q,
        opening_m: from.opening_m + s * (to.opening_m - from.opening_m),
        ..*from
    }
}

/// What one random case came to.
#[derive(Debug, PartialEq)]
enum Outcome {
    Certified,
    Collision,
}

/// Certifies one random motion and holds it against the dense re-check.
fn run_case(seed: u64) -> Result<Outcome, TestCaseError> {
    let mut r = SplitMix64::new(seed);
    let scene = random_scene(&mut r);
    let twin = Twin::new(&JAKA_ZU3, &PAPER_CELL, &scene, TwinConfig::default()).unwrap();
    let (from, to) = random_motion(&mut r, &scene);
    let eps = twin.config().certify_epsilon_m;
    let n = (from.joints.max_abs_diff_rad(&to.joints) / 0.1_f32.to_radians())
        .ceil()
        .max(1.0) as usize;
    let samples = (0..=n).map(|k| k as f32 / n as f32);
    match twin.certify_motion(&from, &to) {
        Ok(c) => {
            prop_assert!(c.min_clearance_m >= eps);
            for s in samples {
                let check = twin.check(&lerp(&from, &to, s)).unwrap();
                prop_assert!(check.collision.is_none(), "certified, yet at s = {}: {:?}", s, check);
                prop_assert!(check.clearance_m >= eps / 2.0 - 1e-5, "at s = {}: {:?}", s, check);
            }
            Ok(Outcome::Certified)
        }
        Err(CertifyError::Collision(hit)) => {
            let at = twin.check(&lerp(&from, &to, hit.s)).unwrap();
            prop_assert!(at.clearance_m < eps + 1e-5, "reported at s = {}, but {:?}", hit.s, at);
            for s in samples.take_while(|s| *s < hit.s) {
                let check = twin.check(&lerp(&from, &to, s)).unwrap();
                prop_assert!(
                    check.collision.is_none(),
                    "before the report at {}, s = {}: {:?}",
                    hit.s,
                    s,
                    check
                );
            }
            Ok(Outcome::Collision)
        }
        Err(e) => Err(TestCaseError::fail(format!("refused: {e}"))),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn no_certified_motion_collides_under_a_dense_recheck(seed in any::<u64>()) {
        run_case(seed)?;
    }
}

#[test]
fn the_random_motions_are_neither_all_certified_nor_all_colliding() {
    let outcomes: Vec<_> = (0..40u64).map(|k| run_case(k * 7919).unwrap()).collect();
    let certified = outcomes.iter().filter(|o| **o == Outcome::Certified).count();
    assert!((8..=32).contains(&certified), "{certified} of 40 certified");
}
