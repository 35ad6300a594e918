//! `twinarm run`: the experiment executed. The host plans every task of the
//! standard groups with the chosen method; the certified ones run through
//! `twinarm-rt` (a child process, over iceoryx2) on the robot and the
//! gripper; the others are reported and not executed. With `sim` (the
//! default) the JAKA controller and the gripper are emulated in this process
//! (loopback TCP, a pseudo-terminal pair).

use core::cell::{Cell, RefCell};
use core::ops::ControlFlow;
use core::time::Duration;
use std::net::ToSocketAddrs;
use std::path::PathBuf;
use std::sync::Arc;

use serde::Serialize;
use twinarm_shared::{CellSpec, PAPER_CELL, RobotModel};

use crate::atomic_write::write_atomic;
use crate::cli::{CmdError, Output};
use crate::experiment::{self, ExperimentConfig, MethodName, Placing, Summary, TaskRecord};
use crate::input::InputError;
use crate::planner::PlanMethod;
use crate::planner::{HOME, TaskGeometry};
use crate::record::{ExecutedSample, GripperEvent, RecordedFault, Recorder};
use crate::run::bounds::{FollowingErrorBound, tracking_bound_rad};
use crate::run::return_move::return_move;
use crate::run::{
    ArmLink, CellArm, Executor, ExecutorConfig, MissedGrip, RobotAddrs, RunError, RunStats, TaskExecution, TaskInput,
    WorldTasks, locate,
};
use crate::scene_gen::SceneMode;
use crate::stats::quantile;
use crate::twin::{Twin, TwinConfig};

/// Arguments of `twinarm run` (its `--robot` is the global one, read as the robot to run on).
#[derive(Debug, clap::Args)]
pub(crate) struct RunArgs {
    /// The gripper: sim (its Modbus RTU emulator on a pseudo-terminal pair in this process), emulated (the emulated gripper in this process, no port) or a serial device
    #[arg(long, default_value = "sim", value_name = super::gripper_arg::GRIPPER_VALUES)]
    gripper: String,
    /// Planning method
    #[arg(long, value_enum, default_value_t = MethodName::Adaptive)]
    method: MethodName,
    /// Number of standard groups of seven tasks
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=1000))]
    groups: u64,
    /// The twinarm-rt binary (default: TWINARM_RT_BIN, else beside this executable)
    #[arg(long, value_name = "PATH")]
    rt_bin: Option<PathBuf>,
    /// Write the per-task records, executions and figures as JSON to this file
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write a recording of the run (plans, certified and executed trajectories, gripper events, faults) to this file
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Status stream port of a tcp:// robot
    #[arg(long, default_value_t = crate::jaka::protocol::STATUS_PORT)]
    status_port: u16,
    /// The core's servo period, milliseconds (JAKA servo_j: 8)
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=100))]
    period_ms: u32,
    /// The approach policy of the adaptive method (default policies/adaptive_approach.int8.onnx)
    #[arg(long, value_name = "FILE")]
    policy: Option<PathBuf>,
    /// Most repair rollouts per task (adaptive)
    #[arg(long, value_name = "N", default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=1000))]
    tries: u32,
    /// The emulated cell's world served by `twinarm sim-cell` (its world_addr), for a --robot tcp:// run on it
    #[arg(long, value_name = "tcp://HOST:PORT")]
    world: Option<String>,
    #[command(flatten)]
    world_args: super::world_arg::WorldArgs,
}

/// The robot to run on, from `--robot`.
#[derive(Clone, Debug, PartialEq, Eq)]
enum RobotTarget {
    /// The JAKA controller's emulator on loopback ports, through the JAKA client.
    Sim,
    /// The emulated arm in this process, no socket.
    Emulated,
    /// A JAKA controller's command port.
    Tcp(core::net::SocketAddr),
}

