//! `twinarm ui`: checks the arguments, loads the cell, the first scene and
//! the methods, connects the arm (for `sim`: the emulated cell, its
//! controller and gripper emulators sharing one world, as `twinarm run`
//! starts it) and serves the page ([`crate::ui`]).

use core::net::SocketAddr;
use std::io::Write;
use std::path::PathBuf;

use serde_json::json;
use twinarm_shared::RobotModel;

use crate::cli::cell_arg::{CellArg, SceneCmdError};
use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::run::arm::{Arm, JAKA_STATUS_PORT, RobotArg};
use crate::scene_gen::{self, SceneMode};
use crate::ui::session::{App, ExecSettings, PageCell, SessionConfig};
use crate::ui::{STACK_BYTES, access, camera_cones, load_adaptive, load_rl, page, server};

/// Arguments of `twinarm ui`.
#[derive(Debug, clap::Args)]
pub(crate) struct UiArgs {
    /// Address to serve the page and the WebSocket API on (port 0: any free one); loopback unless --allow-remote
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// Allow a non-loopback --addr: anyone who can reach it and has the page's token drives the arm
    #[arg(long)]
    allow_remote: bool,
    /// The only directory scene and recording files are read from (and experiment recordings written to)
    #[arg(long, value_name = "DIR", default_value = ".")]
    data_dir: PathBuf,
    /// The arm when `--robot` names a model file: `sim` (the emulated cell, started in this process) or
    /// `tcp://HOST:PORT` (`--robot sim|tcp://HOST:PORT` says the same with the built-in model)
    #[arg(long, value_name = "sim|tcp://HOST:PORT")]
    link: Option<String>,
    /// The first scene (a scene file; default: standard group 1)
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// Serve the built page from this directory (default: the page embedded in the binary)
    #[arg(long, value_name = "DIR")]
    web_dir: Option<PathBuf>,
    /// Write the session's recording (every plan and execution) to this file
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// The adaptive method's approach policy (default policies/adaptive_approach.int8.onnx)
    #[arg(long, value_name = "FILE")]
    policy: Option<PathBuf>,
    /// Fraction of the joint velocity limits executions move with, (0, 1]
    #[arg(long, default_value_t = 0.3)]
    velocity_scale: f32,
    /// The gripper: `sim` (its Modbus RTU emulator on a pseudo-terminal, started in this process), `emulated` (the emulated gripper in this process, no port) or a serial device
    #[arg(long, value_name = super::gripper_arg::GRIPPER_VALUES, default_value = "sim")]
    gripper: String,
    /// The `twinarm-rt` binary executions run through (default: TWINARM_RT_BIN, else beside this binary)
    #[arg(long, value_name = "FILE")]
    rt_bin: Option<PathBuf>,
    /// The controller's status port, for `tcp://` (the JAKA status stream)
    #[arg(long, value_name = "PORT", default_value_t = JAKA_STATUS_PORT)]
    status_port: u16,
    #[command(flatten)]
    world: super::world_arg::WorldArgs,
    #[command(flatten)]
    cell: CellArg,
}

/// Whether `text` names an arm to drive (`sim`, `tcp://...`) rather than a model file.
pub(crate) fn is_link(text: &str) -> bool {
    text == "sim" || text.starts_with("tcp://")
}

