//! `twinarm ui`: the twin on a web page. The host process serves the built
//! page (`ui/web/`, three.js, built with Vite) and a WebSocket JSON API
//! ([`api`]) on one address: get a scene (file, generated group, perception),
//! plan a cube with a method, execute the certified plan on the robot (the
//! JAKA emulator in-process by default) through the one executor,
//! [`crate::run::Executor`]: `twinarm-rt` at the servo period and the
//! gripper link (its emulator by default); replay recordings, run the
//! experiment, read the state. The page draws each link from its convex
//! hull ([`hulls`], `GET /api/robot/hulls`).

pub mod access;
pub mod api;
pub mod hulls;
pub mod page;
pub mod server;
pub mod session;

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use twinarm_shared::{CellSpec, RobotModel};

use crate::experiment::planners;
use crate::methods::{AdaptiveMethod, RlMethod};
use crate::perception::camera;

/// Stack of the server's threads (and the execution thread), bytes.
pub use crate::plan_stack::STACK_BYTES;

/// The page's build output in the source tree (what the binary embeds).
pub fn default_web_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../ui/web/dist")
}

/// The adaptive method with the policy at `path` (16 tries, seed 1, as `experiment`).
pub fn load_adaptive(model: &RobotModel, cell: &CellSpec, path: &Path) -> Result<AdaptiveMethod, String> {
    planners::adaptive(model, cell, path, 16, 1).map_err(|e| e.to_string())
}

/// The pure-RL method with the shipped approach, grab and place policies of
/// the rl start (16 tries, seed 1, as `experiment --method rl`).
pub fn load_rl(model: &RobotModel, cell: &CellSpec) -> Result<RlMethod, String> {
    planners::rl(model, cell, 16, 1).map_err(|e| e.to_string())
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