fn robot_target(value: Option<&std::path::Path>) -> Result<RobotTarget, InputError> {
    let Some(v) = value else {
        return Ok(RobotTarget::Sim);
    };
    let text = v.to_string_lossy();
    if text == "sim" {
        Ok(RobotTarget::Sim)
    } else if text == "emulated" {
        Ok(RobotTarget::Emulated)
    } else if let Some(addr) = text.strip_prefix("tcp://") {
        addr.to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .map(RobotTarget::Tcp)
            .ok_or_else(|| InputError::new("--robot", format!("tcp://{addr}: not a HOST:PORT address")))
    } else {
        Err(InputError::new(
            "--robot",
            format!("{text:?}: `twinarm run` takes sim, emulated or tcp://HOST:PORT (the controller to run on)"),
        ))
    }
}

/// The world a `twinarm sim-cell` serves at `tcp://HOST:PORT`.
fn remote_world(text: &str, cell: &CellSpec) -> Result<WorldTasks, CmdError> {
    let addr = text
        .strip_prefix("tcp://")
        .and_then(|a| a.to_socket_addrs().ok())
        .and_then(|mut a| a.next())
        .ok_or_else(|| {
            InputError::new(
                "--world",
                format!("{text:?}: give tcp://HOST:PORT (sim-cell's world_addr)"),
            )
        })?;
    WorldTasks::remote(addr, cell).map_err(|e| InputError::new("--world", e).into())
}

/// The planner of `--method`: every method runs (its certified plans go
/// through the same executor).
fn planner(args: &RunArgs, model: &RobotModel, cell: &CellSpec) -> Result<Box<dyn PlanMethod>, CmdError> {
    Ok(crate::experiment::planners::build(
        args.method,
        args.policy.as_deref(),
        args.tries,
        1,
        model,
        cell,
    )?)
}

/// Where the figures come from.
#[derive(Debug, Serialize)]
struct Figures {
    tasks: usize,
    certified: usize,
    executed: usize,
    not_executed: usize,
    faults: usize,
    fault: Option<String>,
    max_deviation_rad: f32,
    max_setpoint_deviation_rad: f32,
    tracking_bound_rad: f32,
    digests_equal: bool,
    moves_between_groups: usize,
    jitter_p50_us: Option<f64>,
    jitter_p99_us: Option<f64>,
    jitter_max_us: Option<f64>,
    overruns: Option<u64>,
    step_work_p50_us: Option<f64>,
    step_work_p99_us: Option<f64>,
    core_steps: Option<u64>,
    tick_to_step_p50_us: Option<f64>,
    tick_to_step_p99_us: Option<f64>,
    answer_p50_us: Option<f64>,
    answer_p99_us: Option<f64>,
    /// Controller cycles with no new servo_j target (the controller's count; `None`: not reported).
    servo_late_cycles: Option<u64>,
    /// The longest run of them.
    servo_max_consecutive_late: Option<u32>,
    /// More consecutive late cycles than this are the controller's stream fault.
    servo_late_limit: Option<u32>,
    /// Core steps of a moving arm with no fresh measurement (the host answered late).
    stale_measurements: Option<u64>,
    /// The longest run of them.
    max_consecutive_stale: Option<u32>,
    /// How the arm stood when the run's end left servo mode.
    left_servo: Option<crate::run::LeftServo>,
    /// The core's following-error bound, radians, and where it comes from.
    following_error_rad: f32,
    following_error_source: String,
    period_ms: u32,
    robot: String,
    gripper: String,
    /// Every task that did not run on the robot, and why.
    not_executed_tasks: Vec<NotExecuted>,
    /// In the emulated cell's world: the executed grasps that closed on
    /// nothing (none: no world, the placing accuracy is the plan's).
    missed_grasps: Option<usize>,
}

/// A planned task that was not executed.
#[derive(Clone, Debug, Serialize)]
struct NotExecuted {
    group: u64,
    cube: u8,
    /// `not certified`, `faulted` or `after the fault`.
    reason: &'static str,
    /// The planner's failure, or the fault.
    detail: Option<String>,
}

