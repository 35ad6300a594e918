//! `twinarm bench collision`: the twin's speed, per configuration check and
//! per certified pick-and-place path, on the standard groups' scenes.

use std::io::{self, Write};
use std::time::Instant;

use serde::Serialize;
use twinarm_shared::{JOINT_COUNT, JointVector, PAPER_CELL, RobotModel};

use crate::cli::bench::two_decimals;
use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::planner::{HOME, IkMethod};
use crate::planner::{Screening, screen};
use crate::sampling::SplitMix64;
use crate::scene_gen;
use crate::stats::quantile;
use crate::twin::{Twin, TwinConfig, TwinState};

/// Arguments of `twinarm bench collision`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchCollisionArgs {
    /// Random configurations to check (joint vectors within limits, uniform)
    #[arg(long, value_name = "N", default_value_t = 20_000,
          value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    samples: u64,
    /// Standard groups whose 7 tasks are planned (IK) and certified
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    groups: u64,
    /// Seed of the random configurations
    #[arg(long, value_name = "S", default_value_t = 1)]
    seed: u64,
}

#[derive(Debug, Serialize)]
struct BenchCollisionJson {
    configurations: u64,
    /// Share of the random configurations in collision.
    collision_rate: f64,
    /// `Twin::check` (least clearance over all pairs), median and p99, microseconds.
    check_median_us: f64,
    check_p99_us: f64,
    /// `Twin::collides` (yes/no), median and p99, microseconds.
    collides_median_us: f64,
    collides_p99_us: f64,
    /// Whole pick-and-place paths planned by IK and screened.
    paths: usize,
    /// Of them, certified collision-free.
    certified_paths: usize,
    /// Screening one whole path (certification to the end, or to the first
    /// collision), median and p95, microseconds.
    certify_path_median_us: f64,
    certify_path_p95_us: f64,
    /// The same for the certified paths only.
    certified_path_median_us: f64,
    /// Conservative-advancement steps per certified path, median.
    certified_path_steps_median: u32,
}

pub(crate) fn run(args: &BenchCollisionArgs, model: &RobotModel) -> Result<Output, CmdError> {
    if cfg!(debug_assertions) {
        let _ = writeln!(
            io::stderr(),
            "twinarm: note: debug build; for timings run the release build"
        );
    }
    let cell = PAPER_CELL;
    let scene = scene_gen::standard_group(&cell, 1).map_err(|e| InputError::new("--groups", e.to_string()))?;
    let twin = Twin::new(model, &cell, &scene, TwinConfig::default())
        .map_err(|e| InputError::new("--robot", e.to_string()))?;
    let mut rng = SplitMix64::new(args.seed);
    let (mut check_us, mut collides_us) = (Vec::new(), Vec::new());
    let mut hits = 0u64;
    let open = cell.gripper.max_opening_m;
    for _ in 0..args.samples {
        let mut q = [0.0f32; JOINT_COUNT];
        for (v, j) in q.iter_mut().zip(model.joints.iter()) {
            *v = rng.uniform(f64::from(j.lower_rad), f64::from(j.upper_rad)) as f32;
        }
        let state = TwinState::new(JointVector::from_rad(q), open);
        let t = Instant::now();
        let c = twin.check(&state);
        check_us.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        let y = twin.collides(&state);
        collides_us.push(t.elapsed().as_secs_f64() * 1e6);
        let c = c.map_err(|e| InputError::new("--robot", e.to_string()))?;
        let y = y.map_err(|e| InputError::new("--robot", e.to_string()))?;
        hits += u64::from(y.is_some());
        debug_assert_eq!(c.collision.is_some(), y.is_some());
    }
    let planner = IkMethod::new(model, &cell).map_err(|e| InputError::new("--robot", e.to_string()))?;
    let (mut path_us, mut certified_us, mut steps) = (Vec::new(), Vec::new(), Vec::new());
    for group in 1..=args.groups {
        let scene = scene_gen::standard_group(&cell, group).map_err(|e| InputError::new("--groups", e.to_string()))?;
        let twin = Twin::new(model, &cell, &scene, TwinConfig::default())
            .map_err(|e| InputError::new("--groups", e.to_string()))?;
        for cube in &scene.cubes {
            let Ok(planned) = planner.plan(&scene, cube.id, &HOME) else {
                continue;
            };
            let t = Instant::now();
            let s = screen(&twin, &planned);
            let us = t.elapsed().as_secs_f64() * 1e6;
            path_us.push(us);
            if let Ok(Screening::Clear { certified, .. }) = s {
                certified_us.push(us);
                steps.push(certified.steps);
            }
        }
    }
    for v in [&mut check_us, &mut collides_us, &mut path_us, &mut certified_us] {
        v.sort_by(f64::total_cmp);
    }
    steps.sort_unstable();
    let q = |v: &[f64], p| two_decimals(quantile(v, p).unwrap_or(0.0));
    let json = BenchCollisionJson {
        configurations: args.samples,
        collision_rate: hits as f64 / args.samples as f64,
        check_median_us: q(&check_us, 0.5),
        check_p99_us: q(&check_us, 0.99),
        collides_median_us: q(&collides_us, 0.5),
        collides_p99_us: q(&collides_us, 0.99),
        paths: path_us.len(),
        certified_paths: certified_us.len(),
        certify_path_median_us: q(&path_us, 0.5),
        certify_path_p95_us: q(&path_us, 0.95),
        certified_path_median_us: q(&certified_us, 0.5),
        certified_path_steps_median: quantile(&steps, 0.5).unwrap_or(0),
    };
    Output::json(&json, 0)
}
