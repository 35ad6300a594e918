//! The control-step path allocates nothing: forward kinematics, one IK step
//! (full-pose and position-only), and whole solves, under a counting global
//! allocator (after copper's `error_display_allocations.rs`).
//!
//! Only the measuring thread is counted (a thread-local flag), so the test
//! harness' other threads cannot disturb a count; measured sections are
//! serialised, because the counter itself is shared.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
// A test of std's allocator hooks: std is the point here.
#![allow(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

use std::f32::consts::FRAC_PI_2;
use std::hint::black_box;
use std::sync::PoisonError;
use std::sync::atomic::Ordering;

use twinarm_rt_core::{Chain, IkConfig, IkSolver, IkState, PoseTarget};
use twinarm_shared::{JAKA_ZU3, JointVector};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;

use counting_alloc::{ALLOCATIONS, COUNTING, MEASURING};

/// Runs `f` with counting on for this thread; returns the allocations it made.
fn allocations_during<R>(f: impl FnOnce() -> R) -> usize {
    let _one_at_a_time = MEASURING.lock().unwrap_or_else(PoisonError::into_inner);
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    black_box(f());
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

/// MoveIt's pose_1 turned to face the picking area (+y): the CLI's default seed.
const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);

fn solver() -> IkSolver {
    IkSolver::new(Chain::new(&JAKA_ZU3).unwrap(), IkConfig::default())
}

#[test]
fn counting_allocator_counts_a_vec_allocation_and_its_growth() {
    let n = allocations_during(|| {
        let mut v: Vec<u64> = Vec::with_capacity(1);
        v.extend(0..64);
        v
    });
    assert!(n >= 2, "expected an alloc and at least one realloc, counted {n}");
}

#[test]
fn counting_allocator_ignores_other_threads() {
    let mut spawned = None;
    let n = allocations_during(|| {
        // the spawn itself allocates on this thread; the Vec on the other does not count
        spawned = Some(std::thread::spawn(|| black_box(vec![0_u8; 1024]).len()));
    });
    assert!(n > 0, "spawning a thread allocates here");
    let on_other = allocations_during(|| spawned.take().map(|h| h.join().unwrap()));
    assert_eq!(on_other, 0, "the other thread's Vec was counted");
}

#[test]
fn chain_construction_allocates_nothing() {
    assert_eq!(allocations_during(|| Chain::new(&JAKA_ZU3)), 0);
}

#[test]
fn forward_kinematics_allocates_nothing() {
    let chain = Chain::new(&JAKA_ZU3).unwrap();
    let q = JointVector::from_rad([0.3, 1.0, -0.7, 2.0, 1.1, -0.4]);
    assert_eq!(allocations_during(|| chain.forward(black_box(&q))), 0);
    assert_eq!(allocations_during(|| chain.tcp(black_box(&HOME)).to_pose()), 0);
}

#[test]
fn one_pose_step_allocates_nothing() {
    let solver = solver();
    let target = PoseTarget::tool_down([0.1, 0.45, 0.05], 0.5);
    // cold (from home) and warm (from the converged joints a few mm away)
    let mut cold = IkState::new(HOME);
    assert_eq!(
        allocations_during(|| solver.step_pose(&mut cold, black_box(&target))),
        0
    );
    let near = solver
        .solve_pose(&PoseTarget::tool_down([0.1, 0.455, 0.05], 0.5), &HOME)
        .unwrap();
    let mut warm = IkState::new(near.joints);
    assert_eq!(
        allocations_during(|| solver.step_pose(&mut warm, black_box(&target))),
        0
    );
}

#[test]
fn one_position_step_allocates_nothing() {
    let solver = solver();
    let mut state = IkState::new(HOME);
    let target = [0.1, 0.45, 0.05];
    assert_eq!(
        allocations_during(|| solver.step_position(&mut state, black_box(&target), Some(0.5))),
        0
    );
    assert_eq!(
        allocations_during(|| solver.step_position(&mut state, black_box(&target), None)),
        0
    );
}

#[test]
fn full_solves_allocate_nothing_converged_tilted_or_unreachable() {
    let solver = solver();
    let targets = [
        [0.1, 0.45, 0.05],  // picking area, tool down
        [0.0, -0.5, 0.06],  // place target
        [0.25, 0.55, 0.04], // far corner: out of reach tool-down (docs/cell-facts.md, "Reach")
        [0.9, 0.0, 0.1],    // out of reach: every start is tried and fails
    ];
    for p in targets {
        let target = PoseTarget::tool_down(p, 0.3);
        assert_eq!(
            allocations_during(|| solver.solve_pose(black_box(&target), &HOME)),
            0,
            "solve_pose {p:?}"
        );
        let n = allocations_during(|| solver.solve_position(black_box(&p), Some(0.3), &HOME));
        assert_eq!(n, 0, "solve_position {p:?}");
    }
}

#[test]
fn refused_requests_allocate_nothing() {
    let solver = solver();
    let nan = PoseTarget::tool_down([f32::NAN, 0.45, 0.05], 0.0);
    let outside = JointVector::from_rad([0.0, 9.0, 0.0, 0.0, 0.0, 0.0]);
    let ok = PoseTarget::tool_down([0.1, 0.45, 0.05], 0.0);
    assert_eq!(allocations_during(|| solver.solve_pose(&nan, &HOME).map(|_| ())), 0);
    assert_eq!(allocations_during(|| solver.solve_pose(&ok, &outside).map(|_| ())), 0);
    let mut state = IkState::new(outside);
    assert_eq!(allocations_during(|| solver.step_pose(&mut state, &ok).map(|_| ())), 0);
}
