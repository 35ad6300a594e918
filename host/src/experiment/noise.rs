//! `--noise realistic`: error models for reading the twin's placing
//! accuracy against the paper's physical cell. Three sources, each a
//! zero-mean Gaussian, seeded by group and cube so a run is repeatable:
//!
//! - perception: the cube pose the planner is given is off by
//!   `perception_xy_sigma_m` per axis and `perception_yaw_sigma_rad` in yaw
//!   (the gripper goes where it thinks the cube is; the cube travels with
//!   that error to the place target);
//! - grasp offset: the cube shifts in the closing fingers by
//!   `grasp_offset_sigma_m` per axis;
//! - robot repeatability: the release point is off by
//!   `repeatability_sigma_m` per axis.
//!
//! The figures are chosen, not measured on the cell: 1 mm and 0.5 degree
//! for an RGB-D ArUco reading at 0.6 m, 1 mm for the fingers' slip, and
//! 0.02 mm / 3 for the JAKA Zu3's +-0.02 mm repeatability (docs/cell-facts.md, "The JAKA Zu3").
//! The planner plans and screens against what it was given; the error is
//! in where the cube really is and lands.

use serde::Serialize;
use twinarm_shared::{Cube, Scene};

use crate::sampling::SplitMix64;

/// The error model's standard deviations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct NoiseModel {
    /// Perceived cube position error per axis, metres.
    pub perception_xy_sigma_m: f32,
    /// Perceived cube yaw error, radians.
    pub perception_yaw_sigma_rad: f32,
    /// Cube shift in the fingers per axis, metres.
    pub grasp_offset_sigma_m: f32,
    /// Release point error per axis (robot repeatability), metres.
    pub repeatability_sigma_m: f32,
}

/// A draw from N(0, 1) (Box-Muller).
fn gaussian(rng: &mut SplitMix64) -> f32 {
    let u1 = rng.next_f64().max(1e-12);
    let u2 = rng.next_f64();
    ((-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()) as f32
}

impl NoiseModel {
    /// The `realistic` model (see the module doc for where the figures come from).
    pub const REALISTIC: Self = Self {
        perception_xy_sigma_m: 1.0e-3,
        perception_yaw_sigma_rad: 0.5 * core::f32::consts::PI / 180.0,
        grasp_offset_sigma_m: 1.0e-3,
        repeatability_sigma_m: 0.02e-3 / 3.0,
    };

    fn rng(group: u64, cube: u8, stream: u64) -> SplitMix64 {
        SplitMix64::new(group.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (u64::from(cube) << 8) ^ stream)
    }

    /// The scene as the planner is given it: every cube of `truth` off by
    /// the perception error.
    pub fn perceive(&self, group: u64, truth: &Scene) -> Scene {
        let mut seen = truth.clone();
        for c in seen.cubes.iter_mut() {
            let mut rng = Self::rng(group, c.id, 1);
            c.xy_m[0] += self.perception_xy_sigma_m * gaussian(&mut rng);
            c.xy_m[1] += self.perception_xy_sigma_m * gaussian(&mut rng);
            c.yaw_rad += self.perception_yaw_sigma_rad * gaussian(&mut rng);
        }
        seen
    }

    /// Where the cube really lands when it truly sits at `landed` by the
    /// plan (the perception error already carried): plus the grasp offset
    /// and the release error.
    pub fn land(&self, group: u64, landed: &Cube) -> [f32; 2] {
        let mut rng = Self::rng(group, landed.id, 2);
        let mut xy = landed.xy_m;
        for v in xy.iter_mut() {
            *v += self.grasp_offset_sigma_m * gaussian(&mut rng) + self.repeatability_sigma_m * gaussian(&mut rng);
        }
        xy
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn the_draws_have_the_stated_spread_and_repeat_for_a_seed() {
        let mut rng = SplitMix64::new(3);
        let xs: Vec<f32> = (0..20_000).map(|_| gaussian(&mut rng)).collect();
        let mean = xs.iter().sum::<f32>() / xs.len() as f32;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / xs.len() as f32;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05, "mean {mean} var {var}");
        let cube = Cube {
            id: 2,
            xy_m: [0.0, -0.5],
            yaw_rad: 0.0,
        };
        let m = NoiseModel::REALISTIC;
        assert_eq!(m.land(4, &cube), m.land(4, &cube));
        assert_ne!(m.land(4, &cube), m.land(5, &cube));
        let d = m.land(4, &cube);
        assert!(((d[0]).powi(2) + (d[1] + 0.5).powi(2)).sqrt() < 0.01);
    }
}
