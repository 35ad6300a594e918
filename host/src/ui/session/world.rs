//! The page's emulated cell: the JAKA controller emulator and the gripper
//! emulator sharing one world ([`SimCell`], as `twinarm run --robot sim`
//! starts it). The scene the page loads is put in the world (with the
//! `--displace-cube` displacements); every execution's grasp closes on what
//! lies between the fingers there, and its placement is measured by the
//! rear camera's image of the world. The world's cubes stay where they came
//! to rest, and are what the page draws.

use std::sync::Arc;

use twinarm_shared::{JointVector, Scene};

use super::App;
use crate::cell_world::{CellWorld, CubeBody, PlaceCamera, TaskWorld};
use crate::run::SimCell;

/// The emulated cell of a session, and its world when the executions use it.
#[derive(Debug)]
pub struct PageCell {
    sim: SimCell,
    world: Option<PageWorld>,
}

/// The world the executions run in, and the camera that measures them.
#[derive(Debug)]
struct PageWorld {
    world: Arc<CellWorld>,
    camera: Box<PlaceCamera>,
}

impl PageCell {
    /// The emulated cell `sim`; its world used when `world_used` (its
    /// gripper is the one the executions drive), measured by the shipped
    /// rear camera.
    pub fn new(sim: SimCell, world_used: bool) -> Result<Self, String> {
        let world = if world_used {
            Some(PageWorld {
                camera: Box::new(PlaceCamera::shipped(sim.world().cell())?),
                world: Arc::clone(sim.world()),
            })
        } else {
            None
        };
        Ok(Self { sim, world })
    }

    /// The emulated cell.
    pub fn sim(&self) -> &SimCell {
        &self.sim
    }

    /// The world, when the executions use it.
    pub fn world(&self) -> Option<&Arc<CellWorld>> {
        self.world.as_ref().map(|w| &w.world)
    }
}

impl App {
    /// Whether executions run in the emulated cell's world.
    pub fn has_world(&self) -> bool {
        self.cell_world().is_some()
    }

    fn cell_world(&self) -> Option<&PageWorld> {
        self.sim_cell.as_ref().and_then(|c| c.world.as_ref())
    }

    /// True when the arm is an emulator this session started.
    pub(super) fn arm_is_emulator(&self) -> bool {
        self.sim_cell.is_some() || self.link.is_emulator()
    }

    /// The emulator's own joints (not through the client).
    pub(super) fn emulator_joints(&self) -> Option<JointVector> {
        match &self.sim_cell {
            Some(c) => Some(c.sim.joints()),
            None => self.link.emulator_joints(),
        }
    }

    /// Fault injection for the tests: the emulator drops the client's connection.
    pub(super) fn drop_emulator_connection(&self) -> Result<(), String> {
        match &self.sim_cell {
            Some(c) => match c.sim.controller() {
                Some(controller) => {
                    controller.drop_command_client();
                    Ok(())
                }
                None => Err("the emulated cell's arm has no connection to drop".into()),
            },
            None => self.link.drop_emulator_connection(),
        }
    }

    /// The scene the page loaded, into the world (displaced as configured).
    pub(super) fn world_reset(&self, scene: &Scene) {
        if let Some(w) = self.cell_world() {
            w.world.reset(scene);
        }
    }

    /// Before an execution: what the world saw since is the execution's.
    pub(super) fn world_before_execution(&self) {
        if let Some(w) = self.cell_world() {
            drop(w.world.take_events());
        }
    }

    /// After the execution of cube `cube`: what the world saw, the
    /// placement measured by the rear camera (with `seed`) with the cubes
    /// `placed` before out of its view; the cube stays where it rests.
    pub(super) fn world_after_execution(&self, cube: u8, placed: &[u8], seed: u64) -> Option<TaskWorld> {
        self.cell_world()
            .map(|w| w.world.observe_task(cube, &w.camera, seed, placed))
    }

    /// The world's standing cubes, for the page to draw (none: no world).
    pub(super) fn world_cubes(&self) -> Option<Vec<CubeBody>> {
        self.cell_world().map(|w| w.world.cubes())
    }
}
