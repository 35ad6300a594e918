//! The adaptive method's repair rollout runs the real-time core's own path
//! generator: its points are the points `rt_core::controller::certify`
//! generates for the same one-segment policy plan, it is deterministic for
//! a seed, and the twin's screen, the step budget and a rejoin end it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use twinarm_host::env::{EnvConfig, TaskPool};
use twinarm_host::methods::core_rollout::{CoreRollout, RolloutEnd, RolloutOutcome, run_core_rollout};
use twinarm_host::planner::{HOME, IkMethod};
use twinarm_host::twin::{Twin, TwinConfig};
use twinarm_rt_core::controller::{PathItem, certify};
use twinarm_rt_core::policy::Int8Policy;
use twinarm_shared::{
    Cube, JAKA_ZU3, JointVector, Method, Obstacle, PAPER_CELL, Phase, Plan, PlanSegment, PolicyCurriculum,
    PolicySegment, Scene, Segment,
};

fn policy() -> Box<Int8Policy> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/adaptive_approach.int8.onnx");
    let bytes = twinarm_host::onnx::blob_from_onnx_file(&path).unwrap();
    let mut p = Box::new(Int8Policy::ZERO);
    p.decode_into(&bytes).unwrap();
    p
}

/// A cube the shipped approach policy reaches from the first hand-over point.
const CUBE_XY_M: [f32; 2] = [0.0, 0.36];

/// The cube between the paper's obstacles, and `obstacles` more.
fn scene(obstacles: &[[f32; 2]]) -> Scene {
    let mut s = Scene::default();
    for o in PAPER_CELL.paper_obstacles_xy_m {
        s.obstacles.push(Obstacle::at(o, 0.0)).unwrap();
    }
    s.cubes
        .push(Cube {
            id: 0,
            xy_m: CUBE_XY_M,
            yaw_rad: 0.0,
        })
        .unwrap();
    for o in obstacles {
        s.obstacles.push(Obstacle::at(*o, 0.0)).unwrap();
    }
    s
}

fn twin(s: &Scene) -> Twin {
    Twin::new(&JAKA_ZU3, &PAPER_CELL, s, TwinConfig::default()).unwrap()
}

/// A rollout of the scene's cube from 60 % of the way along the
/// IK approach move (the planner's first hand-over point).
fn rollout_spec(seed: u64, stochastic: bool) -> (IkMethod, CoreRollout) {
    let s = scene(&[]);
    let ik = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
    let planned = ik.plan(&s, 0, &HOME).unwrap();
    let q_pre = planned
        .trajectory
        .iter()
        .rfind(|p| p.phase == Phase::Approach)
        .unwrap()
        .joints;
    let mut p1 = HOME;
    for (v, (a, b)) in p1.rad.iter_mut().zip(HOME.rad.iter().zip(q_pre.rad.iter())) {
        *v = a + (b - a) * 0.6;
    }
    let pool = TaskPool::for_plan(&JAKA_ZU3, &PAPER_CELL, &s, 0, &planned).unwrap();
    let snapshot = pool.tasks()[0].snapshot;
    let env = EnvConfig::load(&EnvConfig::shipped_path()).unwrap();
    let spec = CoreRollout {
        start: p1,
        snapshot,
        cube: 0,
        opening_m: ik.geometry().approach_opening_m,
        goal_m: snapshot.goal_m,
        goal_joints_rad: snapshot.goal_joints_rad,
        tolerance_m: env.grab.distance_m,
        max_steps: env.approach.max_steps,
        seed,
        stochastic,
    };
    (ik, spec)
}

/// The points the core generates for the rollout's plan, unscreened.
fn core_points(ik: &IkMethod, policy: &Int8Policy, spec: &CoreRollout) -> (Vec<JointVector>, bool) {
    let mut plan = Plan {
        cube_id: spec.cube,
        start: spec.start,
        segments: heapless::Vec::new(),
        trajectory_digest: 0,
    };
    plan.segments
        .push(PlanSegment {
            segment: Segment::Policy(PolicySegment {
                goal_m: spec.goal_m,
                goal_joints_rad: spec.goal_joints_rad,
                tolerance_m: spec.tolerance_m,
                curriculum: PolicyCurriculum::Approach,
                seed: spec.seed,
                max_steps: spec.max_steps,
                stochastic: spec.stochastic,
            }),
            made_by: Method::Policy,
            phase: Phase::Approach,
        })
        .unwrap();
    let mut points = Vec::new();
    let r = certify(
        &plan,
        &spec.snapshot,
        ik.solver(),
        &[Some(policy), None, None],
        false,
        |item| {
            if let PathItem::Point(q) = item {
                points.push(*q);
            }
            true
        },
    );
    points.remove(0); // the plan's start, P1
    (points, r.is_ok())
}

