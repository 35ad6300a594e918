//! The experiment with perception (`twinarm experiment --perception`): each
//! group's scene is what the rendered images of the front camera (the
//! picking area) and the rear camera (the place area and its obstacles) show
//! together, not the ground truth, and each placement is measured in the
//! rear camera's rendered image, as in the paper (section 2.2).
//!
//! The arm grasps the cube where perception put it; the real cube was
//! elsewhere by the perception error, and that offset travels with it to the
//! place target (the fingers are taken not to re-centre it). The rear camera
//! then sees the cube where it truly landed, and its measurement is the
//! placing accuracy.

use twinarm_shared::{CellSpec, Cube, Scene};

use crate::perception::camera::{self, CameraModel};
use crate::perception::marker_map;
use crate::perception::rendered_view::RenderedView;

/// The two cameras, the marker map and the settings.
#[derive(Clone, Debug)]
pub struct CameraPerception {
    front: CameraModel,
    rear: CameraModel,
    view: RenderedView,
}

impl CameraPerception {
    /// The shipped cameras (`assets/cameras/front.toml`, `rear.toml`) and marker map.
    pub fn shipped(cell: &CellSpec) -> Result<Self, String> {
        Ok(Self {
            front: camera::named_or_file("front").map_err(|e| e.to_string())?,
            rear: camera::named_or_file("rear").map_err(|e| e.to_string())?,
            view: RenderedView::new(cell, marker_map::builtin(cell).map_err(|e| e.to_string())?),
        })
    }

    fn see(&self, camera: &CameraModel, scene: &Scene, seed: u64) -> Scene {
        self.view.see(camera, scene, seed)
    }

    /// The scene the front and rear cameras' images of `truth` give
    /// (rendered with seeds `group` and `group` + 1): each object as the
    /// front camera measured it, else as the rear camera did.
    pub fn scene(&self, group: u64, truth: &Scene) -> Scene {
        self.view.see_with(&[&self.front, &self.rear], truth, group)
    }

    /// Where the rear camera measures `placed` (alone in the place area), or
    /// `None` when it does not see it.
    pub fn measure_placed(&self, group: u64, placed: &Cube) -> Option<[f32; 2]> {
        let mut scene = Scene::default();
        scene.cubes.push(*placed).ok()?;
        let seen = self.see(
            &self.rear,
            &scene,
            group.wrapping_mul(1000).wrapping_add(u64::from(placed.id)),
        );
        seen.cube(placed.id).map(|c| c.xy_m)
    }
}

/// Where the real cube lands when the plan, made for `seen`, put it at
/// `placed`: offset by the perception error (`truth` - `seen`).
pub fn true_placement(placed: &Cube, truth: &Cube, seen: &Cube) -> Cube {
    Cube {
        id: placed.id,
        xy_m: [
            placed.xy_m[0] + truth.xy_m[0] - seen.xy_m[0],
            placed.xy_m[1] + truth.xy_m[1] - seen.xy_m[1],
        ],
        yaw_rad: placed.yaw_rad + truth.yaw_rad - seen.yaw_rad,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn the_perception_error_travels_with_the_cube() {
        let placed = Cube {
            id: 3,
            xy_m: [0.0, -0.5],
            yaw_rad: 0.1,
        };
        let truth = Cube {
            id: 3,
            xy_m: [0.102, 0.401],
            yaw_rad: 0.30,
        };
        let seen = Cube {
            id: 3,
            xy_m: [0.100, 0.400],
            yaw_rad: 0.28,
        };
        let real = true_placement(&placed, &truth, &seen);
        assert!((real.xy_m[0] - 0.002).abs() < 1e-6 && (real.xy_m[1] + 0.499).abs() < 1e-6);
        assert!((real.yaw_rad - 0.12).abs() < 1e-6);
        assert_eq!(real.id, 3);
    }
}
