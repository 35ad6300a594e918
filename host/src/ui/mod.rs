//! `twinarm ui`: the twin on a web page. The host process serves the built
//! page (`ui/web/`, three.js, built with Vite) and a WebSocket JSON API
//! ([`api`]) on one address: get a scene (file, generated group, perception),
//! plan a cube with a method, execute the certified plan on the robot (the
//! JAKA emulator in-process by default, through the real JAKA client, the
//! controller stepped at the servo period in a host thread, [`executor`]),
//! replay recordings, run the experiment, read the state.

pub mod access;
pub mod api;
pub mod executor;
pub mod page;
pub mod robot_link;
pub mod server;
pub mod session;
pub mod stop;

use core::net::SocketAddr;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use twinarm_shared::{CellSpec, RobotModel};

use crate::cli::{CmdError, Output};
use crate::input::InputError;
use crate::perception::camera;
use crate::planner::{AdaptiveMethod, RlMethod};
use crate::scene_cmd::CellArg;
use crate::scene_gen::{self, SceneMode};
use executor::ExecConfig;
use robot_link::{RobotArg, RobotLink};
use session::{App, SessionConfig};

/// Stack of the server's threads (and the execution thread), bytes.
pub const STACK_BYTES: usize = 64 << 20;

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
    /// The arm when `--robot` names a model file: `sim` (the JAKA emulator, started in this process) or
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
    #[command(flatten)]
    cell: CellArg,
}

/// The page's build output in the source tree (what the binary embeds).
pub fn default_web_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../ui/web/dist")
}

/// The shipped approach policy of the adaptive start.
pub fn shipped_policy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies/adaptive_approach.int8.onnx")
}

/// The adaptive method with the policy at `path` (16 tries, seed 1, as `experiment`).
pub fn load_adaptive(model: &RobotModel, cell: &CellSpec, path: &Path) -> Result<AdaptiveMethod, String> {
    let policy = crate::policy_cmd::load_int8(path).map_err(|e| format!("{}: {}", e.arg, e.message))?;
    let env = crate::env::EnvConfig::load(&crate::env::EnvConfig::shipped_path()).map_err(|e| e.to_string())?;
    AdaptiveMethod::new(model, cell, policy, env, 16, 1).map_err(|e| e.to_string())
}

/// A shipped policy of the rl start (`policies/rl_{curriculum}.int8.onnx`).
pub fn shipped_rl_policy(curriculum: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../policies/rl_{curriculum}.int8.onnx"))
}

/// The pure-RL method with the shipped approach, grab and place policies of
/// the rl start (16 tries, seed 1, as `experiment --method rl`).
pub fn load_rl(model: &RobotModel, cell: &CellSpec) -> Result<RlMethod, String> {
    let load =
        |c: &str| crate::policy_cmd::load_int8(&shipped_rl_policy(c)).map_err(|e| format!("{}: {}", e.arg, e.message));
    let policies = [load("approach")?, load("grab")?, load("place")?];
    let env = crate::env::EnvConfig::load(&crate::env::EnvConfig::shipped_path()).map_err(|e| e.to_string())?;
    RlMethod::new(model, cell, policies, env, 16, 1).map_err(|e| e.to_string())
}

/// The shipped cameras' view cones: apex and four far corners (1 m deep), metres.
pub fn camera_cones() -> Value {
    let mut out = Vec::new();
    for name in ["front", "rear"] {
        let Ok(c) = camera::named_or_file(name) else {
            continue;
        };
        let i = &c.intrinsics;
        let corners: Vec<[f64; 3]> = [
            (0.0, 0.0),
            (f64::from(i.width_px), 0.0),
            (f64::from(i.width_px), f64::from(i.height_px)),
            (0.0, f64::from(i.height_px)),
        ]
        .iter()
        .map(|(u, v)| {
            let d = nalgebra::Vector3::new((u - i.cx_px) / i.fx_px, (v - i.cy_px) / i.fy_px, 1.0);
            let w = c.world_from_camera * d + c.position_m;
            [w.x, w.y, w.z]
        })
        .collect();
        out.push(json!({
            "name": name,
            "apex_m": [c.position_m.x, c.position_m.y, c.position_m.z],
            "corners_m": corners,
        }));
    }
    Value::Array(out)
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
    let cell = args.cell.load().map_err(crate::scene_cmd::SceneCmdError::from)?;
    let scene = match &args.scene {
        Some(p) => (
            crate::scene_file::load(p, &cell).map_err(crate::scene_cmd::SceneCmdError::from)?,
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
    let policy_path = args.policy.clone().unwrap_or_else(shipped_policy);
    let adaptive = load_adaptive(model, &cell, &policy_path);
    if let Err(e) = &adaptive {
        eprintln!("ui: the adaptive method is not available: {e}");
    }
    let rl = load_rl(model, &cell);
    if let Err(e) = &rl {
        eprintln!("ui: the rl method is not available: {e}");
    }
    let link = RobotLink::connect(&arm, model).map_err(|e| CmdError::Link(format!("{flag} {text}: {e}")))?;
    let exec = ExecConfig {
        velocity_scale: args.velocity_scale,
        ..ExecConfig::default()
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
