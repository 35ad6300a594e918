//! The adaptive method on hand-built and standard scenes: where the policy
//! takes over and hands back (P1 and P4 both certified clear, P1 before
//! the IK collision and P4 after it), continuity of the fused path, the
//! core regenerating its digest, a walled-in cube failing with the specific
//! error and no plan, and determinism for a seed.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use twinarm_host::env::{EnvConfig, TaskPool};
use twinarm_host::experiment::{Screening, screen};
use twinarm_host::planner::{
    AdaptiveError, AdaptiveMethod, GraspChoice, HOME, PlannedTask, RepairReport, first_clear_grasp,
};
use twinarm_host::twin::{Grasp, Twin, TwinConfig, TwinState};
use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::{Cube, JAKA_ZU3, JOINT_STEP_RAD, Method, Obstacle, PAPER_CELL, Phase, Scene};

fn policy() -> Box<Int8Policy> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/adaptive_approach.int8.onnx");
    let bytes = twinarm_host::onnx::blob_from_onnx_file(&path).unwrap();
    let mut p = Box::new(Int8Policy::ZERO);
    p.decode_into(&bytes).unwrap();
    p
}

fn method(seed: u64) -> AdaptiveMethod {
    let env = EnvConfig::load(&EnvConfig::shipped_path()).unwrap();
    AdaptiveMethod::new(&JAKA_ZU3, &PAPER_CELL, policy(), env, 16, seed).unwrap()
}

fn scene(cubes: &[([f32; 2], f32)], obstacles: &[[f32; 2]]) -> Scene {
    let mut s = Scene::default();
    for (i, (xy, yaw)) in cubes.iter().enumerate() {
        s.cubes
            .push(Cube {
                id: i as u8,
                xy_m: *xy,
                yaw_rad: *yaw,
            })
            .unwrap();
    }
    for o in obstacles {
        s.obstacles.push(Obstacle { xy_m: *o, yaw_rad: 0.0 }).unwrap();
    }
    s
}

/// Runs `f` on a thread with the UI's planning stack
/// (`twinarm_host::ui::STACK_BYTES`): in a debug build every plan (32
/// segments of 64 waypoints, 49 KB) is copied through the stack frames
/// of the planner, more than a test thread's default 2 MB holds.
fn on_big_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(twinarm_host::ui::STACK_BYTES)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

fn twin(s: &Scene) -> Twin {
    Twin::new(&JAKA_ZU3, &PAPER_CELL, s, TwinConfig::default()).unwrap()
}

/// The standard group 10, cube 5, from home: the IK path's swing to the
/// pre-grasp hits an obstacle, no other grasp's IK path is clear; the
/// policy repairs it (the UI's browser test shows the same task).
fn repaired() -> (Scene, AdaptiveMethod, PlannedTask, RepairReport) {
    let s = twinarm_host::scene_gen::generate(&PAPER_CELL, 10, twinarm_host::scene_gen::SceneMode::Paper).unwrap();
    let m = method(1);
    let (p, screened, r) = m.plan(&s, &twin(&s), 5, &HOME).unwrap();
    assert!(matches!(screened, Screening::Clear { .. }));
    assert!(r.needed && r.tries >= 1 && r.policy_steps >= 1, "{r:?}");
    (s, m, p, r)
}

#[test]
fn the_policy_takes_over_before_the_ik_collision_and_hands_back_after_it_both_points_clear() {
    on_big_stack(|| {
        let (s, m, fused, r) = repaired();
        let t = twin(&s);
        let grasp = GraspChoice {
            quarter_turns: r.grasp_turns,
            high: r.grasp_high,
        };
        let ik = m.ik().plan_grasp(&s, 5, &HOME, grasp).unwrap();
        let Screening::Collision { collision, phase } = screen(&t, &ik).unwrap() else {
            panic!("the IK path of this task must collide");
        };
        assert_eq!(phase, Phase::Approach);
        // P1: on the IK approach move, before the collision (u below the collision's parameter)
        let u = r.handover_fraction.unwrap();
        assert!(
            u < collision.s,
            "hand-over {u} is not before the collision at {}",
            collision.s
        );
        let open = m.ik().geometry().approach_opening_m;
        let free = |q| TwinState::new(q, open).with_grasp(Grasp::Free);
        let policy_at = fused.trajectory.iter().position(|p| p.phase == Phase::Grasp).unwrap();
        let p1 = fused.trajectory[policy_at - 1].joints;
        // the IK prefix up to P1 is certified, with clearance
        let prefix = t.certify_path(&[free(HOME), free(p1)]).unwrap();
        assert!(prefix.min_clearance_m > 0.0);
        // P4: the fused path rejoins the IK trajectory at one of its descent points (or the grasp)
        let close = ik.trajectory.iter().position(|p| p.held_cube == Some(5)).unwrap();
        let pre = ik.trajectory.iter().rposition(|p| p.phase == Phase::Approach).unwrap();
        let rejoined = fused
            .trajectory
            .iter()
            .position(|p| ik.trajectory[pre..close].iter().any(|q| q.joints == p.joints))
            .expect("the fused path never meets the IK descent");
        assert!(rejoined > policy_at);
        // and from P4 on, the fused path is the IK path
        let fused_close = fused.trajectory.iter().position(|p| p.held_cube == Some(5)).unwrap();
        assert_eq!(
            fused.trajectory[fused_close..]
                .iter()
                .map(|p| p.joints)
                .collect::<Vec<_>>(),
            ik.trajectory[close..].iter().map(|p| p.joints).collect::<Vec<_>>()
        );
        // the plan says which method made each part
        let methods: Vec<Method> = fused.plan.segments.iter().map(|s| s.made_by).collect();
        assert!(methods.contains(&Method::Policy) && methods.contains(&Method::Ik));
    });
}