pub(crate) fn run(args: &UiArgs, robot_link: Option<&str>, model: &RobotModel) -> Result<Output, CmdError> {
    let (flag, text) = match (robot_link, &args.link) {
        (Some(_), Some(_)) => {
            return Err(InputError::new("--link", "give the arm once: `--robot sim|tcp://...` or `--link`").into());
        }
        (Some(t), None) => ("--robot", t.to_string()),
        (None, Some(t)) => ("--link", t.clone()),
        (None, None) => ("--robot", "sim".to_string()),
    };
    let arm = RobotArg::parse(&text).map_err(|e| InputError::new(flag, e))?;
    if !args.addr.ip().is_loopback() {
        if !args.allow_remote {
            return Err(InputError::new(
                "--addr",
                format!(
                    "{} is not a loopback address: pass --allow-remote to serve the arm to other hosts",
                    args.addr
                ),
            )
            .into());
        }
        eprintln!(
            "ui: WARNING: serving on {} (not loopback): anyone who can reach it and load the page can drive the arm",
            args.addr
        );
    }
    let data_dir = access::DataDir::new(&args.data_dir).map_err(|e| InputError::new("--data-dir", e))?;
    let token = access::new_token().map_err(CmdError::Output)?;
    if !(args.velocity_scale > 0.0 && args.velocity_scale <= 1.0) {
        return Err(InputError::new("--velocity-scale", "must be in (0, 1]").into());
    }
    let cell = args.cell.load().map_err(SceneCmdError::from)?;
    let scene = match &args.scene {
        Some(p) => (
            crate::scene_file::load(p, &cell).map_err(SceneCmdError::from)?,
            format!("file {}", p.display()),
        ),
        None => (
            scene_gen::generate(&cell, 1, SceneMode::Paper).map_err(|e| InputError::new("--scene", e.to_string()))?,
            "group 1 (Paper)".to_string(),
        ),
    };
    let web_dir = args.web_dir.clone();
    match &web_dir {
        Some(dir) if !dir.join("index.html").is_file() => eprintln!(
            "ui: --web-dir {} has no index.html: build the page with `npm ci && npm run build` in ui/web (the API still serves on /ws)",
            dir.display()
        ),
        None if !page::is_embedded() => eprintln!(
            "ui: this binary was built without the page (ui/web/dist was missing): build it with `npm ci && npm run build` in ui/web and rebuild twinarm (the API still serves on /ws)"
        ),
        _ => {}
    }
    let policy_path = args
        .policy
        .clone()
        .unwrap_or_else(crate::experiment::planners::shipped_adaptive_policy);
    let adaptive = load_adaptive(model, &cell, &policy_path);
    if let Err(e) = &adaptive {
        eprintln!("ui: the adaptive method is not available: {e}");
    }
    let rl = load_rl(model, &cell);
    if let Err(e) = &rl {
        eprintln!("ui: the rl method is not available: {e}");
    }
    // iceoryx2's own warnings (e.g. "no config file") only on request: IOX2_LOG_LEVEL=warn
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let core_bin = crate::run::locate(args.rt_bin.as_deref()).map_err(|e| e.to_string());
    match (&core_bin, &args.rt_bin) {
        (Err(e), Some(_)) => return Err(InputError::new("--rt-bin", e.clone()).into()),
        (Err(e), None) => eprintln!("ui: executions are not available: {e}"),
        _ => {}
    }
    // `sim`: the emulated cell, as `twinarm run --robot sim` starts it (one
    // world for the controller and the gripper emulators), as long as the command
    let cell_arm = (arm == RobotArg::Sim).then_some(crate::run::CellArm::Controller);
    let sim_cell = super::world_arg::sim_cell(&args.world, cell_arm, &args.gripper, model, &cell, 1)?;
    let link = match sim_cell.as_ref().and_then(|(c, _)| c.robot_addrs()) {
        Some(addrs) => Arm::connect(&RobotArg::Tcp(addrs.command), model, addrs.status.port()),
        None => Arm::connect(&arm, model, args.status_port),
    }
    .map_err(|e| CmdError::Link(format!("{flag} {text}: {e}")))?;
    // the gripper emulator (for `sim` without the cell) lives as long as the command
    let (gripper, _sim_gripper) = match &sim_cell {
        Some((c, true)) => (c.gripper_link(), None),
        _ => super::gripper_arg::gripper_link(&args.gripper, &cell)?,
    };
    let sim_cell = match sim_cell {
        Some((c, world_used)) => Some(PageCell::new(c, world_used).map_err(CmdError::Link)?),
        None => None,
    };
    let exec = ExecSettings {
        core_bin,
        gripper,
        period_ms: 8,
        velocity_scale: args.velocity_scale,
    };
    let app = App::new(
        SessionConfig {
            model: *model,
            cell,
            scene,
            adaptive,
            rl,
            record_path: args.record.clone(),
            policy_path,
            exec,
            cameras: camera_cones(),
            data_dir,
            sim_cell,
        },
        link,
    )
    .map_err(|e| InputError::new("--robot", e))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        // plans are large values: deserialising a recording's needs a deep stack
        .thread_stack_size(STACK_BYTES)
        .enable_all()
        .build()
        .map_err(|e| CmdError::Output(format!("cannot start the async runtime: {e}")))?;
    let link_name = text.clone();
    runtime
        .block_on(server::serve(app, args.addr, web_dir, token, |bound| {
            let line = json!({"url": format!("http://{bound}/"), "ws": format!("ws://{bound}/ws"), "robot": link_name});
            let mut out = std::io::stdout();
            let _ = writeln!(out, "{line}");
            let _ = out.flush();
        }))
        .map_err(|e| InputError::new("--addr", format!("cannot serve on {}: {e}", args.addr)))?;
    Ok(Output {
        json: String::new(),
        exit_code: 0,
    })
}