/// Every record that is not in `executed` (group, cube) nor in `stopped`
/// (the faulted task and those after it), as not certified; then `stopped`.
fn not_executed(records: &[TaskRecord], executed: &[(u64, u8)], stopped: &[NotExecuted]) -> Vec<NotExecuted> {
    let mut out: Vec<NotExecuted> = records
        .iter()
        .filter(|r| {
            !executed.contains(&(r.group, r.cube)) && !stopped.iter().any(|s| (s.group, s.cube) == (r.group, r.cube))
        })
        .map(|r| NotExecuted {
            group: r.group,
            cube: r.cube,
            reason: "not certified",
            detail: r.failure.clone(),
        })
        .collect();
    out.extend(stopped.iter().cloned());
    out
}

#[derive(Serialize)]
struct Report<'a> {
    config: &'a ExperimentConfig,
    summary: &'a Summary,
    figures: &'a Figures,
    tasks: &'a [TaskRecord],
    executions: &'a [TaskExecution],
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

/// Runs `twinarm run`; `robot` is the global `--robot` value.
pub(crate) fn run(args: &RunArgs, robot: Option<&std::path::Path>, model: &RobotModel) -> Result<Output, CmdError> {
    let target = robot_target(robot)?;
    // iceoryx2's own warnings (e.g. "no config file") only on request: IOX2_LOG_LEVEL=warn
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let cell = PAPER_CELL;
    let core_bin = locate(args.rt_bin.as_deref()).map_err(|e| InputError::new("--rt-bin", e.to_string()))?;
    let planner = planner(args, model, &cell)?;
    let config = ExperimentConfig {
        method: args.method,
        groups: args.groups,
        seed: 1,
        scenes: SceneMode::Paper,
        noise: args.world_args.noise.model(),
    };
    // the emulated cell (one world for both emulators) lives as long as the run
    let cell_arm = match target {
        RobotTarget::Sim => Some(CellArm::Controller),
        RobotTarget::Emulated => Some(CellArm::InProcess),
        RobotTarget::Tcp(_) => None,
    };
    let sim_cell = super::world_arg::sim_cell(&args.world_args, cell_arm, &args.gripper, model, &cell, config.seed)?;
    let arm = match (&target, &sim_cell) {
        (_, Some((c, _))) => c.arm_link(),
        (RobotTarget::Tcp(command), None) => {
            let command = *command;
            let mut status = command;
            status.set_port(args.status_port);
            ArmLink::Jaka(RobotAddrs { command, status })
        }
        (RobotTarget::Sim | RobotTarget::Emulated, None) => {
            return Err(InputError::new("--robot", "sim and emulated need the emulated cell").into());
        }
    };
    let robot_name = arm.name();
    // the emulators' bound from their servo model; a controller's from the robot model
    let bound = match &target {
        RobotTarget::Tcp(_) => FollowingErrorBound::controller(model),
        RobotTarget::Sim | RobotTarget::Emulated => FollowingErrorBound::emulator(model, args.period_ms),
    };
    let (gripper, _sim_gripper) = match &sim_cell {
        Some((c, true)) => (c.gripper_link(), None),
        _ => super::gripper_arg::gripper_link(&args.gripper, &cell)?,
    };
    let mut world = match (&sim_cell, &args.world) {
        (Some((c, true)), None) => Some(WorldTasks::new(Arc::clone(c.world()), &config).map_err(CmdError::Link)?),
        (None, Some(addr)) => Some(remote_world(addr, &cell)?),
        (Some(_), Some(_)) => {
            return Err(
                InputError::new("--world", "is for a --robot tcp:// run; --robot sim has its own world").into(),
            );
        }
        _ => None,
    };
    let gripper_name = gripper.name();
    let exec_config = ExecutorConfig {
        model: *model,
        arm,
        gripper,
        core_bin,
        period_ms: args.period_ms,
        service_prefix: format!("twinarm_run_{}", std::process::id()),
        home: HOME,
        core_timeout: Duration::from_millis(200),
        following_error_rad: Some(bound.rad),
        open_to_m: TaskGeometry::for_cell(&cell).approach_opening_m,
        velocity_scale: None,
        // in the world a close on nothing fails its task, and the run goes on
        missed_grip: if world.is_some() {
            MissedGrip::CarryOn
        } else {
            MissedGrip::Fault
        },
        stop: None,
        live: None,
    };
    let mut executor = Executor::start(&exec_config).map_err(|e| CmdError::Link(e.to_string()))?;
    let executions: RefCell<Vec<TaskExecution>> = RefCell::new(Vec::new());
    // the execution of the task being observed (execute runs before observe)
    let just_executed: Cell<Option<usize>> = Cell::new(None);
    // the gripper events of the task whose execution failed, for its recording
    let failed_gripper: RefCell<Vec<GripperEvent>> = RefCell::new(Vec::new());
    let mut recorder = match &args.record {
        Some(_) => Some(Recorder::new("run", model, &cell).map_err(|e| InputError::new("--robot", e.to_string()))?),
        None => None,
    };
    let ik = planner.repairs_ik_path().then(|| planner.ik());
    let run_started = std::time::Instant::now();
    let mut progress = crate::progress::Progress::tasks(
        &format!("run {}", format!("{:?}", args.method).to_lowercase()),
        config.groups * u64::from(cell.cubes_per_group),
        u64::from(cell.cubes_per_group),
    );
    let mut fault: Option<RunError> = None;
    // the faulted task and the certified ones after it, which are planned (the
    // report covers every task) but not executed
    let mut stopped: Vec<NotExecuted> = Vec::new();
    let mut executed_tasks: Vec<(u64, u8)> = Vec::new();
    let mut certified = 0;
    let mut arm = HOME;
    let mut moves = 0;
    // every task's record as it is done: the report's tasks when the run ends in an internal error
    let mut observed: Vec<TaskRecord> = Vec::new();
    let outcome = experiment::run_executing(
        model,
        &cell,
        &config,
        planner.as_ref(),
        None,
        |done, _| progress.set(done),
        &mut |group, scene, planned| {
            certified += 1;
            if fault.is_some() {
                stopped.push(NotExecuted {
                    group,
                    cube: planned.plan.cube_id,
                    reason: "after the fault",
                    detail: None,
                });
                return ControlFlow::Continue(());
            }
            if let Some(w) = world.as_mut()
                && let Err(e) = w.before(group, scene)
            {
                stopped.push(NotExecuted {
                    group,
                    cube: planned.plan.cube_id,
                    reason: "faulted",
                    detail: Some(e.clone()),
                });
                fault = Some(RunError::NotExecutable {
                    cube: planned.plan.cube_id,
                    problem: e,
                });
                return ControlFlow::Continue(());
            }
            let start = planned.plan.start;
            let away = arm.rad.iter().zip(start.rad.iter()).any(|(a, b)| (a - b).abs() > 1e-4);
            // a new group starts at home: first a certified move there from where the arm stands
            let moved = if away {
                moves += 1;
                Twin::new(model, &cell, scene, TwinConfig::default())
                    .map_err(|e| RunError::NotExecutable {
                        cube: planned.plan.cube_id,
                        problem: format!("twin: {e}"),
                    })
                    .and_then(|twin| {
                        let snapshot = crate::run::task_input::snapshot(&cell, scene, planned.plan.cube_id)?;
                        return_move(model, &cell, &twin, snapshot, planned.plan.cube_id, arm, start)
                    })
                    .and_then(|t| executor.execute(t))
                    .map(drop)
            } else {
                Ok(())
            };
            let r = moved
                .and_then(|()| TaskInput::new(&cell, scene, planned))
                .and_then(|t| executor.execute(t));
            match r {
                Ok(mut done) => {
                    match world.as_mut().map(|w| w.after(group, planned.plan.cube_id)) {
                        Some(Ok(w)) => done.world = Some(w),
                        Some(Err(e)) => {
                            fault = Some(RunError::NotExecutable {
                                cube: planned.plan.cube_id,
                                problem: e,
                            });
                        }
                        None => {}
                    }
                    executed_tasks.push((group, planned.plan.cube_id));
                    let mut e = executions.borrow_mut();
                    e.push(done);
                    just_executed.set(Some(e.len() - 1));
                    if let Some(last) = planned.trajectory.last() {
                        arm = last.joints;
                    }
                    ControlFlow::Continue(())
                }
                Err(e) => {
                    failed_gripper.replace(executor.take_failed_gripper_events());
                    stopped.push(NotExecuted {
                        group,
                        cube: planned.plan.cube_id,
                        reason: "faulted",
                        detail: Some(e.to_string()),
                    });
                    fault = Some(e);
                    // the rest is planned for the report, not executed
                    ControlFlow::Continue(())
                }
            }
        },
        |obs| {
            observed.push(obs.record.clone());
            let Some(r) = recorder.as_mut() else { return };
            let task = r.add_observed(args.method, &obs, ik);
            if obs.planned.is_some() {
                for event in failed_gripper.take() {
                    r.gripper(task, event);
                }
            }
            if obs.planned.is_some()
                && let Some(i) = just_executed.take()
                && let Some(done) = executions.borrow().get(i)
            {
                for event in &done.gripper_events {
                    r.gripper(task, event.clone());
                }
                for (t_s, setpoint, measured) in &done.samples {
                    r.executed(
                        task,
                        ExecutedSample {
                            t_s: *t_s,
                            setpoint: setpoint.rad,
                            measured: measured.rad,
                        },
                    );
                }
            }
        },
    );
    progress.finish();
    let (mut records, internal) = ended(outcome, observed);
    let executions = executions.into_inner();
    let stats = if fault.is_none() {
        match executor.finish() {
            Ok(s) => Some(s),
            Err(e) => {
                fault = Some(e);
                None
            }
        }
    } else {
        // the figures measured up to the fault
        Some(executor.finish_after_fault())
    };
    if let Some(w) = &world {
        w.apply(&mut records);
    }
    let summary = Summary::of(args.method, &records);
    if let (Some(path), Some(r)) = (&args.record, recorder.as_mut()) {
        let failures = fault.iter().map(ToString::to_string).chain(internal.clone());
        for failure in failures {
            r.fault(
                None,
                RecordedFault {
                    t_s: run_started.elapsed().as_secs_f64(),
                    fault: failure,
                },
            );
        }
        r.set_summary(&summary);
        r.save(path).map_err(|e| CmdError::Output(e.to_string()))?;
    }
    let figures = figures(
        &records,
        &executions,
        certified,
        stats.as_ref(),
        fault.as_ref(),
        tracking_bound_rad(model, args.period_ms),
        &bound,
        moves,
        args.period_ms,
        robot_name,
        gripper_name,
        not_executed(&records, &executed_tasks, &stopped),
        world.as_ref().map(WorldTasks::missed_grasps),
    );
    if let Some(path) = &args.json {
        let report = Report {
            config: &config,
            summary: &summary,
            figures: &figures,
            tasks: &records,
            executions: &executions,
        };
        let mut text = serde_json::to_string_pretty(&report).map_err(|e| CmdError::Output(e.to_string()))?;
        text.push('\n');
        write_atomic(path, text.as_bytes()).map_err(|e| CmdError::Output(format!("{}: {e}", path.display())))?;
    }
    let placing = if world.is_some() {
        Placing::RearCamera
    } else {
        Placing::Planned
    };
    let mut out = experiment::table_with(core::slice::from_ref(&summary), placing);
    out.push_str(&describe(&figures));
    if let Some(e) = &fault {
        eprintln!("twinarm: error: {e}");
    }
    if let Some(e) = &internal {
        eprintln!("twinarm: internal error: {e}");
    }
    Ok(Output {
        json: out.trim_end().to_string(),
        exit_code: exit_code(fault.is_some(), internal.is_some()),
    })
}

