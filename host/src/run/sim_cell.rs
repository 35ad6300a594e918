//! The emulated cell: the JAKA controller emulator (or the emulated arm in
//! this process) and the gripper emulator sharing one world ([`CellWorld`]):
//! the arm publishes its measured joints to the world's tap, the gripper
//! asks the world what lies between its fingers at every close. `twinarm
//! run` (with `--robot sim` or `emulated`), the page and `twinarm sim-cell`
//! start it alike.

use std::sync::Arc;

use twinarm_shared::{CellSpec, JointVector, RobotModel};

use super::arm_link::ArmLink;
use super::emulated_arm::EmulatedArm;
use super::emulated_gripper::EmulatedGripper;
use super::gripper_link::GripperLink;
use super::jaka_arm::RobotAddrs;
use super::thread_priority::{EMULATOR_PRIORITY, spawn_realtime};
use crate::cell_world::{CellWorld, Displacement, WorldNoise};
use crate::gripper::{CTEK_MAP, SimGripper};
use crate::jaka::{JointsTap, SimController, SimControllerConfig};

/// How the cell's arm is served.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellArm {
    /// The JAKA controller emulator on loopback TCP, its cycle thread real-time.
    Controller,
    /// The emulated arm in this process, no socket.
    InProcess,
}

/// How the cell's gripper is served.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellGripper {
    /// Its Modbus RTU emulator on a pseudo-terminal pair.
    Pty,
    /// The emulated gripper in this process, no port.
    InProcess,
}

/// What the emulated cell is.
#[derive(Clone, Debug)]
pub struct SimCellConfig {
    /// The arm.
    pub model: RobotModel,
    /// The cell.
    pub cell: CellSpec,
    /// Where the arm stands at start.
    pub start: JointVector,
    /// How the arm is served.
    pub arm: CellArm,
    /// The controller's command and status ports on loopback (0: any free
    /// one; unused in process).
    pub ports: [u16; 2],
    /// How the gripper is served.
    pub gripper: CellGripper,
    /// The world's cubes off the planner's scene.
    pub displacements: Vec<Displacement>,
    /// The world's own errors.
    pub noise: Option<WorldNoise>,
}

/// A served arm.
#[derive(Debug)]
enum ServedArm {
    Controller(SimController),
    InProcess(EmulatedArm),
}

/// Where a JAKA client connects to `c`.
fn addrs_of(c: &SimController) -> RobotAddrs {
    RobotAddrs {
        command: c.command_addr(),
        status: c.status_addr(),
    }
}

/// A served gripper.
#[derive(Debug)]
enum Served {
    Pty(SimGripper),
    InProcess(EmulatedGripper),
}

/// A running emulated cell; dropping it stops both emulators.
#[derive(Debug)]
pub struct SimCell {
    world: Arc<CellWorld>,
    arm: ServedArm,
    gripper: Served,
    notes: Vec<String>,
}

impl SimCell {
    /// Starts the world, the controller emulator and the gripper emulator
    /// (their threads real-time where permitted: see [`Self::notes`]).
    pub fn spawn(config: &SimCellConfig) -> Result<Self, String> {
        let (arm, tap, mut notes) = match config.arm {
            CellArm::Controller => {
                let tap = Arc::new(JointsTap::new(config.start));
                let mut c = SimControllerConfig::loopback(config.ports[0], config.ports[1]);
                c.model = config.model;
                c.start = config.start;
                c.joints_tap = Some(Arc::clone(&tap));
                let (controller, note) =
                    spawn_realtime("controller emulator", EMULATOR_PRIORITY, || SimController::spawn(c));
                let controller = controller.map_err(|e| {
                    format!(
                        "controller emulator: cannot listen on 127.0.0.1:{} and 127.0.0.1:{}: {e}",
                        config.ports[0], config.ports[1]
                    )
                })?;
                (ServedArm::Controller(controller), tap, vec![note])
            }
            CellArm::InProcess => {
                let arm = EmulatedArm::new(config.model, config.start);
                let tap = arm.joints_tap();
                (ServedArm::InProcess(arm), tap, Vec::new())
            }
        };
        let world = Arc::new(
            CellWorld::new(
                &config.model,
                &config.cell,
                tap,
                config.displacements.clone(),
                config.noise,
            )
            .map_err(|e| format!("the cell's world: {e}"))?,
        );
        let max_m = config.cell.gripper.max_opening_m;
        let contact: Arc<dyn crate::gripper::FingerContact> = world.clone();
        let gripper = match config.gripper {
            CellGripper::Pty => {
                let (g, note) = spawn_realtime("gripper emulator", EMULATOR_PRIORITY, || {
                    SimGripper::spawn(CTEK_MAP, max_m)
                });
                notes.push(note);
                let g = g.map_err(|e| format!("gripper emulator: cannot create a pseudo-terminal pair: {e}"))?;
                g.set_contact(contact)
                    .map_err(|e| format!("gripper emulator: cannot start the thread that asks the world: {e}"))?;
                Served::Pty(g)
            }
            CellGripper::InProcess => {
                let g = EmulatedGripper::new(CTEK_MAP, max_m);
                g.set_contact(contact);
                Served::InProcess(g)
            }
        };
        Ok(Self {
            world,
            arm,
            gripper,
            notes,
        })
    }

    /// The world both emulators share.
    pub fn world(&self) -> &Arc<CellWorld> {
        &self.world
    }

    /// The controller emulator (none for the arm in process).
    pub fn controller(&self) -> Option<&SimController> {
        match &self.arm {
            ServedArm::Controller(c) => Some(c),
            ServedArm::InProcess(_) => None,
        }
    }

    /// Where a JAKA client connects (none for the arm in process).
    pub fn robot_addrs(&self) -> Option<RobotAddrs> {
        self.controller().map(addrs_of)
    }

    /// The arm's link for an executor.
    pub fn arm_link(&self) -> ArmLink {
        match &self.arm {
            ServedArm::Controller(c) => ArmLink::Jaka(addrs_of(c)),
            ServedArm::InProcess(a) => ArmLink::Emulated(a.clone()),
        }
    }

    /// The arm's joints as the emulator has them (not through a client).
    pub fn joints(&self) -> JointVector {
        match &self.arm {
            ServedArm::Controller(c) => c.joints(),
            ServedArm::InProcess(a) => a.joints(),
        }
    }

    /// The gripper's link (its pty's client side, or the in-process handle).
    pub fn gripper_link(&self) -> GripperLink {
        match &self.gripper {
            Served::Pty(g) => GripperLink::Modbus(g.client_path().to_string()),
            Served::InProcess(g) => GripperLink::Emulated(g.clone()),
        }
    }

    /// The path of the gripper's pty a client opens (none in process).
    pub fn gripper_path(&self) -> Option<&str> {
        match &self.gripper {
            Served::Pty(g) => Some(g.client_path()),
            Served::InProcess(_) => None,
        }
    }

    /// What starting the emulators' threads real-time said.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }
}
