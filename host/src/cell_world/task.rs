//! One task as the world saw it: whether the fingers gripped the cube,
//! where it came to rest, and where the rear camera measures it. Once
//! measured, the cube is cleared from the cell (the paper's protocol).

use serde::{Deserialize, Serialize};

use super::camera::PlaceCamera;
use super::grasp::ContactKind;
use super::world::{CellWorld, WorldEvent};

/// What the world saw of one task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskWorld {
    /// The fingers closed on the task's cube.
    pub gripped: bool,
    /// A cube the fingers touched without holding it, and how.
    pub contact: Option<(u8, ContactKind)>,
    /// Where the cube came to rest once let go (the world's truth), metres.
    pub placed_xy_m: Option<[f32; 2]>,
    /// The height of its bottom face there, metres (0: on the table).
    pub placed_bottom_z_m: Option<f32>,
    /// Its true distance from the place target, mm.
    pub placing_error_true_mm: Option<f32>,
    /// Where the rear camera's image puts it, metres.
    pub camera_xy_m: Option<[f32; 2]>,
    /// The camera's distance from the place target: the placing accuracy, mm.
    pub placing_error_camera_mm: Option<f32>,
    /// Why the task failed in the world (none: placed and seen).
    pub failure: Option<String>,
}

impl TaskWorld {
    /// Gripped, placed, seen by the camera within the success radius `radius_m`.
    pub fn succeeded(&self, radius_m: f32) -> bool {
        self.gripped && self.placing_error_camera_mm.is_some_and(|e| e <= radius_m * 1e3)
    }
}

impl CellWorld {
    /// The task of cube `id` is done: what its events say, the placement
    /// measured by `camera` (rendered with `seed`); then the cube is cleared.
    pub fn finish_task(&self, id: u8, camera: &PlaceCamera, seed: u64) -> TaskWorld {
        let seen = self.observe_task(id, camera, seed, &[]);
        self.remove(id);
        seen
    }

    /// What the events since the last call say of the task of cube `id`,
    /// and its placement measured by `camera` (rendered with `seed`) in an
    /// image of the world without the cubes `hidden` (cleared from the
    /// camera's view, as the protocol clears every placed cube before the
    /// next); the cube stays where it came to rest.
    pub fn observe_task(&self, id: u8, camera: &PlaceCamera, seed: u64, hidden: &[u8]) -> TaskWorld {
        let events = self.take_events();
        let gripped = events
            .iter()
            .any(|e| matches!(e, WorldEvent::Gripped { cube, .. } if *cube == id));
        let contact = events.iter().rev().find_map(|e| match e {
            WorldEvent::Missed { contact } => *contact,
            _ => None,
        });
        let released = events.iter().rev().find_map(|e| match e {
            WorldEvent::Released { cube, at } if *cube == id => Some(*at),
            _ => None,
        });
        let [tx, ty] = self.cell().place_xy_m;
        let error_mm = |xy: [f32; 2]| ((xy[0] - tx).powi(2) + (xy[1] - ty).powi(2)).sqrt() * 1e3;
        let camera_xy_m = released.and_then(|_| {
            let mut view = self.scene();
            view.cubes.retain(|c| c.id == id || !hidden.contains(&c.id));
            camera.measure(&view, id, seed)
        });
        let failure = if !gripped {
            Some(match contact {
                Some((c, kind)) => format!("the grasp closed on nothing (cube {c}: {})", kind.describe()),
                None => "the grasp closed on nothing (no cube between the fingers)".to_string(),
            })
        } else if released.is_none() {
            Some("the cube was still held after the task".to_string())
        } else if camera_xy_m.is_none() {
            Some("the rear camera did not see the placed cube".to_string())
        } else {
            None
        };
        TaskWorld {
            gripped,
            contact,
            placed_xy_m: released.map(|b| b.xy_m),
            placed_bottom_z_m: released.map(|b| b.bottom_z_m),
            placing_error_true_mm: released.map(|b| error_mm(b.xy_m)),
            camera_xy_m,
            placing_error_camera_mm: camera_xy_m.map(error_mm),
            failure,
        }
    }
}

impl TaskWorld {
    /// What the task came to, in a sentence for the operator.
    pub fn describe(&self) -> String {
        match (&self.failure, self.placing_error_camera_mm) {
            (Some(f), _) => f.clone(),
            (None, Some(e)) => format!("placed: the rear camera measures it {e:.1} mm from the target"),
            (None, None) => "placed".to_string(),
        }
    }
}
