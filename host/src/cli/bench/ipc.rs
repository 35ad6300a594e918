//! `twinarm bench ipc`: the IPC round trip host -> core -> host through a
//! `twinarm-rt` child process (started with `--step-on-message`: each host
//! message starts one controller step, whose output comes straight back),
//! the controller's step time in-process on the same certified plan, and
//! `twinarm-rt`'s loop jitter at a 1 ms period with that plan running. The
//! robot is ideal here (the measured joints are the last setpoint, every
//! gripper command is done at once): this times the software, not a link.

use core::time::Duration;
use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;
use twinarm_rt_core::{Command, Controller, ControllerConfig, State, StepInput};
use twinarm_shared::ipc::{CoreState, CoreToHost, CoreToHostKind, HostCommand, RobotState};
use twinarm_shared::{JointVector, PAPER_CELL, Plan, RobotModel, SceneSnapshot};

use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::planner::{HOME, IkMethod};
use crate::run::core_link::CoreLink;
use crate::run::{CoreProcess, CoreReport, RunError, TaskInput, locate};
use crate::scene_gen::{self, SceneMode};
use crate::stats::quantile;

/// Arguments of `twinarm bench ipc`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchIpcArgs {
    /// Timed round trips
    #[arg(long, value_name = "N", default_value_t = 10_000,
          value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    round_trips: u64,
    /// Steps of the 1 kHz jitter run (0: skip it)
    #[arg(long, value_name = "N", default_value_t = 10_000,
          value_parser = clap::value_parser!(u64).range(0..=10_000_000))]
    jitter_steps: u64,
    /// The twinarm-rt binary (default: TWINARM_RT_BIN, else beside this executable)
    #[arg(long, value_name = "PATH")]
    rt_bin: Option<PathBuf>,
}

#[derive(Debug, Serialize)]
struct Jitter1kHz {
    steps: u64,
    jitter_p50_us: f64,
    jitter_p99_us: f64,
    jitter_max_us: f64,
    overruns: u64,
    step_work_p50_us: f64,
    step_work_p99_us: f64,
}

#[derive(Debug, Serialize)]
struct BenchIpcJson {
    round_trips: u64,
    rtt_p50_us: f64,
    rtt_p99_us: f64,
    rtt_max_us: f64,
    /// The core's work per step in the round-trip run (receive, step, publish; 1 us bins).
    core_step_work_p50_us: f64,
    core_step_work_p99_us: f64,
    /// `Controller::step` alone, in-process, over the plan run to its end.
    controller_step_p50_us: f64,
    controller_step_p99_us: f64,
    controller_step_max_us: f64,
    controller_steps: usize,
    plan_points: usize,
    jitter_1khz: Option<Jitter1kHz>,
}

/// Group 1's first task the IK method plans from home, with its input.
pub(crate) fn bench_task(model: &RobotModel) -> Result<TaskInput, CmdError> {
    let cell = PAPER_CELL;
    let scene = scene_gen::generate(&cell, 1, SceneMode::Paper).map_err(|e| InputError::new("scene", e.to_string()))?;
    let ik = IkMethod::new(model, &cell).map_err(|e| InputError::new("--robot", e.to_string()))?;
    for c in &scene.cubes {
        if let Ok(p) = ik.plan(&scene, c.id, &HOME)
            && let Ok(t) = TaskInput::new(&cell, &scene, &p)
        {
            return Ok(t);
        }
    }
    Err(InputError::new("scene", "group 1 has no task the IK method can plan").into())
}

fn us(v: &[f64], p: f64) -> f64 {
    quantile(v, p).unwrap_or(f64::NAN)
}

fn link_error(e: RunError) -> CmdError {
    CmdError::Link(e.to_string())
}

/// The ideal robot: where the last step put it.
fn follow(robot: &mut RobotState, m: &CoreToHost) {
    if m.kind == CoreToHostKind::Step as u16 && !(m.state == CoreState::Idle as u8 && m.message[0] != 0) {
        robot.joints_rad = m.setpoint_rad;
        robot.gripper_done_seq = m.gripper_seq;
        robot.valid = 1;
    }
}

