//! CCD IK: full-pose solves to tolerance for fixed targets in the picking and
//! place areas (cell-facts.md), and one warm-started fixed-budget step.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use core::f32::consts::FRAC_PI_2;
use core::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use twinarm_rt_core::{Chain, IkConfig, IkSolver, IkState, PoseTarget};
use twinarm_shared::{JAKA_ZU3, JointVector};

/// The home pose the CLI seeds from: over the picking area, tool down.
const HOME: JointVector = JointVector::from_rad([FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, 0.0]);

/// (name, TCP position m, cube yaw deg). Picking area x in [-0.25, 0.25],
/// y in [0.35, 0.55]; place target (0, -0.50); heights from grasp to transfer.
const TARGETS: [(&str, [f32; 3], f32); 6] = [
    ("pick/centre", [0.0, 0.45, 0.03], 0.0),
    ("pick/readme", [0.1, 0.45, 0.05], 30.0),
    ("pick/near-left", [-0.2, 0.37, 0.04], -45.0),
    ("pick/far-right-high", [0.2, 0.52, 0.2], 60.0),
    ("place/target", [0.0, -0.5, 0.06], 0.0),
    ("place/above", [0.03, -0.47, 0.15], 20.0),
];

fn solver() -> IkSolver {
    IkSolver::new(
        Chain::new(&JAKA_ZU3).expect("the built-in model is valid"),
        IkConfig::default(),
    )
}

fn solve_pose(c: &mut Criterion) {
    let solver = solver();
    let mut group = c.benchmark_group("ik/solve_pose");
    for (name, p, yaw_deg) in TARGETS {
        let target = PoseTarget::tool_down(p, yaw_deg.to_radians());
        // what is being timed: a converged solve, or a search that gave up
        let r = solver.solve_pose(&target, &HOME).expect("valid request");
        eprintln!(
            "ik/solve_pose/{name}: converged {}, {} sweeps, position error {:.2e} m, tilt {:.3} rad",
            r.converged, r.iterations, r.position_error_m, r.tilt_rad
        );
        group.bench_function(name, |b| {
            b.iter(|| solver.solve_pose(black_box(&target), black_box(&HOME)))
        });
    }
    group.finish();
}

fn step_pose(c: &mut Criterion) {
    let solver = solver();
    // Warm start: the solution for a target 5 mm away, as when the controller
    // tracks a Cartesian segment step by step.
    let from = PoseTarget::tool_down([0.1, 0.45, 0.05], 0.5);
    let to = PoseTarget::tool_down([0.1, 0.455, 0.05], 0.5);
    let warm = solver.solve_pose(&from, &HOME).expect("valid request");
    let start = IkState::new(warm.joints);
    c.bench_function("ik/step_pose/warm-5mm", |b| {
        b.iter(|| {
            let mut state = start;
            solver.step_pose(black_box(&mut state), black_box(&to))
        });
    });
    c.bench_function("ik/step_position/warm-5mm", |b| {
        b.iter(|| {
            let mut state = start;
            solver.step_position(black_box(&mut state), black_box(&to.position_m), Some(0.5))
        });
    });
}

criterion_group!(benches, solve_pose, step_pose);
criterion_main!(benches);
