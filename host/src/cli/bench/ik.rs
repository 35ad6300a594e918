//! `twinarm bench ik`: times full-pose IK over random targets in the cell's
//! reachable workspace and prints the figures, over all targets and apart
//! for those within and beyond reach with the tool straight down.

use core::f64::consts::{PI, TAU};
use std::io::{self, Write};
use std::time::Instant;

use serde::Serialize;
use twinarm_rt_core::PoseTarget;
use twinarm_shared::RobotModel;

use super::two_decimals;
use crate::cli::ik::{self, HOME, SeedSource};
use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::sampling::SplitMix64;
use crate::stats::quantile;

/// The picking area of the cell (docs/cell-facts.md, "The cell"): x range, metres.
const PICK_X_M: (f64, f64) = (-0.25, 0.25);
/// The picking area of the cell: y range, metres.
const PICK_Y_M: (f64, f64) = (0.35, 0.55);
/// The place target of the cell, 50 cm behind the robot, metres.
const PLACE_CENTRE_M: (f64, f64) = (0.0, -0.50);
/// Success radius around the place target, metres: targets are drawn in this disc.
const PLACE_RADIUS_M: f64 = 0.05;
/// TCP heights: from just above the table to 0.3 m, metres.
const HEIGHT_M: (f64, f64) = (0.02, 0.30);
/// Every `PLACE_EVERY`-th sample is in the place area, the others in the picking area.
const PLACE_EVERY: u64 = 4;
/// Largest `--samples`, to bound run time and memory.
const MAX_SAMPLES: u64 = 10_000_000;

/// Arguments of `twinarm bench ik`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchIkArgs {
    /// Number of IK targets to solve
    #[arg(long, value_name = "N", default_value_t = 1000,
          value_parser = clap::value_parser!(u64).range(1..=MAX_SAMPLES))]
    samples: u64,
    /// Seed of the random targets (SplitMix64); equal seeds draw equal targets
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
}

/// What `twinarm bench ik` prints.
#[derive(Debug, Serialize)]
struct BenchIkJson {
    samples: u64,
    /// The `--seed` of the draws.
    seed: u64,
    /// Share of samples that converged.
    success_rate: f64,
    /// Median wall-clock time of one `solve_pose`, microseconds.
    median_us: f64,
    /// 99th percentile (nearest rank) of the same, microseconds.
    p99_us: f64,
    /// Largest TCP position error over all samples, converged or not, metres.
    max_position_error_m: f32,
    /// Share of samples whose solution tilted the tool off vertical.
    tilted_rate: f64,
    /// Median CCD sweeps per solve.
    median_iterations: u32,
    /// Largest wall-clock time of one `solve_pose`, microseconds.
    max_us: f64,
    /// The targets within reach with the tool straight down (the closed-form
    /// tool-down geometry: `IkSolver::tool_down_excess_m` <= 0).
    reachable: SplitJson,
    /// The targets beyond that reach (a tilt is needed, or nothing reaches them).
    unreachable: SplitJson,
}

/// The figures of one share of the targets.
#[derive(Debug, Serialize)]
struct SplitJson {
    samples: u64,
    /// Of those, how many converged.
    converged: u64,
    /// Of those, how many converged with the tool tilted.
    tilted: u64,
    /// Median wall-clock time of one `solve_pose`, microseconds.
    median_us: f64,
    /// 99th percentile (nearest rank) of the same, microseconds.
    p99_us: f64,
    /// Largest of the same, microseconds.
    max_us: f64,
    /// Largest tilt of a converged solve, degrees.
    max_tilt_deg: f64,
}

/// The figures of the solves `(time us, converged, tilted, tilt rad)`.
fn split(mut solves: Vec<(f64, bool, bool, f32)>) -> SplitJson {
    solves.sort_by(|a, b| a.0.total_cmp(&b.0));
    let times: Vec<f64> = solves.iter().map(|s| s.0).collect();
    SplitJson {
        samples: solves.len() as u64,
        converged: solves.iter().filter(|s| s.1).count() as u64,
        tilted: solves.iter().filter(|s| s.1 && s.2).count() as u64,
        median_us: two_decimals(quantile(&times, 0.5).unwrap_or(0.0)),
        p99_us: two_decimals(quantile(&times, 0.99).unwrap_or(0.0)),
        max_us: two_decimals(times.last().copied().unwrap_or(0.0)),
        max_tilt_deg: solves
            .iter()
            .filter(|s| s.1)
            .map(|s| f64::from(s.3).to_degrees())
            .fold(0.0, f64::max),
    }
}

/// One benchmark target: TCP position (m) and cube yaw (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Target {
    position_m: [f32; 3],
    yaw_rad: f32,
}

/// Draws target `index`: the picking area for 3 of 4 indices, the place disc
/// for the 4th; height and yaw uniform.
fn draw(rng: &mut SplitMix64, index: u64) -> Target {
    let (x, y) = if index % PLACE_EVERY == PLACE_EVERY - 1 {
        // uniform over the disc: radius from the square root of a uniform draw
        let r = PLACE_RADIUS_M * rng.next_f64().sqrt();
        let a = rng.uniform(0.0, TAU);
        (PLACE_CENTRE_M.0 + r * a.cos(), PLACE_CENTRE_M.1 + r * a.sin())
    } else {
        (rng.uniform(PICK_X_M.0, PICK_X_M.1), rng.uniform(PICK_Y_M.0, PICK_Y_M.1))
    };
    let z = rng.uniform(HEIGHT_M.0, HEIGHT_M.1);
    let yaw = rng.uniform(-PI, PI);
    Target {
        position_m: [x as f32, y as f32, z as f32],
        yaw_rad: yaw as f32,
    }
}

