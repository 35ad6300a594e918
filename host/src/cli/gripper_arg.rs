//! The `--gripper` option of `run` and `ui`: `sim` starts the gripper's
//! Modbus RTU emulator on a pseudo-terminal (its thread real-time where
//! permitted, the cell's cube between the fingers whenever they close);
//! anything else names a serial device.

use twinarm_shared::CellSpec;

use crate::cli::CmdError;
use crate::gripper::{CTEK_MAP, SimGripper};
use crate::run::thread_priority::{EMULATOR_PRIORITY, spawn_realtime};

/// The serial device to open for `arg`, and the emulator behind it for
/// `sim` (the caller keeps it alive as long as the device is used).
pub(crate) fn gripper_port(arg: &str, cell: &CellSpec) -> Result<(String, Option<SimGripper>), CmdError> {
    if arg != "sim" {
        return Ok((arg.to_string(), None));
    }
    let (sim, note) = spawn_realtime("gripper emulator", EMULATOR_PRIORITY, || {
        SimGripper::spawn(CTEK_MAP, cell.gripper.max_opening_m)
    });
    eprintln!("twinarm: {note}");
    let sim = sim.map_err(|e| CmdError::Link(format!("gripper emulator: {e}")))?;
    sim.set_cube_width_m(Some(cell.cube_size_m[0]));
    Ok((sim.client_path().to_string(), Some(sim)))
}
