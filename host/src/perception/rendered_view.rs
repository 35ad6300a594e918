//! What a camera sees of a scene in the twin: the scene rendered for that
//! camera ([`super::render`]), the image read by the marker detector and
//! turned back into a scene ([`super::scene_from_markers`]). The experiment
//! with perception and the emulated cell's rear camera both look through it.

use twinarm_shared::{CellSpec, Scene};

use super::camera::CameraModel;
use super::detect::{DetectorParams, detect};
use super::marker_map::MarkerMap;
use super::render::{RenderOptions, render};
use super::scene_from_markers::{AcceptParams, perceive};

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
        let options = RenderOptions {
            seed,
            ..RenderOptions::default()
        };
        let img = image::DynamicImage::ImageRgb8(render(scene, &self.cell, camera, &self.map, &options)).to_luma8();
        let detections = detect(&img, &self.map.dictionary, &self.detector, Some(camera));
        perceive(&detections, camera, &self.map, &self.cell, &self.accept).scene
    }
}
