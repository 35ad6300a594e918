//! The `twinarm` command line: argument definitions, dispatch, output and
//! exit codes (0 ok, 2 bad input, 3 IK not converged, 1 cannot write output,
//! 4 the controller or gripper link failed, 5 an internal error).

use std::ffi::OsString;
use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use twinarm_shared::{JAKA_ZU3, RobotModel};

pub(crate) mod bench;
pub(crate) mod cell_arg;
mod diag;
mod experiment;
mod fk;
mod gripper_arg;
mod ik;
mod output;
mod perceive;
mod plan;
mod policy;
mod policy_card;
mod reach;
mod render;
mod replay;
mod run;
mod scene;
mod sim;
mod train;
mod ui;
mod world_arg;

use crate::robot_file::{self, RobotFileError};
use bench::collision::BenchCollisionArgs;
use bench::env::BenchEnvArgs;
use bench::ik::BenchIkArgs;
use bench::ipc::BenchIpcArgs;
use bench::lateness::BenchLoopArgs;
use bench::perception::BenchPerceptionArgs;
use bench::policy::BenchPolicyArgs;
use bench::train::BenchTrainArgs;
use diag::DiagCommand;
use experiment::ExperimentArgs;
use fk::FkArgs;
use ik::IkArgs;
pub(crate) use output::{CmdError, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_LINK, EXIT_NOT_CONVERGED, Output};
use perceive::PerceiveArgs;
use plan::{CheckArgs, PlanArgs};
use policy::PolicyCommand;
use reach::ReachArgs;
use render::RenderArgs;
use replay::ReplayArgs;
use run::RunArgs;
use scene::SceneCommand;
use sim::{SimCellArgs, SimControllerArgs, SimGripperArgs};
use train::TrainArgs;
use ui::UiArgs;

/// twinarm: pick-and-place planner for a JAKA Zu3 arm.
///
/// Results are JSON on stdout; errors are one line on stderr.
/// Exit codes: 0 ok, 2 bad input, 3 IK did not converge, 1 output could not be written,
/// 4 the controller or gripper link failed, 5 an internal error.
#[derive(Debug, Parser)]
#[command(name = "twinarm", version)]
struct Cli {
    /// Robot model file (TOML, the format of assets/robot/jaka_zu3.toml).
    /// Default: the built-in JAKA Zu3 model (twinarm_shared::JAKA_ZU3, equal
    /// to that file), so twinarm works from any directory.
    #[arg(long, global = true, value_name = "FILE")]
    robot: Option<PathBuf>,

    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Forward kinematics: flange, TCP and joint frames for one joint vector
    Fk(FkArgs),
    /// Inverse kinematics: joints that put the TCP at a position, tool straight down
    Ik(IkArgs),
    /// Run the paper's experiment on the twin and print its Fig. 9 table
    Experiment(ExperimentArgs),
    /// Plan one pick-and-place task in a scene and screen it in the twin
    Plan(PlanArgs),
    /// Check one arm configuration against a scene: collision, pair, clearance
    Check(CheckArgs),
    /// Grasp reachability over the picking area and for the standard groups' cubes
    Reach(ReachArgs),
    /// Benchmarks, figures printed as JSON (build with --release for timings)
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Scenes: generate one from a seed, or check a scene file
    #[command(subcommand)]
    Scene(SceneCommand),
    /// Policies: run one on an observation
    #[command(subcommand)]
    Policy(PolicyCommand),
    /// Train the policy with PPO on the twin: curricula chained, ONNX files, logs, model cards
    Train(TrainArgs),
    /// JAKA controller emulator on loopback (JSON commands, status stream); serves until ended
    SimController(SimControllerArgs),
    /// Gripper emulator (Modbus RTU) on a pseudo-terminal pair; serves until ended
    SimGripper(SimGripperArgs),
    /// The emulated cell: the controller and gripper emulators sharing one world (cubes gripped only between the fingers, placements measured by the rear camera), and the world's port for `twinarm run --world`; serves until ended
    SimCell(SimCellArgs),
    /// Diagnostics of the controller and gripper links (no motion)
    #[command(subcommand)]
    Diag(DiagCommand),
    /// A scene from a camera image: ArUco markers to cubes and obstacles (scene JSON on stdout)
    Perceive(PerceiveArgs),
    /// A synthetic camera image of a scene file (PNG on stdout)
    Render(RenderArgs),
    /// Summarise a recording (as `--record` writes it); bad, truncated or other-version files are refused
    Replay(ReplayArgs),
    /// The twin on a web page: serves the page and its WebSocket API; `--robot sim|tcp://HOST:PORT` picks the arm
    Ui(UiArgs),
    /// Plan the standard groups and execute the certified tasks through twinarm-rt on the robot
    /// (`--robot sim|tcp://HOST:PORT`, default sim: emulated controller and gripper; the model is the built-in one)
    Run(RunArgs),
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Time full-pose IK over random targets in the cell's picking and place areas
    Ik(BenchIkArgs),
    /// Time the twin: one configuration check, and certifying whole pick-and-place paths
    Collision(BenchCollisionArgs),
    /// Time one policy forward pass: the core's int8 pass, tract f32, tract int8
    Policy(BenchPolicyArgs),
    /// Time the training environment: steps per second, one thread and all threads
    Env(BenchEnvArgs),
    /// Time the PPO trainer: one minibatch on one and all threads, and whole updates (training steps/s)
    Train(BenchTrainArgs),
    /// Perception on rendered images of the standard groups: detection, errors, time
    Perception(BenchPerceptionArgs),
    /// IPC round trip host -> twinarm-rt -> host, controller step time, loop jitter at 1 kHz
    Ipc(BenchIpcArgs),
    /// Wake-up lateness of twinarm-rt's 1 kHz loop beside cyclictest's (rt-tests), alternating in one run
    Loop(BenchLoopArgs),
}

