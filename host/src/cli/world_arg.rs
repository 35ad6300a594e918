//! The emulated cell's world options of `run`, `ui` and `sim-cell`:
//! `--displace-cube ID:DX_M,DY_M[,DYAW_DEG]` (a world cube off the planner's
//! scene) and `--noise` (the world's grasp slip and release error), and the
//! cell started with them: the controller emulator and the gripper emulator
//! sharing one world, their threads real-time where permitted.

use twinarm_shared::{CellSpec, RobotModel};

use super::experiment::NoiseChoice;
use crate::cell_world::{Displacement, WorldNoise};
use crate::cli::CmdError;
use crate::input::InputError;
use crate::planner::HOME;
use crate::run::{CellArm, CellGripper, SimCell, SimCellConfig};

/// `--displace-cube` and `--noise`.
#[derive(Debug, Clone, clap::Args)]
pub(crate) struct WorldArgs {
    /// In the emulated cell's world, cube ID stands DX_M, DY_M (and DYAW_DEG) off the planner's scene, in every scene (repeatable; needs --robot sim or emulated and --gripper sim or emulated)
    #[arg(long, value_name = "ID:DX_M,DY_M[,DYAW_DEG]")]
    pub(crate) displace_cube: Vec<String>,
    /// Errors: realistic gives the world its grasp slip and release error (host/src/experiment/noise.rs; `run` also gives its planner the perceived scene)
    #[arg(long, value_enum, default_value_t = NoiseChoice::None)]
    pub(crate) noise: NoiseChoice,
}

impl WorldArgs {
    /// The parsed `--displace-cube` values.
    pub(crate) fn displacements(&self) -> Result<Vec<Displacement>, InputError> {
        self.displace_cube
            .iter()
            .map(|d| Displacement::parse(d).map_err(|e| InputError::new("--displace-cube", e)))
            .collect()
    }

    /// The world's own errors of `--noise`, their draws seeded with `seed`.
    pub(crate) fn world_noise(&self, seed: u64) -> Option<WorldNoise> {
        self.noise.model().map(|n| WorldNoise {
            grasp_slip_sigma_m: n.grasp_offset_sigma_m,
            release_sigma_m: n.repeatability_sigma_m,
            seed,
        })
    }
}

/// How the emulated cell serves the gripper of `--gripper ARG`: `sim` its
/// pty, `emulated` in process; `None` for a serial device (the world is not used).
pub(crate) fn cell_gripper(arg: &str) -> Option<CellGripper> {
    match arg {
        "sim" => Some(CellGripper::Pty),
        "emulated" => Some(CellGripper::InProcess),
        _ => None,
    }
}

/// Starts the emulated cell at the home pose on `ports` (0: any free one)
/// and prints what starting its threads real-time said.
pub(crate) fn spawn_cell(
    model: &RobotModel,
    cell: &CellSpec,
    arm: CellArm,
    ports: [u16; 2],
    gripper: CellGripper,
    displacements: Vec<Displacement>,
    noise: Option<WorldNoise>,
) -> Result<SimCell, String> {
    let sim = SimCell::spawn(&SimCellConfig {
        model: *model,
        cell: *cell,
        start: HOME,
        arm,
        ports,
        gripper,
        displacements,
        noise,
    })?;
    for note in sim.notes() {
        eprintln!("twinarm: {note}");
    }
    Ok(sim)
}

/// The emulated cell of a command whose `--robot` is the cell's arm `arm`
/// (`sim`: the controller emulator; `emulated`: in process; none for
/// another robot) and `--gripper gripper`, and whether its world is used
/// (its gripper `sim` or `emulated`). Displacements without the world are
/// refused.
pub(crate) fn sim_cell(
    args: &WorldArgs,
    arm: Option<CellArm>,
    gripper: &str,
    model: &RobotModel,
    cell: &CellSpec,
    seed: u64,
) -> Result<Option<(SimCell, bool)>, CmdError> {
    let displacements = args.displacements()?;
    let gripper = cell_gripper(gripper);
    let Some(arm) = arm.filter(|_| gripper.is_some() || displacements.is_empty()) else {
        if displacements.is_empty() {
            return Ok(None);
        }
        return Err(InputError::new(
            "--displace-cube",
            "the emulated cell's world needs --robot sim with --gripper sim or emulated (`run` takes --robot emulated too)",
        )
        .into());
    };
    // another gripper than the emulated cell's: the world is not used
    let served = gripper.unwrap_or(CellGripper::InProcess);
    let sim =
        spawn_cell(model, cell, arm, [0, 0], served, displacements, args.world_noise(seed)).map_err(CmdError::Link)?;
    Ok(Some((sim, gripper.is_some())))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use clap::Parser;

    use super::*;

    #[derive(Debug, Parser)]
    struct Cmd {
        #[command(flatten)]
        world: WorldArgs,
    }

    #[test]
    fn the_world_options_parse_or_name_the_bad_value() {
        let a = Cmd::try_parse_from(["x", "--displace-cube", "0:0.02,0", "--displace-cube", "3:0,-0.01,5"])
            .unwrap()
            .world;
        let d = a.displacements().unwrap();
        assert_eq!((d[0].cube, d[0].dxy_m), (0, [0.02, 0.0]));
        assert_eq!(d[1].cube, 3);
        assert!(a.world_noise(1).is_none());
        let a = Cmd::try_parse_from(["x", "--noise", "realistic"]).unwrap().world;
        assert!(a.world_noise(7).is_some_and(|n| n.seed == 7 && n.release_sigma_m > 0.0));
        let bad = Cmd::try_parse_from(["x", "--displace-cube", "0:0.02"]).unwrap().world;
        let e = bad.displacements().unwrap_err().to_string();
        assert!(e.contains("--displace-cube") && e.contains("ID:DX_M,DY_M"), "{e}");
    }

    #[test]
    fn displacements_without_the_world_are_refused_and_no_world_is_started_for_another_robot() {
        let a = Cmd::try_parse_from(["x", "--displace-cube", "0:0.02,0"]).unwrap().world;
        let model = twinarm_shared::JAKA_ZU3;
        let cell = twinarm_shared::PAPER_CELL;
        for (arm, gripper) in [
            (None, "sim"),
            (Some(CellArm::Controller), "/dev/ttyUSB0"),
            (Some(CellArm::InProcess), "/dev/ttyUSB0"),
        ] {
            let e = sim_cell(&a, arm, gripper, &model, &cell, 1).err().unwrap();
            assert!(format!("{e:?}").contains("--displace-cube"), "{e:?}");
        }
        let none = Cmd::try_parse_from(["x"]).unwrap().world;
        assert!(sim_cell(&none, None, "sim", &model, &cell, 1).unwrap().is_none());
    }
}
