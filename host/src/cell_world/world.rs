//! The emulated cell's world: the arm's joints (read from the controller
//! emulator's [`JointsTap`]), the gripper's fingers (the gripper emulator
//! asks it at every close and tells it of every opening, as its
//! [`FingerContact`]) and every cube as a body. Closing grips a cube only if
//! it lies between the fingers ([`super::grasp`]); a held cube moves with
//! the TCP; opening drops it straight down ([`super::release`]).
//!
//! Shared behind one mutex by normal threads only: whoever runs the cell,
//! and the thread that asks it for the gripper emulator (whose real-time
//! serving thread hands its questions over on a wait-free ring and never
//! takes the lock); the controller's threads only publish to the tap and
//! never take it.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use serde::Serialize;
use twinarm_rt_core::{Chain, Iso};
use twinarm_shared::{CellSpec, ModelError, Obstacle, RobotModel, Scene};

use super::body::CubeBody;
use super::displace::Displacement;
use super::grasp::{ContactKind, GraspOutcome, grasp_outcome};
use super::release::drop_vertically;
use crate::gripper::FingerContact;
use crate::jaka::JointsTap;
use crate::sampling::SplitMix64;

/// Errors of the world's own: the cube slipping in the fingers and where
/// the arm lets go, each a zero-mean Gaussian (`--noise realistic`: the
/// experiment's grasp offset and repeatability).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WorldNoise {
    /// The gripped cube's shift along the pads, metres (the fingers centre
    /// it across them).
    pub grasp_slip_sigma_m: f32,
    /// The release point's error per horizontal axis, metres.
    pub release_sigma_m: f32,
    /// The draws' seed.
    pub seed: u64,
}

/// What happened in the world at a close or an opening.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum WorldEvent {
    /// The fingers closed on cube `cube` at `width_m`.
    Gripped {
        /// The cube.
        cube: u8,
        /// Where the fingers stopped, metres.
        width_m: f32,
    },
    /// The fingers closed on nothing; `contact`: a cube they touched.
    Missed {
        /// The cube touched, and how.
        contact: Option<(u8, ContactKind)>,
    },
    /// The fingers let cube `cube` go; it came to rest at `at`.
    Released {
        /// The cube.
        cube: u8,
        /// Where it rests.
        at: CubeBody,
    },
}

#[derive(Debug)]
struct State {
    cubes: Vec<CubeBody>,
    obstacles: Vec<Obstacle>,
    /// The held cube and its frame in the TCP frame.
    held: Option<(u8, Iso)>,
    rng: SplitMix64,
    log: Vec<WorldEvent>,
}

/// Most events kept until taken (older ones are dropped): memory stays bounded.
const MAX_LOG: usize = 1024;

/// The world of one emulated cell.
#[derive(Debug)]
pub struct CellWorld {
    cell: CellSpec,
    chain: Chain,
    /// The TCP's distance from the flange face along the approach axis, metres.
    tcp_z_m: f32,
    joints: Arc<JointsTap>,
    displacements: Vec<Displacement>,
    noise: Option<WorldNoise>,
    state: Mutex<State>,
}

