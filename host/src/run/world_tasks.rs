//! An experiment's tasks run in the emulated cell's world: each group's
//! true scene (the planner's may differ: displaced cubes, `--noise`) put in
//! the world before its first task, the cubes the protocol took away taken
//! from the world too, and after every executed task the placement
//! measured by the rear camera ([`CellWorld::finish_task`]). The records'
//! placing accuracy and first-attempt success are then the measured ones.
//!
//! A grasp that closes on nothing: the plan goes on with empty fingers (the
//! executor's [`super::MissedGrip::CarryOn`]: lift, transfer, open at the
//! place, retreat, all on the certified path), the task fails with that
//! reason (its record: not a first-attempt success, no placing error), the
//! cube is cleared as the protocol clears every task's cube, and the run
//! continues with the next task.

use core::net::SocketAddr;
use std::sync::Arc;

use twinarm_shared::{CellSpec, Scene};

use super::world_link::WorldClient;
use crate::cell_world::{CellWorld, PlaceCamera, TaskWorld};
use crate::experiment::{ExperimentConfig, TaskRecord};
use crate::scene_gen::{self, GenerateError, SceneMode};

/// Where the world is.
#[derive(Debug)]
enum Access {
    /// In this process.
    Local {
        world: Arc<CellWorld>,
        camera: Box<PlaceCamera>,
        seed: u64,
        scenes: SceneMode,
        group: Option<u64>,
    },
    /// Served by another process (`twinarm sim-cell`).
    Remote(WorldClient),
}

/// The world's side of a run.
#[derive(Debug)]
pub struct WorldTasks {
    access: Access,
    cell: CellSpec,
    outcomes: Vec<(u64, u8, TaskWorld)>,
}

impl WorldTasks {
    /// For the groups of `config` in `world`, measured by the shipped rear camera.
    pub fn new(world: Arc<CellWorld>, config: &ExperimentConfig) -> Result<Self, String> {
        let cell = *world.cell();
        Ok(Self {
            access: Access::Local {
                camera: Box::new(PlaceCamera::shipped(&cell)?),
                world,
                seed: config.seed,
                scenes: config.scenes,
                group: None,
            },
            cell,
            outcomes: Vec::new(),
        })
    }

    /// For the world a `twinarm sim-cell` serves at `addr` (its groups the
    /// standard ones), in `cell`.
    pub fn remote(addr: SocketAddr, cell: &CellSpec) -> Result<Self, String> {
        Ok(Self {
            access: Access::Remote(WorldClient::connect(addr)?),
            cell: *cell,
            outcomes: Vec::new(),
        })
    }

    /// Before a motion of group `group`, planned in `seen`: a new group's
    /// true scene into the world; the cubes no longer in `seen` out of it.
    pub fn before(&mut self, group: u64, seen: &Scene) -> Result<(), String> {
        let ids: Vec<u8> = seen.cubes.iter().map(|c| c.id).collect();
        self.before_ids(group, &ids)
    }

    /// [`Self::before`] with the ids of the cubes the planner's scene still holds.
    pub fn before_ids(&mut self, group: u64, ids: &[u8]) -> Result<(), String> {
        let cell = self.cell;
        match &mut self.access {
            Access::Local {
                world,
                seed,
                scenes,
                group: current,
                ..
            } => {
                if *current != Some(group) {
                    let truth = scene_gen::generate(&cell, seed.wrapping_add(group.wrapping_sub(1)), *scenes)
                        .map_err(|e: GenerateError| e.to_string())?;
                    world.reset(&truth);
                    *current = Some(group);
                }
                world.retain(ids);
                // a move home between groups grips nothing: its events are not a task's
                drop(world.take_events());
                Ok(())
            }
            Access::Remote(client) => client.before(group, ids),
        }
    }

    /// Task `cube` of group `group` was executed: what the world saw.
    pub fn after(&mut self, group: u64, cube: u8) -> Result<TaskWorld, String> {
        let outcome = match &mut self.access {
            Access::Local { world, camera, .. } => {
                let seed = group.wrapping_mul(1000).wrapping_add(u64::from(cube));
                world.finish_task(cube, camera, seed)
            }
            Access::Remote(client) => client.after(group, cube)?,
        };
        self.outcomes.push((group, cube, outcome.clone()));
        Ok(outcome)
    }

    /// Every executed task's outcome.
    pub fn outcomes(&self) -> &[(u64, u8, TaskWorld)] {
        &self.outcomes
    }

    /// Grasps that closed on nothing.
    pub fn missed_grasps(&self) -> usize {
        self.outcomes.iter().filter(|(_, _, o)| !o.gripped).count()
    }

    /// `records` with the measured placements: an executed task's placing
    /// error is the camera's and its first-attempt success the world's; a
    /// task that was not executed placed nothing.
    pub fn apply(&self, records: &mut [TaskRecord]) {
        for r in records.iter_mut() {
            let outcome = self
                .outcomes
                .iter()
                .find(|(g, c, _)| (*g, *c) == (r.group, r.cube))
                .map(|(_, _, o)| o);
            r.placing_error_mm = outcome.and_then(|o| o.placing_error_camera_mm);
            r.first_attempt_success =
                !r.collided && outcome.is_some_and(|o| o.succeeded(self.cell.place_success_radius_m));
        }
    }
}
