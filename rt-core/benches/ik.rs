//! CCD IK: full-pose solves to tolerance for fixed targets in the picking and
//! place areas (docs/cell-facts.md, "The cell"); the same over drawn targets within and
//! beyond tool-down reach (the split of `twinarm bench ik`); and one
//! warm-started fixed-budget step.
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
/// `pick/beyond-cone` is out of reach within the tilt cone: a search that
/// finds nothing, bounded by `IkConfig::max_sweeps_per_solve`.
const TARGETS: [(&str, [f32; 3], f32); 8] = [
    ("pick/centre", [0.0, 0.45, 0.03], 0.0),
    ("pick/readme", [0.1, 0.45, 0.05], 30.0),
    ("pick/near-left", [-0.2, 0.37, 0.04], -45.0),
    ("pick/far-right-high", [0.2, 0.52, 0.2], 60.0),
    ("place/target", [0.0, -0.5, 0.06], 0.0),
    ("place/above", [0.03, -0.47, 0.15], 20.0),
    ("place/low-from-home", [0.0356, -0.5299, 0.0422], -151.0),
    ("pick/beyond-cone", [-0.2433, 0.5462, 0.2995], -2.0),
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

/// SplitMix64, as `twinarm bench ik` draws its targets.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// Targets drawn as `twinarm bench ik` draws them (3 in 4 in the picking
/// area, the 4th in the place disc, TCP 2-30 cm up, yaw uniform), split into
/// those within and beyond reach with the tool straight down.
fn drawn_targets(solver: &IkSolver, count: u64) -> (Vec<PoseTarget>, Vec<PoseTarget>) {
    use core::f64::consts::{PI, TAU};
    let mut rng = SplitMix64(1);
    let (mut within, mut beyond) = (Vec::new(), Vec::new());
    for i in 0..count {
        let (x, y) = if i % 4 == 3 {
            let r = 0.05 * rng.next_f64().sqrt();
            let a = rng.uniform(0.0, TAU);
            (r * a.cos(), -0.5 + r * a.sin())
        } else {
            (rng.uniform(-0.25, 0.25), rng.uniform(0.35, 0.55))
        };
        let z = rng.uniform(0.02, 0.30);
        let yaw = rng.uniform(-PI, PI);
        let t = PoseTarget::tool_down([x as f32, y as f32, z as f32], yaw as f32);
        if solver.tool_down_excess_m(&t.position_m).unwrap_or(0.0) <= 0.0 {
            within.push(t);
        } else {
            beyond.push(t);
        }
    }
    (within, beyond)
}

fn solve_pose_split(c: &mut Criterion) {
    let solver = solver();
    let (within, beyond) = drawn_targets(&solver, 1000);
    let mut group = c.benchmark_group("ik/solve_pose_drawn");
    for (name, targets) in [("reachable", within), ("unreachable", beyond)] {
        let converged = targets
            .iter()
            .filter(|t| solver.solve_pose(t, &HOME).is_ok_and(|r| r.converged))
            .count();
        eprintln!(
            "ik/solve_pose_drawn/{name}: {} targets, {converged} converge; one iteration solves them all",
            targets.len()
        );
        group.bench_function(name, |b| {
            b.iter(|| {
                for t in &targets {
                    let _ = black_box(solver.solve_pose(black_box(t), black_box(&HOME)));
                }
            })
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

criterion_group!(benches, solve_pose, solve_pose_split, step_pose);
criterion_main!(benches);