/// The records of a run that ended: all of them, or (the experiment loop
/// failed inside, not on its input) those observed before the failure and
/// the failure, told as the run's internal error.
fn ended(
    outcome: Result<Vec<TaskRecord>, experiment::ExperimentError>,
    observed: Vec<TaskRecord>,
) -> (Vec<TaskRecord>, Option<String>) {
    match outcome {
        Ok(records) => (records, None),
        Err(e) => {
            let why = format!("the run stopped after {} tasks: {e}", observed.len());
            (observed, Some(why))
        }
    }
}

/// The exit code of a run: 5 when it failed inside (its report is still
/// printed), else 4 on a fault of the robot or gripper link, else 0.
fn exit_code(fault: bool, internal: bool) -> u8 {
    if internal {
        crate::cli::EXIT_INTERNAL
    } else if fault {
        crate::cli::EXIT_LINK
    } else {
        0
    }
}

#[allow(clippy::too_many_arguments)]
fn figures(
    records: &[TaskRecord],
    executions: &[TaskExecution],
    certified: usize,
    stats: Option<&RunStats>,
    fault: Option<&RunError>,
    tracking_bound_rad: f32,
    bound: &FollowingErrorBound,
    moves_between_groups: usize,
    period_ms: u32,
    robot: String,
    gripper: String,
    not_executed_tasks: Vec<NotExecuted>,
    missed_grasps: Option<usize>,
) -> Figures {
    let core = stats.and_then(|s| s.core);
    let ticks = sorted(stats.map(|s| s.relay.tick_to_step_us.clone()).unwrap_or_default());
    let answers = sorted(stats.map(|s| s.relay.answer_us.clone()).unwrap_or_default());
    let timing = stats.and_then(|s| s.relay.servo_timing);
    Figures {
        tasks: records.len(),
        certified,
        executed: executions.len(),
        not_executed: records.len() - executions.len(),
        faults: usize::from(fault.is_some()),
        fault: fault.map(ToString::to_string),
        max_deviation_rad: executions.iter().map(|e| e.max_deviation_rad).fold(0.0, f32::max),
        max_setpoint_deviation_rad: executions
            .iter()
            .map(|e| e.max_setpoint_deviation_rad)
            .fold(0.0, f32::max),
        tracking_bound_rad,
        moves_between_groups,
        digests_equal: executions.iter().all(|e| e.digest == e.certified_digest)
            && fault.is_none_or(|f| !matches!(f, RunError::DigestMismatch { .. })),
        jitter_p50_us: core.map(|c| c.jitter_p50_us),
        jitter_p99_us: core.map(|c| c.jitter_p99_us),
        jitter_max_us: core.map(|c| c.jitter_max_us),
        overruns: core.map(|c| c.overruns),
        step_work_p50_us: core.map(|c| c.step_work_p50_us),
        step_work_p99_us: core.map(|c| c.step_work_p99_us),
        core_steps: core.map(|c| c.steps),
        tick_to_step_p50_us: quantile(&ticks, 0.5),
        tick_to_step_p99_us: quantile(&ticks, 0.99),
        answer_p50_us: quantile(&answers, 0.5),
        answer_p99_us: quantile(&answers, 0.99),
        servo_late_cycles: timing.map(|t| t.late_cycles),
        servo_max_consecutive_late: timing.map(|t| t.max_consecutive_late),
        servo_late_limit: timing.map(|t| t.late_limit),
        stale_measurements: core.map(|c| c.stale_measurements),
        max_consecutive_stale: core.map(|c| c.max_consecutive_stale),
        left_servo: stats.and_then(|s| s.relay.left_servo),
        following_error_rad: bound.rad,
        following_error_source: bound.source.clone(),
        period_ms,
        robot,
        gripper,
        not_executed_tasks,
        missed_grasps,
    }
}