pub(crate) fn run(args: &BenchIkArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let solver = ik::solver(model)?;
    if cfg!(debug_assertions) {
        let _ = writeln!(
            io::stderr(),
            "twinarm: note: debug build; for timings run the release build"
        );
    }
    let n = usize::try_from(args.samples).map_err(|_| InputError::new("--samples", "too large"))?;
    let mut rng = SplitMix64::new(args.seed);
    let mut times_us = Vec::with_capacity(n);
    let mut iterations = Vec::with_capacity(n);
    let (mut converged, mut tilted, mut max_err) = (0_u64, 0_u64, 0.0_f32);
    let (mut within, mut beyond) = (Vec::new(), Vec::new());
    for i in 0..args.samples {
        let t = draw(&mut rng, i);
        let target = PoseTarget::tool_down(t.position_m, t.yaw_rad);
        let start = Instant::now();
        let r = solver.solve_pose(&target, &HOME);
        let elapsed = start.elapsed();
        let r = r.map_err(|e| ik::refused(e, SeedSource::Home))?;
        let us = elapsed.as_secs_f64() * 1e6;
        times_us.push(us);
        // a chain outside the closed form's family: every target counts as reachable
        let excess_m = solver.tool_down_excess_m(&t.position_m).unwrap_or(0.0);
        let share = if excess_m <= 0.0 { &mut within } else { &mut beyond };
        share.push((us, r.converged, r.tilted, r.tilt_rad));
        iterations.push(r.iterations);
        converged += u64::from(r.converged);
        tilted += u64::from(r.tilted);
        // a NaN error counts as the worst
        max_err = if r.position_error_m.is_nan() {
            f32::INFINITY
        } else {
            max_err.max(r.position_error_m)
        };
    }
    times_us.sort_by(f64::total_cmp);
    iterations.sort_unstable();
    let samples = args.samples as f64;
    let json = BenchIkJson {
        samples: args.samples,
        seed: args.seed,
        success_rate: converged as f64 / samples,
        median_us: two_decimals(quantile(&times_us, 0.5).unwrap_or(0.0)),
        p99_us: two_decimals(quantile(&times_us, 0.99).unwrap_or(0.0)),
        max_position_error_m: max_err,
        tilted_rate: tilted as f64 / samples,
        median_iterations: quantile(&iterations, 0.5).unwrap_or(0),
        max_us: two_decimals(times_us.last().copied().unwrap_or(0.0)),
        reachable: split(within),
        unreachable: split(beyond),
    };
    Output::json(&json, 0)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    #[test]
    fn draws_are_deterministic_and_three_in_four_are_in_the_picking_area() {
        let mut a = SplitMix64::new(5);
        let mut b = SplitMix64::new(5);
        let mut pick = 0;
        for i in 0..4000 {
            let t = draw(&mut a, i);
            assert_eq!(t, draw(&mut b, i));
            let [x, y, z] = t.position_m.map(f64::from);
            assert!((HEIGHT_M.0..=HEIGHT_M.1).contains(&z));
            assert!((-PI as f32..=PI as f32).contains(&t.yaw_rad));
            if i % 4 == 3 {
                let d = ((x - PLACE_CENTRE_M.0).powi(2) + (y - PLACE_CENTRE_M.1).powi(2)).sqrt();
                assert!(d <= PLACE_RADIUS_M + 1e-6, "place target {d} m from the centre");
            } else {
                assert!((PICK_X_M.0..=PICK_X_M.1).contains(&x) && (PICK_Y_M.0..=PICK_Y_M.1).contains(&y));
                pick += 1;
            }
        }
        assert_eq!(pick, 3000);
    }

    #[test]
    fn a_split_counts_its_solves_and_orders_their_times() {
        let s = split(vec![
            (3.0, true, false, 0.0),
            (1.0, true, true, 0.1),
            (2.0, false, true, 0.3),
        ]);
        assert_eq!((s.samples, s.converged, s.tilted), (3, 2, 1));
        assert_eq!((s.median_us, s.p99_us, s.max_us), (2.0, 3.0, 3.0));
        assert!((s.max_tilt_deg - 0.1_f64.to_degrees()).abs() < 1e-4, "{s:?}");
        let empty = split(Vec::new());
        assert_eq!((empty.samples, empty.max_us), (0, 0.0));
    }

    #[test]
    fn quantile_is_the_nearest_rank() {
        let v: Vec<u32> = (1..=100).collect();
        assert_eq!(quantile(&v, 0.5), Some(50));
        assert_eq!(quantile(&v, 0.99), Some(99));
        assert_eq!(quantile(&v, 1.0), Some(100));
        assert_eq!(quantile(&[7], 0.99), Some(7));
        assert_eq!(quantile::<u32>(&[], 0.5), None);
    }
}