/// Waits (bounded) for the core's first step, answering its waiting steps with the robot at home.
fn handshake(link: &mut CoreLink, robot: &mut RobotState) -> Result<(), CmdError> {
    let t0 = Instant::now();
    loop {
        while let Some(m) = link.receive().map_err(link_error)? {
            if m.kind == CoreToHostKind::Step as u16 && m.message[0] == 0 {
                return Ok(());
            }
        }
        link.tick(*robot, HostCommand::None).map_err(link_error)?;
        std::thread::sleep(Duration::from_millis(1));
        if t0.elapsed() > Duration::from_secs(10) {
            return Err(CmdError::Link("twinarm-rt did not answer within 10 s".into()));
        }
    }
}

fn shutdown(link: &mut CoreLink, robot: &mut RobotState, core: CoreProcess) -> Result<CoreReport, CmdError> {
    let t0 = Instant::now();
    let mut said = false;
    loop {
        let mut goodbye = false;
        while let Some(m) = link.receive().map_err(link_error)? {
            follow(robot, &m);
            goodbye |= m.kind == CoreToHostKind::Goodbye as u16;
        }
        if goodbye || t0.elapsed() > Duration::from_secs(5) {
            break;
        }
        link.tick(*robot, if said { HostCommand::None } else { HostCommand::Shutdown })
            .map_err(link_error)?;
        said = true;
        std::thread::sleep(Duration::from_micros(500));
    }
    core.finish(Duration::from_secs(5)).map_err(CmdError::Link)
}

fn home_state() -> RobotState {
    RobotState {
        joints_rad: HOME.rad,
        gripper_done_seq: 0,
        valid: 1,
        reserved: 0,
    }
}

fn round_trips(bin: &std::path::Path, task: &TaskInput, n: u64) -> Result<(Vec<f64>, CoreReport), CmdError> {
    let prefix = format!("twinarm_bench_ipc_{}", std::process::id());
    let core = CoreProcess::spawn(bin, &prefix, 8, &["--step-on-message"]).map_err(link_error)?;
    let mut link = CoreLink::open(&prefix).map_err(link_error)?;
    let mut robot = home_state();
    handshake(&mut link, &mut robot)?;
    link.send_plan(1, &task.plan, &task.snapshot, robot)
        .map_err(link_error)?;
    let mut rtt = Vec::with_capacity(n as usize);
    for _ in 0..n {
        // drain what the chunks (or a previous late reply) caused
        while let Some(m) = link.receive().map_err(link_error)? {
            follow(&mut robot, &m);
        }
        let t0 = Instant::now();
        let seq = link.tick(robot, HostCommand::None).map_err(link_error)?;
        loop {
            if let Some(m) = link.receive().map_err(link_error)? {
                if m.kind == CoreToHostKind::PlanRefused as u16 || m.state == CoreState::Faulted as u8 {
                    return Err(CmdError::Link(format!(
                        "twinarm-rt: {}",
                        twinarm_shared::ipc::message_text(&m.message)
                    )));
                }
                if m.kind == CoreToHostKind::Step as u16 && m.host_seq_echo == seq {
                    rtt.push(t0.elapsed().as_secs_f64() * 1e6);
                    follow(&mut robot, &m);
                    break;
                }
                follow(&mut robot, &m);
            } else if t0.elapsed() > Duration::from_secs(1) {
                return Err(CmdError::Link("twinarm-rt did not answer a tick within 1 s".into()));
            } else {
                core::hint::spin_loop();
            }
        }
    }
    let report = shutdown(&mut link, &mut robot, core)?;
    rtt.sort_by(f64::total_cmp);
    Ok((rtt, report))
}

