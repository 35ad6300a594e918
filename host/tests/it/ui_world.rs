//! The page's executions in the emulated cell's world (as `twinarm ui
//! --robot sim` starts it): a grasp closes on what lies between the fingers
//! there, and the rear camera's image of the world measures the placement.
//! A cube that stands 2 cm off the planner's scene is missed and stays on
//! the table; a cube where the plan has it is placed, the camera's placing
//! error reported, and it stands in the world where it came to rest (the
//! next cube placed there on its top). A stop ends a motion in the cell as
//! it does on the plain emulator, motion after motion.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::time::Duration;
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};
use tokio::sync::broadcast;
use twinarm_host::cell_world::Displacement;
use twinarm_host::run::arm::{Arm, RobotArg};
use twinarm_host::run::{CellArm, CellGripper, SimCell, SimCellConfig};
use twinarm_host::scene_gen::{self, SceneMode};
use twinarm_host::ui::session::{App, ExecSettings, PageCell, SessionConfig};
use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

/// A session on a new emulated cell whose world displaces `displacements`.
fn world_app(gripper: CellGripper, displacements: Vec<Displacement>) -> Arc<App> {
    let sim = SimCell::spawn(&SimCellConfig {
        model: JAKA_ZU3,
        cell: PAPER_CELL,
        start: twinarm_host::planner::HOME,
        arm: CellArm::Controller,
        ports: [0, 0],
        gripper,
        displacements,
        noise: None,
    })
    .unwrap();
    let addrs = sim.robot_addrs().unwrap();
    let link = Arm::connect(&RobotArg::Tcp(addrs.command), &JAKA_ZU3, addrs.status.port()).unwrap();
    let gripper = sim.gripper_link();
    let core_bin = twinarm_host::run::locate(None).map_err(|e| e.to_string());
    assert!(
        core_bin.is_ok(),
        "twinarm-rt: {core_bin:?} (build it: cargo build -p twinarm-rt-core --features runtime)"
    );
    let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
    App::new(
        SessionConfig {
            model: JAKA_ZU3,
            cell: PAPER_CELL,
            scene: (scene, "group 1".into()),
            adaptive: Err("not loaded in this test".into()),
            rl: Err("not loaded in this test".into()),
            record_path: None,
            policy_path: "none".into(),
            exec: ExecSettings {
                core_bin,
                gripper,
                period_ms: 8,
                velocity_scale: 0.5,
            },
            cameras: json!([]),
            data_dir: twinarm_host::ui::access::DataDir::new(std::path::Path::new("/")).unwrap(),
            sim_cell: Some(PageCell::new(sim, true).unwrap()),
        },
        link,
    )
    .unwrap()
}

fn ask(app: &Arc<App>, v: Value) -> Value {
    app.handle(&v.to_string())
}

/// Plans the first of `cubes` the IK method certifies, executes it, and
/// returns the `execution_done` message pushed at its end.
fn plan_and_execute(app: &Arc<App>, cubes: &[u8]) -> Value {
    let mut pushed: broadcast::Receiver<String> = app.subscribe();
    let certified = cubes.iter().any(|cube| {
        let r = ask(app, json!({"id": 1, "type": "plan", "cube": cube, "method": "ik"}));
        assert_eq!(r["type"], "reply", "{r}");
        r["certified"] == true
    });
    assert!(certified, "none of cubes {cubes:?} has a certified IK plan");
    assert_eq!(ask(app, json!({"id": 2, "type": "execute"}))["started"], true);
    let t0 = Instant::now();
    loop {
        assert!(t0.elapsed() < Duration::from_secs(300), "the motion did not end");
        match pushed.try_recv() {
            Ok(text) => {
                let v: Value = serde_json::from_str(&text).unwrap();
                if v["type"] == "execution_done" {
                    return v;
                }
            }
            Err(broadcast::error::TryRecvError::Empty) => std::thread::sleep(Duration::from_millis(20)),
            // the live steps may outrun this reader: the end is still to come
            Err(broadcast::error::TryRecvError::Lagged(_)) => {}
            Err(e) => panic!("the session's pushes ended: {e}"),
        }
    }
}

