//! The `twinarm` command line: argument definitions, dispatch, output and
//! exit codes (0 ok, 2 bad input, 3 IK not converged, 1 cannot write output,
//! 4 the controller or gripper link failed).

use std::ffi::OsString;
use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use twinarm_shared::{JAKA_ZU3, RobotModel};

use crate::bench_cmd::{self, BenchIkArgs};
use crate::bench_collision_cmd::{self, BenchCollisionArgs};
use crate::bench_env_cmd::{self, BenchEnvArgs};
use crate::bench_ipc_cmd::{self, BenchIpcArgs};
use crate::bench_perception_cmd::{self, BenchPerceptionArgs};
use crate::bench_policy_cmd::{self, BenchPolicyArgs};
use crate::bench_train_cmd::{self, BenchTrainArgs};
use crate::diag_cmd::{self, DiagCommand};
use crate::experiment_cmd::{self, ExperimentArgs};
use crate::fk_cmd::{self, FkArgs};
use crate::ik_cmd::{self, IkArgs};
use crate::input::InputError;
use crate::perceive_cmd::{self, PerceiveArgs};
use crate::plan_cmd::{self, CheckArgs, PlanArgs};
use crate::policy_cmd::{self, PolicyCommand};
use crate::reach_cmd::{self, ReachArgs};
use crate::render_cmd::{self, RenderArgs};
use crate::replay_cmd::{self, ReplayArgs};
use crate::robot_file::{self, RobotFileError};
use crate::run_cmd::{self, RunArgs};
use crate::scene_cmd::{self, SceneCmdError, SceneCommand};
use crate::sim_cmd::{self, SimControllerArgs, SimGripperArgs};
use crate::train_cmd::{self, TrainArgs};
use crate::ui::{self, UiArgs};

/// Exit code for bad input (clap uses it for usage errors too).
pub(crate) const EXIT_BAD_INPUT: u8 = 2;
/// Exit code when IK did not converge (the JSON result is still printed).
pub(crate) const EXIT_NOT_CONVERGED: u8 = 3;
/// Exit code when the output cannot be written.
const EXIT_OUTPUT: u8 = 1;

/// twinarm: pick-and-place planner for a JAKA Zu3 arm.
///
/// Results are JSON on stdout; errors are one line on stderr.
/// Exit codes: 0 ok, 2 bad input, 3 IK did not converge, 1 output could not be written,
/// 4 the controller or gripper link failed.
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
}

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub(crate) enum CmdError {
    /// A command-line value is refused.
    #[error(transparent)]
    Input(#[from] InputError),
    /// The robot file is refused.
    #[error(transparent)]
    RobotFile(#[from] RobotFileError),
    /// A scene command's cell or scene is refused.
    #[error(transparent)]
    Scene(#[from] SceneCmdError),
    /// The output could not be made or written.
    #[error("cannot write the output: {0}")]
    Output(String),
    /// The controller or gripper link failed.
    #[error("{0}")]
    Link(String),
}

impl CmdError {
    fn exit_code(&self) -> u8 {
        match self {
            Self::Input(_) | Self::RobotFile(_) | Self::Scene(_) => EXIT_BAD_INPUT,
            Self::Output(_) => EXIT_OUTPUT,
            Self::Link(_) => diag_cmd::EXIT_LINK,
        }
    }
}

/// What a command prints on stdout, and its exit code.
#[derive(Debug)]
pub(crate) struct Output {
    pub(crate) json: String,
    pub(crate) exit_code: u8,
}

impl Output {
    /// `value` as one line of JSON with exit code `exit_code`.
    pub(crate) fn json(value: &impl serde::Serialize, exit_code: u8) -> Result<Self, CmdError> {
        let json = serde_json::to_string(value).map_err(|e| CmdError::Output(e.to_string()))?;
        Ok(Self { json, exit_code })
    }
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
        let result = render_cmd::run(args).and_then(|png| {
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
        return run_cmd::run(args, cli.robot.as_deref(), &JAKA_ZU3);
    }
    let model = load_model(cli.robot.as_ref())?;
    match &cli.command {
        Command::Fk(args) => fk_cmd::run(args, &model),
        Command::Ik(args) => ik_cmd::run(args, &model),
        Command::Bench(BenchCommand::Ik(args)) => bench_cmd::run(args, &model),
        Command::Bench(BenchCommand::Collision(args)) => bench_collision_cmd::run(args, &model),
        Command::Bench(BenchCommand::Policy(args)) => bench_policy_cmd::run(args),
        Command::Policy(cmd) => policy_cmd::run(cmd),
        Command::Bench(BenchCommand::Env(args)) => bench_env_cmd::run(args, &model),
        Command::Bench(BenchCommand::Train(args)) => bench_train_cmd::run(args),
        Command::Bench(BenchCommand::Perception(args)) => bench_perception_cmd::run(args),
        Command::Bench(BenchCommand::Ipc(args)) => bench_ipc_cmd::run(args, &model),
        Command::Scene(cmd) => scene_cmd::run(cmd),
        Command::Experiment(args) => experiment_cmd::run(args, &model),
        Command::Plan(args) => plan_cmd::plan(args, &model),
        Command::Check(args) => plan_cmd::check(args, &model),
        Command::Reach(args) => reach_cmd::run(args, &model),
        Command::Train(args) => train_cmd::run(args),
        Command::SimController(args) => sim_cmd::controller(args, &model),
        Command::SimGripper(args) => sim_cmd::gripper(args),
        Command::Diag(cmd) => diag_cmd::run(cmd, &model),
        Command::Perceive(args) => perceive_cmd::run(args),
        // run_with writes its PNG bytes before it gets here
        Command::Run(_) => Err(CmdError::Output("run is dispatched before the model is loaded".into())),
        Command::Render(_) => Err(CmdError::Output("render writes PNG bytes, not a line of text".into())),
        Command::Replay(args) => replay_cmd::run(args),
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