#[test]
fn the_fused_path_is_continuous_and_the_core_regenerates_its_digest() {
    on_big_stack(|| {
        let (s, m, fused, _) = repaired();
        // consecutive points of the policy's part are at most the shortcut span of one-degree steps apart
        let bound = 32.0 * JOINT_STEP_RAD + 1e-4;
        let policy_points: Vec<_> = fused.trajectory.iter().filter(|p| p.phase == Phase::Grasp).collect();
        for w in policy_points.windows(2) {
            for (a, b) in w[0].joints.rad.iter().zip(w[1].joints.rad.iter()) {
                assert!(
                    (a - b).abs() <= bound,
                    "a jump of {} rad inside the policy part",
                    (a - b).abs()
                );
            }
        }
        // every move of the whole path, seams included, is certified by the twin
        assert!(matches!(screen(&twin(&s), &fused).unwrap(), Screening::Clear { .. }));
        // the core, generating the path as it will execute it, gets the same points and digest
        let pool = TaskPool::for_plan(&JAKA_ZU3, &PAPER_CELL, &s, 5, &fused).unwrap();
        let snapshot = pool.tasks()[0].snapshot;
        let summary = twinarm_rt_core::controller::certify(
            &fused.plan,
            &snapshot,
            m.ik().solver(),
            &[None, None, None],
            false,
            |_| true,
        )
        .unwrap()
        .unwrap();
        assert_eq!(summary.digest, fused.plan.trajectory_digest);
        assert_eq!(summary.points as usize, fused.trajectory.len());
    });
}

#[test]
fn a_walled_in_cube_gives_the_specific_error_and_no_plan() {
    on_big_stack(|| {
        // obstacles on all four sides, 6.2 cm from the cube's centre: no gripper fits at any quarter turn
        let s = scene(
            &[([0.0, 0.45], 0.0)],
            &[[0.062, 0.45], [-0.062, 0.45], [0.0, 0.512], [0.0, 0.388]],
        );
        let m = method(1);
        let err = m.plan(&s, &twin(&s), 0, &HOME).unwrap_err();
        match &err {
            // four quarter turns at the standard and at the high grasp
            AdaptiveError::NoClearGrasp { grasps, .. } => assert_eq!(*grasps, 8),
            other => panic!("expected NoClearGrasp, got {other:?}"),
        }
        let text = err.to_string();
        assert!(text.contains("no clear grasp") && text.contains("8 grasps"), "{text}");
    });
}

#[test]
fn the_high_grasp_picks_cubes_that_no_standard_grasp_can() {
    on_big_stack(|| {
        // group 1's cubes with no clear grasp at the standard height (the
        // policies' task pools leave them out)
        let s = twinarm_host::scene_gen::generate(&PAPER_CELL, 1, twinarm_host::scene_gen::SceneMode::Paper).unwrap();
        let t = twin(&s);
        let m = method(1);
        let blocked: Vec<u8> = s
            .cubes
            .iter()
            .map(|c| c.id)
            .filter(|&c| first_clear_grasp(m.ik(), &t, &s, c, &HOME).unwrap().is_none())
            .collect();
        assert!(
            !blocked.is_empty(),
            "group 1 has no blocked cube any more: pick another group"
        );
        let high = m.ik().high_geometry().unwrap();
        let mut rescued = 0;
        for &c in &blocked {
            let Ok((p, screened, r)) = m.plan(&s, &t, c, &HOME) else {
                continue;
            };
            assert!(matches!(screened, Screening::Clear { .. }));
            assert!(r.needed && r.grasp_high, "cube {c}: {r:?}");
            // the fingers close with the TCP at the high grasp's height
            let close = p.trajectory.iter().position(|q| q.held_cube == Some(c)).unwrap();
            let z = m.ik().solver().chain().tcp(&p.trajectory[close].joints).t.z;
            assert!((z - high.grasp_z_m).abs() < 1e-3, "cube {c} gripped at z {z}");
            rescued += 1;
        }
        assert!(
            rescued >= 1,
            "none of the blocked cubes {blocked:?} was picked with the high grasp"
        );
    });
}

#[test]
fn a_cube_in_the_open_needs_no_repair() {
    on_big_stack(|| {
        let s = scene(&[([0.0, 0.45], 0.3)], &[]);
        let (_, screened, r) = method(1).plan(&s, &twin(&s), 0, &HOME).unwrap();
        assert!(matches!(screened, Screening::Clear { .. }));
        assert!(!r.needed && r.tries == 0);
    });
}

#[test]
fn plans_are_deterministic_for_a_seed() {
    on_big_stack(|| {
        let s = twinarm_host::scene_gen::generate(&PAPER_CELL, 4, twinarm_host::scene_gen::SceneMode::Paper).unwrap();
        let t = twin(&s);
        let a = method(7).plan(&s, &t, 0, &HOME).unwrap();
        let b = method(7).plan(&s, &t, 0, &HOME).unwrap();
        assert_eq!(a.0, b.0);
        assert_eq!(a.2, b.2);
    });
}