fn world_cube(scene: &Value, id: u8) -> Option<Value> {
    scene["world_cubes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == id)
        .cloned()
}

#[test]
fn a_cube_displaced_2_cm_in_the_world_is_missed_and_stays_on_the_table() {
    let d = Displacement::parse("0:0.02,0").unwrap();
    let app = world_app(CellGripper::InProcess, vec![d]);
    assert!(app.has_world());
    let before = app.scene_message();
    let planned = before["scene"]["cubes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == 0)
        .unwrap()["xy_m"]
        .clone();
    let stands = world_cube(&before, 0).unwrap();
    let dx = stands["xy_m"][0].as_f64().unwrap() - planned[0].as_f64().unwrap();
    assert!(
        (dx - 0.02).abs() < 1e-6,
        "the world's cube stands {dx} m off the planner's"
    );
    let done = plan_and_execute(&app, &[0]);
    // the motion ran to its end (the plan goes on with empty fingers)
    assert_eq!(done["completed"], true, "{done}");
    assert!(done["faults"].as_array().unwrap().is_empty(), "{done}");
    assert_eq!(done["world"]["gripped"], false, "{done}");
    assert!(done["world"]["placing_error_camera_mm"].is_null(), "{done}");
    assert_eq!(done["placed"], false, "{done}");
    let result = done["result"].as_str().unwrap();
    assert!(result.contains("the grasp closed on nothing"), "{result}");
    // not placed: in the planner's scene still, and in the world where it stood
    let after = app.scene_message();
    assert!(
        after["scene"]["cubes"].as_array().unwrap().iter().any(|c| c["id"] == 0),
        "{after}"
    );
    assert!(after["placed"].as_array().unwrap().is_empty(), "{after}");
    assert_eq!(world_cube(&after, 0), Some(stands), "{after} {done}");
    // the recording's figures are the world's
    let task = &ask(&app, json!({"id": 3, "type": "replay"}))["recording"]["tasks"][0];
    assert_eq!(task["metrics"]["first_attempt_success"], false, "{}", task["metrics"]);
    assert!(task["metrics"]["placing_error_mm"].is_null(), "{}", task["metrics"]);
}

#[test]
fn a_placed_cube_is_measured_by_the_rear_camera_and_stands_where_it_came_to_rest() {
    let app = world_app(CellGripper::Pty, Vec::new());
    let done = plan_and_execute(&app, &[0]);
    assert_eq!(done["completed"], true, "{done}");
    let w = &done["world"];
    assert_eq!(w["gripped"], true, "{done}");
    assert!(w["failure"].is_null(), "{done}");
    let camera_mm = w["placing_error_camera_mm"].as_f64().unwrap();
    let true_mm = w["placing_error_true_mm"].as_f64().unwrap();
    // the camera's figure is a measurement of the world's placement, not the plan's
    assert!(camera_mm < PAPER_CELL.place_success_radius_m as f64 * 1e3, "{done}");
    assert!(
        (camera_mm - true_mm).abs() < 3.0,
        "camera {camera_mm} mm, truth {true_mm} mm"
    );
    let result = done["result"].as_str().unwrap();
    assert!(
        result.contains("rear camera measures") && result.contains(&format!("{camera_mm:.1} mm")),
        "{result}"
    );
    assert_eq!(done["placed"], true, "{done}");
    let after = app.scene_message();
    assert!(
        after["scene"]["cubes"].as_array().unwrap().iter().all(|c| c["id"] != 0),
        "{after}"
    );
    assert_eq!(after["placed"], json!([0]), "{after}");
    let rests = world_cube(&after, 0).unwrap();
    assert_eq!(rests["xy_m"], w["placed_xy_m"], "{after}");
    assert_eq!(rests["bottom_z_m"], 0.0, "{after}");
    let task = &ask(&app, json!({"id": 3, "type": "replay"}))["recording"]["tasks"][0];
    let recorded = task["metrics"]["placing_error_mm"].as_f64().unwrap();
    assert!((recorded - camera_mm).abs() < 1e-3, "{}", task["metrics"]);
    assert_eq!(task["metrics"]["first_attempt_success"], true, "{}", task["metrics"]);
    // the next cube placed where cube 0 stands is lowered onto it: it rests on its top
    let done = plan_and_execute(&app, &[1, 2, 3, 4, 5, 6]);
    let next = u8::try_from(done["cube"].as_u64().unwrap()).unwrap();
    assert_eq!(done["world"]["gripped"], true, "{done}");
    let top = f64::from(PAPER_CELL.cube_size_m[2]);
    let z = done["world"]["placed_bottom_z_m"].as_f64().unwrap();
    assert!(
        (z - top).abs() < 1e-4,
        "cube {next} rests at {z} m (cube 0's top: {top} m)"
    );
    assert!(done["world"]["placing_error_camera_mm"].is_number(), "{done}");
    let stacked = world_cube(&app.scene_message(), next).unwrap();
    assert!(
        (stacked["bottom_z_m"].as_f64().unwrap() - top).abs() < 1e-4,
        "{stacked}"
    );
}

#[test]
fn a_stop_in_the_emulated_cell_ends_the_motion_and_the_next_one_stops_too() {
    let app = world_app(CellGripper::Pty, Vec::new());
    // twice: a stop leaves the cell ready for the next motion and its stop
    for round in 0..2 {
        let r = ask(&app, json!({"id": 1, "type": "plan", "cube": 0, "method": "ik"}));
        assert_eq!(r["certified"], true, "round {round}: {r}");
        assert_eq!(ask(&app, json!({"id": 2, "type": "execute"}))["started"], true);
        std::thread::sleep(Duration::from_millis(400));
        assert_eq!(
            ask(&app, json!({"id": 3, "type": "stop"}))["stopping"],
            true,
            "round {round}"
        );
        let t0 = Instant::now();
        while app.executing() {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "round {round}: the motion did not stop"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let tasks = ask(&app, json!({"id": 4, "type": "replay"}))["recording"]["tasks"].clone();
        let faults = tasks.as_array().unwrap().last().unwrap()["faults"].to_string();
        assert!(faults.contains("stopped by the operator"), "round {round}: {faults}");
        // not placed: on the table in the planner's scene and in the world
        let scene = app.scene_message();
        assert!(
            scene["scene"]["cubes"].as_array().unwrap().iter().any(|c| c["id"] == 0),
            "{scene}"
        );
        assert!(world_cube(&scene, 0).is_some(), "{scene}");
    }
}
