//! The adaptive method on hand-built and standard scenes: where the policy
//! takes over and hands back (P1 and P4 both certified clear, P1 before
//! the IK collision and P4 after it), continuity of the fused path, the
//! core regenerating its digest, a walled-in cube failing with the specific
//! error and no plan, and determinism for a seed.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use twinarm_host::env::{EnvConfig, TaskPool};
use twinarm_host::methods::{AdaptiveError, AdaptiveMethod, RepairReport};
use twinarm_host::planner::{GraspChoice, HOME, PlannedTask, first_clear_grasp};
use twinarm_host::planner::{Screening, screen};
use twinarm_host::twin::{Grasp, Twin, TwinConfig, TwinState};
use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::{
    Cube, GripperCommand, JAKA_ZU3, JOINT_STEP_RAD, JointVector, Method, Obstacle, PAPER_CELL, Phase, Scene, Segment,
};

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
        s.obstacles.push(Obstacle::at(*o, 0.0)).unwrap();
    }
    s
}

/// Runs `f` on a thread with a planning stack ([`twinarm_host::plan_stack`]).
fn on_big_stack(f: impl FnOnce() + Send + 'static) {
    twinarm_host::plan_stack::on_plan_stack(f).unwrap();
}

fn twin(s: &Scene) -> Twin {
    Twin::new(&JAKA_ZU3, &PAPER_CELL, s, TwinConfig::default()).unwrap()
}

/// The cube of the standard group 3 the fixture repairs.
const CUBE: u8 = 1;

/// The standard group 3, cube 1, as the experiment meets it: cube 0 picked
/// from home and gone, the arm where that task ended (over the place
/// target). The IK path's swing to the pre-grasp hits an obstacle and no
/// grasp's IK path is clear from there; the policy repairs it. (From home,
/// every cube of groups 1-20 with a clear grasp is planned by IK alone.)
/// Returns the scene, the start, the method, the fused plan and the report.
fn repaired() -> (Scene, JointVector, AdaptiveMethod, PlannedTask, RepairReport) {
    let m = method(1);
    let (s, start) = after_the_first_task(&m, 3);
    let (p, screened, r) = m.plan(&s, &twin(&s), CUBE, &start).unwrap();
    assert!(matches!(screened, Screening::Clear { .. }));
    assert!(r.needed && r.tries >= 1 && r.policy_steps >= 1, "{r:?}");
    (s, start, m, p, r)
}

/// The standard group `group` after its first task: the scene without cube 0, and where `m`'s plan of it ended.
fn after_the_first_task(m: &AdaptiveMethod, group: u64) -> (Scene, JointVector) {
    let mut s =
        twinarm_host::scene_gen::generate(&PAPER_CELL, group, twinarm_host::scene_gen::SceneMode::Paper).unwrap();
    let (first, _, _) = m.plan(&s, &twin(&s), 0, &HOME).unwrap();
    s.cubes.retain(|c| c.id != 0);
    (s, first.trajectory.last().unwrap().joints)
}