/// A draw from N(0, 1) (Box-Muller).
fn gaussian(rng: &mut SplitMix64) -> f32 {
    let u1 = rng.next_f64().max(1e-12);
    let u2 = rng.next_f64();
    ((-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()) as f32
}

impl CellWorld {
    /// An empty cell (no cubes, no obstacles) for the arm `model`, whose
    /// measured joints come from `joints`; every scene given to
    /// [`Self::reset`] gets `displacements`, and the world's own errors are `noise`.
    pub fn new(
        model: &RobotModel,
        cell: &CellSpec,
        joints: Arc<JointsTap>,
        displacements: Vec<Displacement>,
        noise: Option<WorldNoise>,
    ) -> Result<Self, ModelError> {
        let chain = Chain::new(model)?;
        let tcp_z_m = chain.tool().t.z;
        Ok(Self {
            cell: *cell,
            chain,
            tcp_z_m,
            joints,
            displacements,
            noise,
            state: Mutex::new(State {
                cubes: Vec::new(),
                obstacles: Vec::new(),
                held: None,
                rng: SplitMix64::new(noise.map_or(0, |n| n.seed)),
                log: Vec::new(),
            }),
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // every update is made whole under the lock
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The cell.
    pub fn cell(&self) -> &CellSpec {
        &self.cell
    }

    /// The displacements every scene gets.
    pub fn displacements(&self) -> &[Displacement] {
        &self.displacements
    }

    /// The cubes of `scene` (displaced) on the table, its obstacles; nothing held.
    pub fn reset(&self, scene: &Scene) {
        let mut truth = scene.clone();
        Displacement::apply_all(&self.displacements, &mut truth);
        let mut s = self.lock();
        s.cubes = truth.cubes.iter().map(CubeBody::on_table).collect();
        s.obstacles = truth.obstacles.iter().copied().collect();
        s.held = None;
        s.log.clear();
    }

    /// Takes away every standing cube whose id is not in `ids` (the operator
    /// clears them); a held cube stays.
    pub fn retain(&self, ids: &[u8]) {
        self.lock().cubes.retain(|c| ids.contains(&c.id));
    }

    /// Takes cube `id` away, standing or held.
    pub fn remove(&self, id: u8) {
        let mut s = self.lock();
        s.cubes.retain(|c| c.id != id);
        if s.held.is_some_and(|(h, _)| h == id) {
            s.held = None;
        }
    }

    /// Where cube `id` stands (`None`: held or not in the cell).
    pub fn cube(&self, id: u8) -> Option<CubeBody> {
        self.lock().cubes.iter().find(|c| c.id == id).copied()
    }

    /// Every standing cube.
    pub fn cubes(&self) -> Vec<CubeBody> {
        self.lock().cubes.clone()
    }

    /// The TCP now (forward kinematics of the measured joints).
    pub fn tcp(&self) -> Iso {
        self.chain.tcp(&self.joints.read())
    }

    /// The held cube's id and its centre frame in the world now.
    pub fn held(&self) -> Option<(u8, Iso)> {
        let held = self.lock().held;
        held.map(|(id, rel)| (id, self.tcp().compose(&rel)))
    }

    /// The standing cubes and the obstacles as a scene (heights dropped; as
    /// many as a scene holds), for a camera.
    pub fn scene(&self) -> Scene {
        let s = self.lock();
        let mut scene = Scene::default();
        for c in &s.cubes {
            let _ = scene.cubes.push(c.cube());
        }
        for o in &s.obstacles {
            let _ = scene.obstacles.push(*o);
        }
        scene
    }

    /// The events since the last call.
    pub fn take_events(&self) -> Vec<WorldEvent> {
        core::mem::take(&mut self.lock().log)
    }

    fn log(s: &mut State, e: WorldEvent) {
        if s.log.len() >= MAX_LOG {
            s.log.remove(0);
        }
        s.log.push(e);
    }
}

impl FingerContact for CellWorld {
    fn closing(&self, opening_m: f32) -> Option<f32> {
        let tcp = self.tcp();
        let mut s = self.lock();
        if let Some((id, _)) = s.held {
            // closing on a cube already held: it stays
            let width_m = self.cell.cube_size_m[0];
            Self::log(&mut s, WorldEvent::Gripped { cube: id, width_m });
            return Some(width_m);
        }
        let mut contact = None;
        let mut gripped = None;
        for c in &s.cubes {
            let frame = c.frame(&self.cell.cube_size_m);
            match grasp_outcome(
                &self.cell.gripper,
                self.tcp_z_m,
                &tcp,
                &frame,
                &self.cell.cube_size_m,
                opening_m,
            ) {
                GraspOutcome::Gripped { tcp_to_cube, width_m } => {
                    gripped = Some((c.id, tcp_to_cube, width_m));
                    break;
                }
                GraspOutcome::Contact(kind) => contact = contact.or(Some((c.id, kind))),
                GraspOutcome::Clear => {}
            }
        }
        match gripped {
            Some((id, mut rel, width_m)) => {
                if let Some(n) = self.noise {
                    rel.t.y += n.grasp_slip_sigma_m * gaussian(&mut s.rng);
                }
                s.cubes.retain(|c| c.id != id);
                s.held = Some((id, rel));
                Self::log(&mut s, WorldEvent::Gripped { cube: id, width_m });
                Some(width_m)
            }
            None => {
                Self::log(&mut s, WorldEvent::Missed { contact });
                None
            }
        }
    }

    fn opening(&self) {
        let tcp = self.tcp();
        let mut s = self.lock();
        let Some((id, rel)) = s.held.take() else {
            return;
        };
        let mut pose = tcp.compose(&rel);
        if let Some(n) = self.noise {
            pose.t.x += n.release_sigma_m * gaussian(&mut s.rng);
            pose.t.y += n.release_sigma_m * gaussian(&mut s.rng);
        }
        let at = drop_vertically(id, &pose, &self.cell, &s.cubes, &s.obstacles);
        s.cubes.push(at);
        Self::log(&mut s, WorldEvent::Released { cube: id, at });
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use twinarm_shared::{Cube, JAKA_ZU3, PAPER_CELL};

    use super::*;

    /// The planner's home pose (`crate::planner::HOME`).
    const HOME: twinarm_shared::JointVector = twinarm_shared::JointVector::from_rad([
        core::f32::consts::FRAC_PI_2,
        core::f32::consts::FRAC_PI_2,
        -core::f32::consts::FRAC_PI_2,
        core::f32::consts::FRAC_PI_2,
        core::f32::consts::FRAC_PI_2,
        0.0,
    ]);

    #[test]
    fn a_cube_is_gripped_only_under_the_tcp_and_moves_with_it() {
        let tap = Arc::new(JointsTap::new(HOME));
        let world = CellWorld::new(&JAKA_ZU3, &PAPER_CELL, Arc::clone(&tap), Vec::new(), None).unwrap();
        let tcp = world.tcp();
        // a cube right under the TCP at home, its middle 5 mm below it
        let z = tcp.t.z - 0.005 - PAPER_CELL.cube_size_m[2] / 2.0;
        let mut scene = Scene::default();
        scene
            .cubes
            .push(Cube {
                id: 4,
                xy_m: [tcp.t.x, tcp.t.y],
                yaw_rad: 0.0,
            })
            .unwrap();
        world.reset(&scene);
        // lift the cube to the TCP's height (the world's cubes may stand anywhere)
        {
            let mut s = world.lock();
            s.cubes[0].bottom_z_m = z;
        }
        let open = PAPER_CELL.approach_opening_m();
        assert_eq!(world.closing(open), Some(PAPER_CELL.cube_size_m[0]));
        assert!(world.cube(4).is_none());
        let (id, pose) = world.held().unwrap();
        assert_eq!(id, 4);
        assert!(
            (pose.t - (tcp.t - nalgebra::Vector3::new(0.0, 0.0, 0.005))).norm() < 1e-4,
            "{pose:?}"
        );
        // the arm turns joint 1: the cube goes with the TCP
        let mut q = HOME;
        q.rad[0] -= 0.3;
        tap.publish(&q);
        let (_, moved) = world.held().unwrap();
        assert!((moved.t - world.tcp().t).norm() < 0.006);
        assert!((moved.t - pose.t).norm() > 0.05);
        world.opening();
        let landed = world.cube(4).unwrap();
        assert!((landed.xy_m[0] - moved.t.x).abs() < 1e-5 && (landed.xy_m[1] - moved.t.y).abs() < 1e-5);
        assert_eq!(landed.bottom_z_m, 0.0);
        let events = world.take_events();
        assert!(matches!(events[0], WorldEvent::Gripped { cube: 4, .. }), "{events:?}");
        assert!(matches!(events[1], WorldEvent::Released { cube: 4, .. }), "{events:?}");
        // closing again at the old place: nothing there
        tap.publish(&HOME);
        assert_eq!(world.closing(open), None);
        assert!(matches!(world.take_events()[0], WorldEvent::Missed { contact: None }));
    }
}
