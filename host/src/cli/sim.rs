//! `twinarm sim-controller`, `twinarm sim-gripper` and `twinarm sim-cell`:
//! the emulators as processes (`sim-cell`: both, sharing one world, with
//! the world's port). Each prints one JSON line saying where it serves, then
//! serves until the process is ended.

use core::time::Duration;
use std::io::Write;

use serde::Serialize;
use twinarm_shared::{JointVector, PAPER_CELL, RobotModel};

use crate::cli::{CmdError, Output};
use crate::gripper::{CTEK_MAP, SimGripper};
use crate::input::{self, InputError};
use crate::jaka::sim_robot::SERVO_TIME_CONSTANT_S;
use crate::jaka::{SimController, SimControllerConfig};

/// Arguments of `twinarm sim-controller`.
#[derive(Debug, clap::Args)]
pub(crate) struct SimControllerArgs {
    /// Command port on 127.0.0.1 (0: any free port, printed)
    #[arg(long, default_value_t = crate::jaka::protocol::COMMAND_PORT)]
    port: u16,
    /// Status stream port on 127.0.0.1 (0: any free port, printed)
    #[arg(long, default_value_t = crate::jaka::protocol::STATUS_PORT)]
    status_port: u16,
    /// Joints at start q1,...,q6 in radians (default all zero)
    #[arg(long, value_name = "Q1,...,Q6", allow_hyphen_values = true)]
    start: Option<String>,
    /// Status message period, milliseconds
    #[arg(long, default_value_t = 8)]
    status_period_ms: u64,
    /// In servo mode, more consecutive 8 ms controller cycles than this with no new servo_j is a stream fault (the robot holds and leaves servo mode; JAKA's network-exception time, about 100 ms)
    #[arg(long, value_name = "CYCLES", default_value_t = crate::jaka::servo_cycle::DEFAULT_LATE_LIMIT_CYCLES,
          value_parser = clap::value_parser!(u32).range(1..=10_000))]
    late_limit_cycles: u32,
}

#[derive(Debug, Serialize)]
struct ControllerReady {
    command_addr: String,
    status_addr: String,
    servo_time_constant_s: f32,
    status_period_s: f64,
    late_limit_cycles: u32,
}

/// Arguments of `twinarm sim-gripper`.
#[derive(Debug, clap::Args)]
pub(crate) struct SimGripperArgs {
    /// Serve on a new pseudo-terminal pair (required: the only transport); the client's path is printed
    #[arg(long)]
    pty: bool,
    /// A cube of this width (metres) is between the fingers: closing stops on it (caught)
    #[arg(long, value_name = "M")]
    cube_width_m: Option<String>,
}

#[derive(Debug, Serialize)]
struct GripperReady<'a> {
    port: &'a str,
    unit: &'a str,
    slave: u8,
    baud: u32,
    max_opening_m: f32,
    cube_width_m: Option<f32>,
}

/// Arguments of `twinarm sim-cell`.
#[derive(Debug, clap::Args)]
pub(crate) struct SimCellArgs {
    /// Controller command port on 127.0.0.1 (0: any free port, printed)
    #[arg(long, default_value_t = crate::jaka::protocol::COMMAND_PORT)]
    port: u16,
    /// Controller status stream port on 127.0.0.1 (0: any free port, printed)
    #[arg(long, default_value_t = crate::jaka::protocol::STATUS_PORT)]
    status_port: u16,
    /// The world's port on 127.0.0.1 for `twinarm run --world` (0: any free port, printed)
    #[arg(long, default_value_t = 0)]
    world_port: u16,
    #[command(flatten)]
    world: super::world_arg::WorldArgs,
}

#[derive(Debug, Serialize)]
struct CellReady<'a> {
    command_addr: String,
    status_addr: String,
    gripper_port: &'a str,
    world_addr: String,
    displaced_cubes: usize,
}

fn print_ready(value: &impl Serialize) -> Result<(), CmdError> {
    let line = serde_json::to_string(value).map_err(|e| CmdError::Output(e.to_string()))?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}")
        .and_then(|()| out.flush())
        .map_err(|e| CmdError::Output(e.to_string()))
}

fn serve_forever() -> ! {
    loop {
        std::thread::park();
    }
}

