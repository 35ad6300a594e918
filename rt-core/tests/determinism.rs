//! Replay must be bit-exact (docs/design.md: `twinarm-rt` regenerates the joint
//! trajectory the host certified): the same request gives the same bits, on
//! the same solver, on a fresh solver, and on another thread.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use core::f32::consts::FRAC_PI_2;

use twinarm_rt_core::{Chain, IkConfig, IkResult, IkSolver, IkState, PoseTarget};
use twinarm_shared::{JAKA_ZU3, JointVector};

/// MoveIt's pose_1 turned to face the picking area (+y): the CLI's default seed.
const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);

/// Picking area, place area, a far corner that needs a tilt, and an unreachable point.
const TARGETS: [([f32; 3], f32); 6] = [
    ([0.1, 0.45, 0.05], 0.5),
    ([-0.2, 0.37, 0.04], -0.8),
    ([0.0, 0.45, 0.25], 1.2),
    ([0.0, -0.5, 0.06], 0.0),
    ([0.25, 0.55, 0.04], 0.3),
    ([0.9, 0.0, 0.1], 0.0),
];

fn solver() -> IkSolver {
    IkSolver::new(Chain::new(&JAKA_ZU3).unwrap(), IkConfig::default())
}

/// Every field of a result as exact bits.
fn bits(r: &IkResult) -> ([u32; 6], [u32; 3], u32, bool, bool) {
    (
        r.joints.rad.map(f32::to_bits),
        [
            r.position_error_m.to_bits(),
            r.orientation_error_rad.to_bits(),
            r.tilt_rad.to_bits(),
        ],
        r.iterations,
        r.converged,
        r.tilted,
    )
}

fn state_bits(s: &IkState) -> ([u32; 6], u32) {
    (s.joints.rad.map(f32::to_bits), s.iterations)
}

#[test]
fn solving_the_same_pose_twice_gives_identical_bits() {
    let solver = solver();
    for (p, yaw) in TARGETS {
        let t = PoseTarget::tool_down(p, yaw);
        let a = solver.solve_pose(&t, &HOME).unwrap();
        let b = solver.solve_pose(&t, &HOME).unwrap();
        assert_eq!(bits(&a), bits(&b), "solve_pose {p:?}");
        let c = solver.solve_position(&p, Some(yaw), &HOME).unwrap();
        let d = solver.solve_position(&p, Some(yaw), &HOME).unwrap();
        assert_eq!(bits(&c), bits(&d), "solve_position {p:?}");
    }
}

#[test]
fn a_fresh_solver_gives_identical_bits() {
    let (first, second) = (solver(), solver());
    for (p, yaw) in TARGETS {
        let t = PoseTarget::tool_down(p, yaw);
        assert_eq!(
            bits(&first.solve_pose(&t, &HOME).unwrap()),
            bits(&second.solve_pose(&t, &HOME).unwrap())
        );
    }
}

#[test]
fn another_thread_gives_identical_bits() {
    let here: Vec<_> = TARGETS
        .iter()
        .map(|&(p, yaw)| bits(&solver().solve_pose(&PoseTarget::tool_down(p, yaw), &HOME).unwrap()))
        .collect();
    let there = std::thread::spawn(|| {
        TARGETS
            .iter()
            .map(|&(p, yaw)| bits(&solver().solve_pose(&PoseTarget::tool_down(p, yaw), &HOME).unwrap()))
            .collect::<Vec<_>>()
    })
    .join()
    .unwrap();
    assert_eq!(here, there);
}

#[test]
fn pose_steps_from_the_same_state_give_identical_bits() {
    let solver = solver();
    for (p, yaw) in TARGETS {
        let t = PoseTarget::tool_down(p, yaw);
        let mut a = IkState::new(HOME);
        let mut b = IkState::new(HOME);
        // a trajectory of steps, as the fixed-step controller runs it
        for step in 0..20 {
            let ra = solver.step_pose(&mut a, &t).unwrap();
            let rb = solver.step_pose(&mut b, &t).unwrap();
            assert_eq!(bits(&ra), bits(&rb), "step {step} towards {p:?}");
            assert_eq!(state_bits(&a), state_bits(&b), "state after step {step} towards {p:?}");
        }
    }
}

#[test]
fn position_steps_from_the_same_state_give_identical_bits() {
    let solver = solver();
    for (p, yaw) in TARGETS {
        let mut a = IkState::new(HOME);
        let mut b = IkState::new(HOME);
        for step in 0..20 {
            let ra = solver.step_position(&mut a, &p, Some(yaw)).unwrap();
            let rb = solver.step_position(&mut b, &p, Some(yaw)).unwrap();
            assert_eq!(bits(&ra), bits(&rb), "step {step} towards {p:?}");
            assert_eq!(state_bits(&a), state_bits(&b), "state after step {step} towards {p:?}");
        }
    }
}

#[test]
fn a_step_result_matches_the_state_it_leaves() {
    let solver = solver();
    let t = PoseTarget::tool_down([0.1, 0.45, 0.05], 0.5);
    let mut s = IkState::new(HOME);
    let r = solver.step_pose(&mut s, &t).unwrap();
    assert_eq!(r.joints.rad.map(f32::to_bits), s.joints.rad.map(f32::to_bits));
    assert_eq!(r.iterations, s.iterations);
}
