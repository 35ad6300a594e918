//! The `--gripper` option of `run` and `ui`: `sim` starts the gripper's
//! Modbus RTU emulator on a pseudo-terminal (its thread real-time where
//! permitted); `emulated` is the emulated gripper in this process, no port;
//! anything else names a serial device. In both emulations the cell's cube
//! is between the fingers whenever they close.

use twinarm_shared::CellSpec;

use crate::cli::CmdError;
use crate::gripper::{CTEK_MAP, SimGripper};
use crate::run::thread_priority::{EMULATOR_PRIORITY, spawn_realtime};
use crate::run::{EmulatedGripper, GripperLink};

/// The `--gripper` value's help text.
pub(crate) const GRIPPER_VALUES: &str = "sim|emulated|/dev/ttyX";

/// The gripper link for `arg`, and the emulator behind it for `sim` (the
/// caller keeps it alive as long as the link is used).
pub(crate) fn gripper_link(arg: &str, cell: &CellSpec) -> Result<(GripperLink, Option<SimGripper>), CmdError> {
    let cube_m = Some(cell.cube_size_m[0]);
    match arg {
        "emulated" => {
            let g = EmulatedGripper::new(CTEK_MAP, cell.gripper.max_opening_m);
            g.set_cube_width_m(cube_m);
            Ok((GripperLink::Emulated(g), None))
        }
        "sim" => {
            let (sim, note) = spawn_realtime("gripper emulator", EMULATOR_PRIORITY, || {
                SimGripper::spawn(CTEK_MAP, cell.gripper.max_opening_m)
            });
            eprintln!("twinarm: {note}");
            let sim = sim.map_err(|e| CmdError::Link(format!("gripper emulator: {e}")))?;
            sim.set_cube_width_m(cube_m);
            Ok((GripperLink::Modbus(sim.client_path().to_string()), Some(sim)))
        }
        device => Ok((GripperLink::Modbus(device.to_string()), None)),
    }
}