/// Runs `twinarm sim-controller`: returns only on error.
pub(crate) fn controller(args: &SimControllerArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let start = match &args.start {
        Some(text) => input::joints("--start", text, model)?,
        None => JointVector::ZERO,
    };
    if args.status_period_ms == 0 || args.status_period_ms > 1000 {
        return Err(InputError::new("--status-period-ms", "must be 1 to 1000").into());
    }
    let mut config = SimControllerConfig::loopback(args.port, args.status_port);
    config.model = *model;
    config.start = start;
    config.status_period = Duration::from_millis(args.status_period_ms);
    config.late_limit_cycles = args.late_limit_cycles;
    // a stand-in for a controller with real-time firmware: its threads on SCHED_FIFO where permitted
    let (sim, note) = crate::run::thread_priority::spawn_realtime(
        "controller emulator",
        crate::run::thread_priority::EMULATOR_PRIORITY,
        || SimController::spawn(config),
    );
    let sim = sim.map_err(|e| {
        InputError::new(
            "--port",
            format!(
                "cannot listen on 127.0.0.1:{} and 127.0.0.1:{}: {e}",
                args.port, args.status_port
            ),
        )
    })?;
    // said once serving, so a refusal stays one error line
    eprintln!("twinarm: {note}");
    print_ready(&ControllerReady {
        command_addr: sim.command_addr().to_string(),
        status_addr: sim.status_addr().to_string(),
        servo_time_constant_s: SERVO_TIME_CONSTANT_S,
        status_period_s: Duration::from_millis(args.status_period_ms).as_secs_f64(),
        late_limit_cycles: args.late_limit_cycles,
    })?;
    serve_forever()
}

/// Runs `twinarm sim-gripper`: returns only on error.
pub(crate) fn gripper(args: &SimGripperArgs) -> Result<Output, CmdError> {
    if !args.pty {
        return Err(InputError::new(
            "--pty",
            "is required: the emulator serves on a pseudo-terminal pair only",
        )
        .into());
    }
    let max_opening_m = PAPER_CELL.gripper.max_opening_m;
    let cube = match &args.cube_width_m {
        Some(text) => {
            let w = input::finite("--cube-width-m", text)?;
            if !(w > 0.0 && w <= max_opening_m) {
                return Err(InputError::new(
                    "--cube-width-m",
                    format!("{w} m is outside (0, {max_opening_m}] m, the gripper's opening"),
                )
                .into());
            }
            Some(w)
        }
        None => None,
    };
    let (sim, note) = crate::run::thread_priority::spawn_realtime(
        "gripper emulator",
        crate::run::thread_priority::EMULATOR_PRIORITY,
        || SimGripper::spawn(CTEK_MAP, max_opening_m),
    );
    let sim = sim.map_err(|e| InputError::new("--pty", format!("cannot create a pseudo-terminal pair: {e}")))?;
    sim.set_cube_width_m(cube);
    eprintln!("twinarm: {note}");
    print_ready(&GripperReady {
        port: sim.client_path(),
        unit: CTEK_MAP.unit,
        slave: CTEK_MAP.slave,
        baud: CTEK_MAP.baud,
        max_opening_m,
        cube_width_m: cube,
    })?;
    serve_forever()
}

/// Runs `twinarm sim-cell`: returns only on error.
pub(crate) fn cell(args: &SimCellArgs, model: &RobotModel) -> Result<Output, CmdError> {
    let displacements = args.world.displacements()?;
    let cell = PAPER_CELL;
    // the standard groups, as `twinarm run` plans them
    let experiment = crate::experiment::ExperimentConfig {
        method: crate::experiment::MethodName::Ik,
        groups: 1,
        seed: 1,
        scenes: crate::scene_gen::SceneMode::Paper,
        noise: args.world.noise.model(),
    };
    let config = crate::run::SimCellConfig {
        model: *model,
        cell,
        start: crate::planner::HOME,
        arm: crate::run::CellArm::Controller,
        ports: [args.port, args.status_port],
        gripper: crate::run::CellGripper::Pty,
        displacements,
        noise: args.world.world_noise(experiment.seed),
    };
    let sim = crate::run::SimCell::spawn(&config).map_err(|e| InputError::new("--port", e))?;
    let tasks = crate::run::WorldTasks::new(std::sync::Arc::clone(sim.world()), &experiment).map_err(CmdError::Link)?;
    let server = crate::run::WorldServer::spawn(tasks, args.world_port).map_err(|e| {
        InputError::new(
            "--world-port",
            format!("cannot listen on 127.0.0.1:{}: {e}", args.world_port),
        )
    })?;
    for note in sim.notes() {
        eprintln!("twinarm: {note}");
    }
    let addrs = sim
        .robot_addrs()
        .ok_or_else(|| CmdError::Link("the emulated cell has no controller emulator".into()))?;
    print_ready(&CellReady {
        command_addr: addrs.command.to_string(),
        status_addr: addrs.status.to_string(),
        gripper_port: sim.gripper_path().unwrap_or_default(),
        world_addr: server.addr().to_string(),
        displaced_cubes: config.displacements.len(),
    })?;
    serve_forever()
}