/// Runs `twinarm` with the process's arguments: prints the result on stdout
/// or one error line on stderr, and returns the exit code. Never panics on
/// bad input.
pub fn run() -> ExitCode {
    ExitCode::from(run_with(std::env::args_os()))
}

fn run_with(args: impl IntoIterator<Item = OsString>) -> u8 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // usage errors go to stderr with exit 2; --help and --version to stdout with 0
            let _ = e.print();
            return u8::try_from(e.exit_code()).unwrap_or(EXIT_BAD_INPUT);
        }
    };
    if let Command::Render(args) = &cli.command {
        // the one command whose output is bytes, not a line of text
        let result = render::run(args).and_then(|png| {
            let mut stdout = io::stdout().lock();
            stdout
                .write_all(&png)
                .and_then(|()| stdout.flush())
                .map_err(|e| CmdError::Output(e.to_string()))
        });
        return match result {
            Ok(()) => 0,
            Err(e) => {
                let _ = writeln!(io::stderr(), "twinarm: error: {e}");
                e.exit_code()
            }
        };
    }
    let result = execute(&cli).and_then(|out| {
        let mut stdout = io::stdout().lock();
        writeln!(stdout, "{}", out.json)
            .and_then(|()| stdout.flush())
            .map_err(|e| CmdError::Output(e.to_string()))?;
        Ok(out.exit_code)
    });
    match result {
        Ok(code) => code,
        Err(e) => {
            let _ = writeln!(io::stderr(), "twinarm: error: {e}");
            e.exit_code()
        }
    }
}

fn load_model(robot: Option<&PathBuf>) -> Result<RobotModel, RobotFileError> {
    match robot {
        Some(path) => robot_file::load(path),
        None => Ok(JAKA_ZU3),
    }
}

fn execute(cli: &Cli) -> Result<Output, CmdError> {
    if let Command::Ui(args) = &cli.command {
        // for `ui`, `--robot sim|tcp://HOST:PORT` names the arm to drive, any other value a model file
        let link = cli.robot.as_ref().and_then(|p| p.to_str()).filter(|t| ui::is_link(t));
        let model = load_model(cli.robot.as_ref().filter(|_| link.is_none()))?;
        return ui::run(args, link, &model);
    }
    if let Command::Run(args) = &cli.command {
        // for `run`, --robot names the robot to run on, not a model file
        return run::run(args, cli.robot.as_deref(), &JAKA_ZU3);
    }
    let model = load_model(cli.robot.as_ref())?;
    match &cli.command {
        Command::Fk(args) => fk::run(args, &model),
        Command::Ik(args) => ik::run(args, &model),
        Command::Bench(BenchCommand::Ik(args)) => bench::ik::run(args, &model),
        Command::Bench(BenchCommand::Collision(args)) => bench::collision::run(args, &model),
        Command::Bench(BenchCommand::Policy(args)) => bench::policy::run(args),
        Command::Policy(cmd) => policy::run(cmd),
        Command::Bench(BenchCommand::Env(args)) => bench::env::run(args, &model),
        Command::Bench(BenchCommand::Train(args)) => bench::train::run(args),
        Command::Bench(BenchCommand::Perception(args)) => bench::perception::run(args),
        Command::Bench(BenchCommand::Ipc(args)) => bench::ipc::run(args, &model),
        Command::Bench(BenchCommand::Loop(args)) => bench::lateness::run(args, &model),
        Command::Scene(cmd) => scene::run(cmd),
        Command::Experiment(args) => experiment::run(args, &model),
        Command::Plan(args) => plan::plan(args, &model),
        Command::Check(args) => plan::check(args, &model),
        Command::Reach(args) => reach::run(args, &model),
        Command::Train(args) => train::run(args),
        Command::SimController(args) => sim::controller(args, &model),
        Command::SimGripper(args) => sim::gripper(args),
        Command::SimCell(args) => sim::cell(args, &model),
        Command::Diag(cmd) => diag::run(cmd, &model),
        Command::Perceive(args) => perceive::run(args),
        // run_with writes its PNG bytes before it gets here
        Command::Run(_) => Err(CmdError::Output("run is dispatched before the model is loaded".into())),
        Command::Render(_) => Err(CmdError::Output("render writes PNG bytes, not a line of text".into())),
        Command::Replay(args) => replay::run(args),
        Command::Ui(_) => Err(CmdError::Output("ui is dispatched above".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }
}