#[test]
fn the_rollout_is_the_cores_own_path_and_reaches_the_cube() {
    let p = policy();
    let (ik, spec) = rollout_spec(7, false);
    let s = scene(&[]);
    let RolloutOutcome {
        points: path,
        end,
        closest_goal_m,
    } = run_core_rollout(ik.solver(), &p, &twin(&s), &spec, 4, &|_| None).unwrap();
    assert_eq!(end, RolloutEnd::Reached, "{} steps", path.len());
    // it ended within the tolerance of the goal, which no point before the last was
    let tcp = |q: &JointVector| (ik.solver().chain().tcp(q).t - nalgebra::Vector3::from(spec.goal_m)).norm();
    assert!(closest_goal_m <= spec.tolerance_m && closest_goal_m == tcp(&path[path.len() - 1]));
    assert!(path[..path.len() - 1].iter().all(|q| tcp(q) > spec.tolerance_m));
    assert!(path.len() >= 10, "{} steps", path.len());
    let (core, ok) = core_points(&ik, &p, &spec);
    assert!(ok);
    assert_eq!(path, core);
    // one degree per joint per decision
    let mut last = spec.start;
    for q in &path {
        for (a, b) in q.rad.iter().zip(last.rad.iter()) {
            assert!((a - b).abs() <= twinarm_shared::JOINT_STEP_RAD * 1.0001);
        }
        last = *q;
    }
}

#[test]
fn rollouts_are_deterministic_for_a_seed_and_seeds_differ() {
    let p = policy();
    let s = scene(&[]);
    let t = twin(&s);
    let (ik, a) = rollout_spec(3, true);
    let first = run_core_rollout(ik.solver(), &p, &t, &a, 4, &|_| None).unwrap();
    let again = run_core_rollout(ik.solver(), &p, &t, &a, 4, &|_| None).unwrap();
    assert_eq!(first, again);
    let (_, b) = rollout_spec(4, true);
    let other = run_core_rollout(ik.solver(), &p, &t, &b, 4, &|_| None).unwrap();
    assert_ne!(first.points, other.points);
    assert_eq!(core_points(&ik, &p, &a).0[..first.points.len()], first.points[..]);
}

#[test]
fn the_twin_the_budget_and_a_rejoin_end_a_rollout() {
    let p = policy();
    let (ik, spec) = rollout_spec(7, false);
    let free = run_core_rollout(ik.solver(), &p, &twin(&scene(&[])), &spec, 4, &|_| None)
        .unwrap()
        .points;
    // obstacles the policy does not see (its snapshot is the plain scene's)
    // just beside the cube: the fingers reach it on the way down
    let c = CUBE_XY_M;
    let walled = scene(&[[c[0] + 0.046, c[1]], [c[0] - 0.046, c[1]]]);
    let RolloutOutcome { points: hit, end, .. } =
        run_core_rollout(ik.solver(), &p, &twin(&walled), &spec, 4, &|_| None).unwrap();
    assert!(
        matches!(&end, RolloutEnd::Collision(pair) if pair.contains("obstacle")),
        "{end:?}"
    );
    assert!(hit.len() < free.len());
    assert_eq!(hit[..], free[..hit.len()]);
    // the budget
    let short = CoreRollout { max_steps: 3, ..spec };
    let r = run_core_rollout(ik.solver(), &p, &twin(&scene(&[])), &short, 4, &|_| None).unwrap();
    assert_eq!((r.points.len(), r.end), (3, RolloutEnd::Timeout));
    // a rejoin found at the eighth point
    let r = run_core_rollout(ik.solver(), &p, &twin(&scene(&[])), &spec, 4, &|q| {
        (*q == free[7]).then_some(42)
    })
    .unwrap();
    assert_eq!((r.points.len(), r.end), (8, RolloutEnd::Rejoined(42)));
}
