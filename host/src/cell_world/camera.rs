//! The placement measured: the rear camera's image of the world rendered
//! ([`crate::perception::render`]) and read by the perception pipeline (the
//! marker detector and `scene_from_markers`), as the paper measures it on
//! the physical cell (section 2.2).

use twinarm_shared::{CellSpec, Scene};

use crate::perception::camera::{self, CameraModel};
use crate::perception::detect::{DetectorParams, detect};
use crate::perception::marker_map::{self, MarkerMap};
use crate::perception::render::{RenderOptions, render};
use crate::perception::scene_from_markers::{AcceptParams, perceive};

/// The rear camera over the place area, with the marker map and the settings.
#[derive(Clone, Debug)]
pub struct PlaceCamera {
    cell: CellSpec,
    rear: CameraModel,
    map: MarkerMap,
    detector: DetectorParams,
    accept: AcceptParams,
}

impl PlaceCamera {
    /// The shipped rear camera (`assets/cameras/rear.toml`) and marker map.
    pub fn shipped(cell: &CellSpec) -> Result<Self, String> {
        Ok(Self {
            cell: *cell,
            rear: camera::named_or_file("rear").map_err(|e| format!("the rear camera: {e}"))?,
            map: marker_map::builtin(cell).map_err(|e| format!("the marker map: {e}"))?,
            detector: DetectorParams::default(),
            accept: AcceptParams::default(),
        })
    }

    /// Where the rear camera's image of `scene` (rendered with `seed`)
    /// puts cube `id`, or `None` when it does not see it.
    pub fn measure(&self, scene: &Scene, id: u8, seed: u64) -> Option<[f32; 2]> {
        let options = RenderOptions {
            seed,
            ..RenderOptions::default()
        };
        let img = image::DynamicImage::ImageRgb8(render(scene, &self.cell, &self.rear, &self.map, &options)).to_luma8();
        let detections = detect(&img, &self.map.dictionary, &self.detector, Some(&self.rear));
        let seen = perceive(&detections, &self.rear, &self.map, &self.cell, &self.accept).scene;
        seen.cube(id).map(|c| c.xy_m)
    }
}
