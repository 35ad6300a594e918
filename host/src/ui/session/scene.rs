//! The scene in use: loaded from a file, a generated group or the front
//! camera's perception; the scene message the page draws.

use serde_json::{Value, json};

use super::api::SceneSource;
use super::{App, Inner, lock};
use crate::experiment::perceived::CameraPerception;
use crate::scene_gen::{self, SceneMode};
use crate::ui::access::without_contents;

impl App {
    /// The current scene message.
    pub fn scene_message(&self) -> Value {
        let inner = lock(&self.inner);
        self.scene_json(&inner)
    }

    pub(super) fn scene_json(&self, inner: &Inner) -> Value {
        json!({"type": "scene", "scene": inner.scene, "label": inner.scene_label,
            "placed": inner.placed, "place_xy_m": self.cell.place_xy_m,
            "world_cubes": self.world_cubes()})
    }

    pub(super) fn get_scene(&self, source: &SceneSource) -> Result<Value, String> {
        if self.executing() && *source != SceneSource::Current {
            return Err("a motion is running: the scene changes once it has ended".into());
        }
        // the world's scene: the truth the perceived one is of, else the one loaded
        let mut truth = None;
        let (scene, label) = match source {
            SceneSource::Current => {
                let inner = lock(&self.inner);
                (inner.scene.clone(), inner.scene_label.clone())
            }
            SceneSource::File { path } => {
                let real = self.data_dir.resolve(path)?;
                (
                    crate::scene_file::load(&real, &self.cell).map_err(|e| without_contents(&e.to_string()))?,
                    format!("file {path}"),
                )
            }
            SceneSource::Group { group, mode } => {
                check_group(*group)?;
                (
                    scene_gen::generate(&self.cell, *group, *mode).map_err(|e| e.to_string())?,
                    format!("group {group} ({mode:?})"),
                )
            }
            SceneSource::Perception { group } => {
                check_group(*group)?;
                let generated = scene_gen::generate(&self.cell, *group, SceneMode::Paper).map_err(|e| e.to_string())?;
                let truth = truth.insert(generated);
                let cams = CameraPerception::shipped(&self.cell)?;
                (cams.scene(*group, truth), String::new())
            }
        };
        let label = match source {
            SceneSource::Perception { group } => format!(
                "perception: group {group} seen by the front and rear cameras ({} cubes, {} obstacles)",
                scene.cubes.len(),
                scene.obstacles.len()
            ),
            _ => label,
        };
        {
            let mut inner = lock(&self.inner);
            inner.scene = scene.clone();
            inner.scene_label = label.clone();
            inner.last_plan = None;
            inner.placed.clear();
            self.world_reset(truth.as_ref().unwrap_or(&scene));
            self.push(&self.scene_json(&inner));
        }
        Ok(json!({"scene": scene, "label": label, "world_cubes": self.world_cubes()}))
    }
}

fn check_group(group: u64) -> Result<(), String> {
    if (1..=100_000).contains(&group) {
        Ok(())
    } else {
        Err(format!("group must be 1 to 100000, not {group}"))
    }
}