pub(crate) fn jitter_run(bin: &std::path::Path, task: &TaskInput, steps: u64) -> Result<CoreReport, CmdError> {
    let prefix = format!("twinarm_bench_jitter_{}", std::process::id());
    let max = steps.to_string();
    let core = CoreProcess::spawn(bin, &prefix, 1, &["--max-steps", &max]).map_err(link_error)?;
    let mut link = CoreLink::open(&prefix).map_err(link_error)?;
    let mut robot = home_state();
    handshake(&mut link, &mut robot)?;
    link.send_plan(1, &task.plan, &task.snapshot, robot)
        .map_err(link_error)?;
    let t0 = Instant::now();
    // answer every step with the ideal robot until the core ends (--max-steps)
    loop {
        let mut stepped = false;
        let mut goodbye = false;
        while let Some(m) = link.receive().map_err(link_error)? {
            stepped |= m.kind == CoreToHostKind::Step as u16;
            goodbye |= m.kind == CoreToHostKind::Goodbye as u16;
            follow(&mut robot, &m);
        }
        if goodbye || t0.elapsed() > Duration::from_secs(steps / 1000 + 30) {
            break;
        }
        if stepped {
            link.tick(robot, HostCommand::None).map_err(link_error)?;
        } else {
            std::thread::sleep(Duration::from_micros(50));
        }
    }
    core.finish(Duration::from_secs(5)).map_err(CmdError::Link)
}

fn controller_steps(model: &RobotModel, plan: &Plan, snapshot: &SceneSnapshot) -> Result<Vec<f64>, CmdError> {
    let config = ControllerConfig::default();
    let mut c = Controller::new(model, config, [None; 3], plan.start).map_err(|e| CmdError::Link(e.to_string()))?;
    c.load(plan, snapshot).map_err(|e| CmdError::Link(e.to_string()))?;
    let mut times = Vec::new();
    let mut measured: JointVector = plan.start;
    let mut gripper_done = 0;
    for k in 0..2_000_000_u32 {
        let input = StepInput {
            measured: Some(measured),
            heartbeat: k,
            period_s: config.period_s,
            gripper_done_seq: gripper_done,
            command: Command::None,
        };
        let t0 = Instant::now();
        let out = c.step(&input);
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        measured = out.setpoint;
        gripper_done = out.gripper_seq;
        match out.status.state {
            State::Done => break,
            State::Faulted => return Err(CmdError::Link(format!("controller faulted: {:?}", out.status.fault))),
            _ => {}
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(times)
}

/// Runs `twinarm bench ipc`.
pub(crate) fn run(args: &BenchIpcArgs, model: &RobotModel) -> Result<Output, CmdError> {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let bin = locate(args.rt_bin.as_deref()).map_err(|e| InputError::new("--rt-bin", e.to_string()))?;
    let task = bench_task(model)?;
    // the host side as in a run: the relay's priority (where permitted)
    eprintln!(
        "twinarm: {}",
        crate::run::thread_priority::make_this_thread_realtime(
            "bench thread",
            crate::run::thread_priority::RELAY_PRIORITY
        )
    );
    let steps = controller_steps(model, &task.plan, &task.snapshot)?;
    let (rtt, report) = round_trips(&bin, &task, args.round_trips)?;
    let jitter = if args.jitter_steps > 0 {
        let r = jitter_run(&bin, &task, args.jitter_steps)?;
        Some(Jitter1kHz {
            steps: r.steps,
            jitter_p50_us: r.jitter_p50_us,
            jitter_p99_us: r.jitter_p99_us,
            jitter_max_us: r.jitter_max_us,
            overruns: r.overruns,
            step_work_p50_us: r.step_work_p50_us,
            step_work_p99_us: r.step_work_p99_us,
        })
    } else {
        None
    };
    let round = |x: f64| (x * 100.0).round() / 100.0;
    Output::json(
        &BenchIpcJson {
            round_trips: rtt.len() as u64,
            rtt_p50_us: round(us(&rtt, 0.5)),
            rtt_p99_us: round(us(&rtt, 0.99)),
            rtt_max_us: round(rtt.last().copied().unwrap_or(f64::NAN)),
            core_step_work_p50_us: report.step_work_p50_us,
            core_step_work_p99_us: report.step_work_p99_us,
            controller_step_p50_us: round(us(&steps, 0.5)),
            controller_step_p99_us: round(us(&steps, 0.99)),
            controller_step_max_us: round(steps.last().copied().unwrap_or(f64::NAN)),
            controller_steps: steps.len(),
            plan_points: task.certified.len(),
            jitter_1khz: jitter,
        },
        0,
    )
}
