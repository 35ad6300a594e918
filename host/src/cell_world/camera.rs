//! The placement measured: the rear camera's image of the world rendered
//! ([`crate::perception::render`]) and read by the perception pipeline (the
//! marker detector and `scene_from_markers`), as the paper measures it on
//! the physical cell (section 2.2).

use twinarm_shared::{CellSpec, Scene};

use crate::perception::camera::{self, CameraModel};
use crate::perception::marker_map;
use crate::perception::rendered_view::RenderedView;

/// The rear camera over the place area, with the marker map and the settings.
#[derive(Clone, Debug)]
pub struct PlaceCamera {
    rear: CameraModel,
    view: RenderedView,
}

impl PlaceCamera {
    /// The shipped rear camera (`assets/cameras/rear.toml`) and marker map.
    pub fn shipped(cell: &CellSpec) -> Result<Self, String> {
        Ok(Self {
            rear: camera::named_or_file("rear").map_err(|e| format!("the rear camera: {e}"))?,
            view: RenderedView::new(
                cell,
                marker_map::builtin(cell).map_err(|e| format!("the marker map: {e}"))?,
            ),
        })
    }

    /// Where the rear camera's image of `scene` (rendered with `seed`)
    /// puts cube `id`, or `None` when it does not see it.
    pub fn measure(&self, scene: &Scene, id: u8, seed: u64) -> Option<[f32; 2]> {
        self.view.see(&self.rear, scene, seed).cube(id).map(|c| c.xy_m)
    }
}
