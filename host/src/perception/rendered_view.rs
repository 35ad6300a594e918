//! What a camera sees of a scene in the twin: the scene rendered for that
//! camera ([`super::render`]), the image read by the marker detector and
//! turned back into a scene ([`super::scene_from_markers`]), by one camera or
//! by several together. The experiment with perception and the emulated
//! cell's rear camera both look through it.

use twinarm_shared::{CellSpec, Scene};

use super::camera::CameraModel;
use super::detect::{DetectorParams, detect};
use super::marker_map::MarkerMap;
use super::render::{RenderOptions, render};
use super::scene_from_markers::{AcceptParams, Perceived, merge_views, perceive, scene_of};

/// The marker map and the detector's and acceptance settings, for any camera.
#[derive(Clone, Debug)]
pub struct RenderedView {
    cell: CellSpec,
    map: MarkerMap,
    detector: DetectorParams,
    accept: AcceptParams,
}

impl RenderedView {
    /// Views of `cell` with `map` and the default settings.
    pub fn new(cell: &CellSpec, map: MarkerMap) -> Self {
        Self {
            cell: *cell,
            map,
            detector: DetectorParams::default(),
            accept: AcceptParams::default(),
        }
    }

    /// The scene `camera`'s image of `scene` (rendered with `seed`) gives.
    pub fn see(&self, camera: &CameraModel, scene: &Scene, seed: u64) -> Scene {
        self.perceive(camera, scene, seed).scene
    }

    /// The scene the images of `scene` by `cameras` give together (camera k
    /// rendered with `seed` + k): each object as the first camera that
    /// accepted it measured it ([`merge_views`]).
    pub fn see_with(&self, cameras: &[&CameraModel], scene: &Scene, seed: u64) -> Scene {
        let views: Vec<Perceived> = cameras
            .iter()
            .zip(0_u64..)
            .map(|(c, k)| self.perceive(c, scene, seed.wrapping_add(k)))
            .collect();
        scene_of(&merge_views(&views), &self.cell)
    }

    fn perceive(&self, camera: &CameraModel, scene: &Scene, seed: u64) -> Perceived {
        let options = RenderOptions {
            seed,
            ..RenderOptions::default()
        };
        let img = image::DynamicImage::ImageRgb8(render(scene, &self.cell, camera, &self.map, &options)).to_luma8();
        let detections = detect(&img, &self.map.dictionary, &self.detector, Some(camera));
        perceive(&detections, camera, &self.map, &self.cell, &self.accept)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::perception::camera::named_or_file;
    use crate::perception::marker_map::builtin;
    use crate::perception::render::visible_markers;
    use crate::scene_gen::{SceneMode, generate};
    use twinarm_shared::{Obstacle, PAPER_CELL};

    fn distance_m(a: &Obstacle, b: &Obstacle) -> f32 {
        (a.xy_m[0] - b.xy_m[0]).hypot(a.xy_m[1] - b.xy_m[1])
    }

    #[test]
    fn a_rendered_cluttered_scene_is_read_back_by_both_cameras_with_each_obstacles_own_size() {
        let cell = PAPER_CELL;
        let view = RenderedView::new(&cell, builtin(&cell).unwrap());
        let camera = named_or_file("front").unwrap();
        let rear = named_or_file("rear").unwrap();
        let mut own_size = 0;
        for seed in 1..=3 {
            let truth = generate(&cell, seed, SceneMode::Cluttered).unwrap();
            let seen = view.see_with(&[&camera, &rear], &truth, seed);
            let mut visible = visible_markers(&truth, &cell, &camera, &view.map, &RenderOptions::default());
            visible.extend(visible_markers(
                &truth,
                &cell,
                &rear,
                &view.map,
                &RenderOptions::default(),
            ));
            for (j, o) in truth.obstacles.iter().enumerate() {
                let marker = view
                    .map
                    .markers
                    .iter()
                    .find(|m| {
                        m.object == crate::perception::marker_map::ObjectKind::Obstacle && usize::from(m.index) == j
                    })
                    .unwrap();
                let Some(p) = seen
                    .obstacles
                    .iter()
                    .min_by(|a, b| distance_m(a, o).total_cmp(&distance_m(b, o)))
                else {
                    panic!("seed {seed}: no obstacle perceived");
                };
                if !visible.contains(&marker.id) {
                    continue;
                }
                let d = distance_m(p, o);
                assert!(d < 0.003, "seed {seed}: obstacle {j} perceived {d} m off");
                let (got, want) = (p.size_in(&cell), o.size_in(&cell));
                for k in 0..3 {
                    assert!(
                        (got[k] - want[k]).abs() < 1e-4,
                        "seed {seed}: obstacle {j} perceived {got:?}, truly {want:?}"
                    );
                }
                if want != cell.obstacle_size_m {
                    own_size += 1;
                }
            }
        }
        // blocks other than the cell's were seen (and given their sizes):
        // the picking area's (front camera) and the place area's (rear)
        assert!(own_size >= 4, "{own_size}");
    }
}