/// P1 (before the IK collision, or on the home line) and P4 (on the IK
/// descent) of the repair `fused` of cube `cube` from `start`, both
/// certified with clearance; from P4 on the fused path is the IK path.
fn assert_hands_over_around_the_collision(
    s: &Scene,
    start: JointVector,
    m: &AdaptiveMethod,
    fused: &PlannedTask,
    r: &RepairReport,
    cube: u8,
) {
    let t = twin(s);
    let grasp = GraspChoice {
        quarter_turns: r.grasp_turns,
        high: r.grasp_high,
        offset_mm: r.grasp_offset_mm,
    };
    let ik = m.ik().plan_grasp(s, cube, &start, grasp).unwrap();
    let Screening::Collision { collision, phase } = screen(&t, &ik).unwrap() else {
        panic!("the IK path of this task must collide");
    };
    assert_eq!(phase, Phase::Approach);
    let open = m.ik().geometry().approach_opening_m;
    let free = |q| TwinState::new(q, open).with_grasp(Grasp::Free);
    let policy_at = fused.trajectory.iter().position(|p| p.phase == Phase::Grasp).unwrap();
    let p1 = fused.trajectory[policy_at - 1].joints;
    // P1: before the collision on the IK approach move, or on the line
    // from home to the pre-grasp (where the approach policy is trained to start)
    let u = r.handover_fraction.unwrap();
    let pre = ik.trajectory.iter().rposition(|p| p.phase == Phase::Approach).unwrap();
    let from = if r.handover_from_home { HOME } else { start };
    if !r.handover_from_home {
        assert!(
            u < collision.s,
            "hand-over {u} is not before the collision at {}",
            collision.s
        );
    }
    for j in 0..6 {
        let want = from.rad[j] + (ik.trajectory[pre].joints.rad[j] - from.rad[j]) * u;
        assert!(
            (p1.rad[j] - want).abs() < 1e-5,
            "P1 joint {j}: {} against {want}",
            p1.rad[j]
        );
    }
    // the prefix up to P1 is certified, with clearance
    let prefix = t.certify_path(&[free(start), free(p1)]).unwrap();
    assert!(prefix.min_clearance_m > 0.0);
    // P4: the fused path rejoins the IK trajectory at one of its descent points (or the grasp)
    let close = ik.trajectory.iter().position(|p| p.held_cube == Some(cube)).unwrap();
    let rejoined = fused
        .trajectory
        .iter()
        .position(|p| ik.trajectory[pre..close].iter().any(|q| q.joints == p.joints))
        .expect("the fused path never meets the IK descent");
    assert!(rejoined > policy_at);
    // and from P4 on, the fused path is the IK path
    let fused_close = fused.trajectory.iter().position(|p| p.held_cube == Some(cube)).unwrap();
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
}

#[test]
fn the_policy_takes_over_before_the_ik_collision_and_hands_back_after_it_both_points_clear() {
    on_big_stack(|| {
        let (s, start, m, fused, r) = repaired();
        assert_hands_over_around_the_collision(&s, start, &m, &fused, &r, CUBE);
    });
}

#[test]
fn on_a_hand_built_scene_the_hand_over_points_clear_the_obstacles() {
    on_big_stack(|| {
        // the paper's two obstacles and one cube, its centre 6 cm beside and
        // 7 cm in front of obstacle 0's; the arm stands where placing a cube
        // from the open side of the picking area ended (over the place target)
        let m = method(1);
        let done = scene(&[([0.2, 0.5], 0.0)], &[]);
        let start = m.ik().plan(&done, 0, &HOME).unwrap().trajectory.last().unwrap().joints;
        let s = scene(&[([-0.16, 0.38], 0.0)], &PAPER_CELL.paper_obstacles_xy_m);
        let (fused, screened, r) = m.plan(&s, &twin(&s), 0, &start).unwrap();
        assert!(matches!(screened, Screening::Clear { .. }));
        assert!(r.needed && r.policy_steps >= 1, "{r:?}");
        assert_hands_over_around_the_collision(&s, start, &m, &fused, &r, 0);
    });
}