/// `g1/c3, g1/c5` for the tasks of `reason`.
fn task_list(f: &Figures, reason: &str) -> (usize, String) {
    let tasks: Vec<String> = f
        .not_executed_tasks
        .iter()
        .filter(|t| t.reason == reason)
        .map(|t| format!("group {} cube {}", t.group, t.cube))
        .collect();
    (tasks.len(), tasks.join(", "))
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.0}"))
}

fn describe(f: &Figures) -> String {
    let mut s = format!(
        "\nexecution through twinarm-rt at {} ms (robot {}, gripper {}):\n",
        f.period_ms, f.robot, f.gripper
    );
    s.push_str(&format!(
        "  tasks done: {} of {} certified ({} tasks planned; {} not executed)\n",
        f.executed, f.certified, f.tasks, f.not_executed
    ));
    if f.not_executed > 0 {
        let (uncertified, _) = task_list(f, "not certified");
        let (faulted, which) = task_list(f, "faulted");
        let (after, later) = task_list(f, "after the fault");
        s.push_str(&format!(
            "  not executed: {uncertified} not certified (the table's failures; --json lists each with its reason)"
        ));
        if faulted > 0 {
            s.push_str(&format!("; {faulted} faulted ({which})"));
        }
        if after > 0 {
            s.push_str(&format!("; {after} certified but not run after the fault ({later})"));
        }
        s.push('\n');
    }
    s.push_str(&match f.missed_grasps {
        Some(n) => format!(
            "  placement: measured by the rear camera in the emulated cell's world; grasps that closed on nothing: {n}\n"
        ),
        None => "  placement: as planned (no emulated cell's world to measure it in)\n".to_string(),
    });
    s.push_str(&format!(
        "  faults: {}{}\n",
        f.faults,
        f.fault.as_deref().map(|e| format!(" ({e})")).unwrap_or_default()
    ));
    s.push_str(&format!(
        "  executed vs certified joint deviation, max: {:.4} rad (setpoints {:.6} rad; emulator tracking bound {:.4} rad)\n",
        f.max_deviation_rad, f.max_setpoint_deviation_rad, f.tracking_bound_rad
    ));
    s.push_str(&format!(
        "  core trajectory digests equal to the certified ones: {}; certified moves home between groups: {}\n",
        if f.digests_equal { "all" } else { "no" },
        f.moves_between_groups
    ));
    s.push_str(&format!(
        "  loop jitter p50 / p99 / max: {} / {} / {} us, overruns {}; step work p50 / p99: {} / {} us ({} steps)\n",
        opt(f.jitter_p50_us),
        opt(f.jitter_p99_us),
        opt(f.jitter_max_us),
        f.overruns.map_or_else(|| "-".into(), |o| o.to_string()),
        opt(f.step_work_p50_us),
        opt(f.step_work_p99_us),
        f.core_steps.map_or_else(|| "-".into(), |o| o.to_string()),
    ));
    s.push_str(&format!(
        "  tick -> core step p50 / p99: {} / {} us (includes the wait for the core's next servo step; \
         `twinarm bench ipc` gives the IPC round trip); host answer per step p50 / p99: {} / {} us\n",
        opt(f.tick_to_step_p50_us),
        opt(f.tick_to_step_p99_us),
        opt(f.answer_p50_us),
        opt(f.answer_p99_us)
    ));
    let count = |v: Option<u64>| v.map_or_else(|| "-".into(), |n| n.to_string());
    let run = |v: Option<u32>| v.map_or_else(|| "-".into(), |n| n.to_string());
    s.push_str(&format!(
        "  servo stream: controller late cycles {} (longest run {}, stream fault beyond {}); core steps without a fresh measurement {} (longest run {}); following-error bound {:.4} rad ({})\n",
        count(f.servo_late_cycles),
        run(f.servo_max_consecutive_late),
        run(f.servo_late_limit),
        count(f.stale_measurements),
        run(f.max_consecutive_stale),
        f.following_error_rad,
        f.following_error_source
    ));
    if let Some(l) = f.left_servo {
        s.push_str(&format!(
            "  servo mode left {:.2} s into the shutdown, the arm measured {:.5} rad from the last setpoint ({})\n",
            l.after_s,
            l.error_rad,
            if l.settled {
                format!("settled within {} rad", crate::run::SETTLE_RAD)
            } else {
                format!(
                    "not settled within {} rad in {} s: left anyway, held where it stood",
                    crate::run::SETTLE_RAD,
                    crate::run::SETTLE_WITHIN.as_secs_f64()
                )
            }
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use clap::{Parser, ValueEnum};
    use twinarm_shared::JAKA_ZU3;

    use super::*;
    use crate::cli::EXIT_BAD_INPUT;

    #[derive(Debug, Parser)]
    struct Cmd {
        #[command(flatten)]
        run: RunArgs,
    }

    #[test]
    fn every_method_of_the_methods_list_gets_its_planner_for_run() {
        for method in MethodName::value_variants() {
            let value = method.to_possible_value().unwrap();
            let args = Cmd::try_parse_from(["run", "--method", value.get_name(), "--tries", "2"])
                .unwrap()
                .run;
            let built = planner(&args, &JAKA_ZU3, &PAPER_CELL);
            assert!(built.is_ok(), "{}: {}", value.get_name(), built.err().unwrap());
            assert_eq!(built.unwrap().name(), *method);
        }
    }

    fn record(group: u64, cube: u8) -> TaskRecord {
        TaskRecord {
            group,
            cube,
            collided: false,
            truth_collided: None,
            pair: None,
            collision_phase: None,
            first_attempt_success: true,
            placing_error_mm: Some(1.0),
            plan_time_us: 10.0,
            failure: None,
            failure_kind: None,
            tilted: false,
            path_length_rad: 1.0,
            min_clearance_m: Some(0.01),
            repair: None,
        }
    }

    #[test]
    fn an_internal_error_keeps_the_tasks_done_before_it_and_exits_with_its_own_code() {
        let observed = vec![record(1, 1), record(1, 2)];
        let failed = Err(experiment::ExperimentError::MethodNotAvailable(MethodName::Ik));
        let (records, internal) = ended(failed, observed.clone());
        assert_eq!(records, observed);
        let why = internal.unwrap();
        assert!(why.starts_with("the run stopped after 2 tasks: "), "{why}");
        assert_eq!(exit_code(false, true), crate::cli::EXIT_INTERNAL);
        assert_eq!(exit_code(true, true), crate::cli::EXIT_INTERNAL);
        assert_ne!(crate::cli::EXIT_INTERNAL, EXIT_BAD_INPUT);
        assert_eq!(exit_code(true, false), crate::cli::EXIT_LINK);
        assert_eq!(exit_code(false, false), 0);
        // a run that ends well keeps the loop's own records
        let (records, internal) = ended(Ok(vec![record(2, 5)]), observed);
        assert_eq!((records, internal), (vec![record(2, 5)], None));
    }

    #[test]
    fn the_robot_target_is_sim_emulated_or_a_tcp_address() {
        assert_eq!(robot_target(None).unwrap(), RobotTarget::Sim);
        assert_eq!(robot_target(Some(Path::new("sim"))).unwrap(), RobotTarget::Sim);
        assert_eq!(
            robot_target(Some(Path::new("emulated"))).unwrap(),
            RobotTarget::Emulated
        );
        assert_eq!(
            robot_target(Some(Path::new("tcp://127.0.0.1:10001"))).unwrap(),
            RobotTarget::Tcp("127.0.0.1:10001".parse().unwrap())
        );
        let e = robot_target(Some(Path::new("assets/robot/jaka_zu3.toml"))).unwrap_err();
        assert!(e.to_string().contains("--robot"), "{e}");
    }
}