#[test]
fn the_fused_path_is_continuous_and_the_core_regenerates_its_digest() {
    on_big_stack(|| {
        let (s, _, m, fused, _) = repaired();
        // consecutive points of the policy's part, from P1 on, are at most
        // the shortcut span of one-degree steps apart
        let bound = 32.0 * JOINT_STEP_RAD + 1e-4;
        let mut last = fused.plan.start;
        let mut seams = Vec::new();
        for seg in &fused.plan.segments {
            let waypoints = match &seg.segment {
                Segment::Joint { waypoints } => waypoints,
                // up to the close: the repaired span
                Segment::Gripper {
                    command: GripperCommand::Close,
                } => break,
                _ => continue,
            };
            if seg.made_by == Method::Policy {
                for q in waypoints {
                    for (a, b) in last.rad.iter().zip(q.rad.iter()) {
                        assert!(
                            (a - b).abs() <= bound,
                            "a jump of {} rad inside the policy part",
                            (a - b).abs()
                        );
                    }
                    last = *q;
                }
            } else {
                if let Some(first) = waypoints.first() {
                    seams.push((last, *first));
                }
                last = *waypoints.last().unwrap();
            }
        }
        // the seams (start to P1, the policy's end back to P4) are certified
        // joint moves with clearance, held to the limits like any move
        let open = m.ik().geometry().approach_opening_m;
        let free = |q| TwinState::new(q, open).with_grasp(Grasp::Free);
        let t = twin(&s);
        assert!(seams.len() >= 2, "{seams:?}");
        for (a, b) in &seams {
            assert!(JAKA_ZU3.within_limits(a) && JAKA_ZU3.within_limits(b));
            assert!(t.certify_path(&[free(*a), free(*b)]).unwrap().min_clearance_m > 0.0);
        }
        // every move of the whole path, seams included, is certified by the twin
        assert!(matches!(screen(&twin(&s), &fused).unwrap(), Screening::Clear { .. }));
        // the core, generating the path as it will execute it, gets the same points and digest
        let pool = TaskPool::for_plan(&JAKA_ZU3, &PAPER_CELL, &s, CUBE, &fused).unwrap();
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
            // four quarter turns at the standard and at the high grasp, centred and 4 mm to either side
            AdaptiveError::NoClearGrasp { grasps, .. } => assert_eq!(*grasps, 24),
            other => panic!("expected NoClearGrasp, got {other:?}"),
        }
        let text = err.to_string();
        assert!(text.contains("no clear grasp") && text.contains("24 grasps"), "{text}");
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
fn an_off_centre_grasp_picks_a_cube_no_centred_grasp_clears_and_places_it_on_the_target() {
    on_big_stack(|| {
        // the standard group 10 after its first task: at cube 1 (1 cm from
        // obstacle 0) every centred grasp's fingers hit the obstacle
        let m = method(1);
        let (s, start) = after_the_first_task(&m, 10);
        let t = twin(&s);
        let (p, screened, r) = m.plan(&s, &t, 1, &start).unwrap();
        assert!(r.needed && r.grasp_offset_mm != 0, "{r:?}");
        let Screening::Clear { placed, .. } = screened else {
            panic!("not certified");
        };
        // the held cube's centre lands on the place target, though the TCP held it off-centre
        let e = ((placed.xy_m[0] - PAPER_CELL.place_xy_m[0]).powi(2)
            + (placed.xy_m[1] - PAPER_CELL.place_xy_m[1]).powi(2))
        .sqrt();
        assert!(e < 1e-4, "placed {} mm off", e * 1e3);
        // and no centred grasp's IK path is clear from the pre-grasp on
        for grasp in twinarm_host::planner::GRASPS {
            if let Ok(ik) = m.ik().plan_grasp(&s, 1, &start, grasp) {
                assert!(
                    !matches!(
                        twinarm_host::planner::screen_from_pre_grasp(&t, &ik).unwrap(),
                        Screening::Clear { .. }
                    ),
                    "{grasp:?} is clear"
                );
            }
        }
        assert_eq!(p.plan.cube_id, 1);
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
        // a task the policy repairs, so the seeded tries are part of the plan
        let (s, start) = after_the_first_task(&method(7), 3);
        let t = twin(&s);
        let a = method(7).plan(&s, &t, CUBE, &start).unwrap();
        let b = method(7).plan(&s, &t, CUBE, &start).unwrap();
        assert!(a.2.policy_steps > 0, "{:?}", a.2);
        assert_eq!(a.0, b.0);
        assert_eq!(a.2, b.2);
    });
}
