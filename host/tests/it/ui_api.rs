//! The UI's request handling without a browser: a session on the in-process
//! JAKA emulator answers scene, plan, execute, state and replay requests;
//! bad requests are refused with the reason and change nothing; a plan is
//! executed through `twinarm-rt` and the gripper link, and the emulator ends
//! where the plan does.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::time::Duration;
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Value, json};
use twinarm_host::gripper::{CTEK_MAP, SimGripper};
use twinarm_host::run::GripperLink;
use twinarm_host::run::arm::{Arm, JAKA_STATUS_PORT, RobotArg};
use twinarm_host::scene_gen::{self, SceneMode};
use twinarm_host::ui::session::{App, ExecSettings, SessionConfig};
use twinarm_shared::{JAKA_ZU3, PAPER_CELL};

/// Executions through `twinarm-rt` (`TWINARM_RT_BIN`, else beside the test
/// binary) and the gripper emulator (it lives as long as the test process).
fn exec(velocity_scale: f32) -> ExecSettings {
    let gripper = SimGripper::spawn(CTEK_MAP, PAPER_CELL.gripper.max_opening_m).unwrap();
    gripper.set_cube_width_m(Some(PAPER_CELL.cube_size_m[0]));
    let gripper_link = GripperLink::Modbus(gripper.client_path().to_string());
    Box::leak(Box::new(gripper));
    let core_bin = twinarm_host::run::locate(None).map_err(|e| e.to_string());
    assert!(
        core_bin.is_ok(),
        "twinarm-rt: {core_bin:?} (build it: cargo build -p twinarm-rt-core --features runtime)"
    );
    ExecSettings {
        core_bin,
        gripper: gripper_link,
        period_ms: 8,
        velocity_scale,
    }
}

fn app() -> Arc<App> {
    recording_app(None)
}

/// A session that appends its recording to `record_path`, if given.
fn recording_app(record_path: Option<std::path::PathBuf>) -> Arc<App> {
    let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
    let link = Arm::connect(&RobotArg::Sim, &JAKA_ZU3, JAKA_STATUS_PORT).unwrap();
    App::new(
        SessionConfig {
            model: JAKA_ZU3,
            cell: PAPER_CELL,
            scene: (scene, "group 1".into()),
            adaptive: Err("not loaded in this test".into()),
            rl: Err("not loaded in this test".into()),
            record_path,
            policy_path: "none".into(),
            exec: exec(0.5),
            cameras: json!([]),
            data_dir: twinarm_host::ui::access::DataDir::new(std::path::Path::new("/")).unwrap(),
            sim_cell: None,
        },
        link,
    )
    .unwrap()
}

fn ask(app: &Arc<App>, v: Value) -> Value {
    app.handle(&v.to_string())
}

fn error_of(v: &Value) -> String {
    assert_eq!(v["type"], "error", "expected an error: {v}");
    v["error"].as_str().unwrap().to_string()
}

#[test]
fn bad_requests_are_refused_with_the_reason_and_change_nothing() {
    let app = app();
    let before = app.scene_message();
    assert!(error_of(&app.handle("{nope")).contains("malformed JSON"));
    assert!(error_of(&app.handle("{\"id\": 1}")).contains("needs a \"type\""));
    let e = error_of(&ask(&app, json!({"id": 2, "type": "plan", "cube": 9, "method": "ik"})));
    assert!(e.contains("unknown cube 9"), "{e}");
    let e = error_of(&ask(
        &app,
        json!({"id": 3, "type": "plan", "cube": 0, "method": "adaptive"}),
    ));
    assert!(e.contains("not available"), "{e}");
    let e = error_of(&ask(&app, json!({"id": 3, "type": "plan", "cube": 0, "method": "rl"})));
    assert!(e.contains("rl is not available: not loaded in this test"), "{e}");
    let e = error_of(&ask(&app, json!({"id": 4, "type": "execute"})));
    assert!(e.contains("nothing to execute"), "{e}");
    let e = error_of(&ask(
        &app,
        json!({"id": 5, "type": "get_scene", "source": "file", "path": "/no/such.json"}),
    ));
    assert!(e.contains("/no/such.json"), "{e}");
    let e = error_of(&ask(&app, json!({"id": 6, "type": "replay", "path": "/no/such.json"})));
    assert!(e.contains("cannot open"), "{e}");
    let e = error_of(&ask(
        &app,
        json!({"id": 7, "type": "experiment", "method": "ik", "groups": 0}),
    ));
    assert!(e.contains("groups must be 1 to 10"), "{e}");
    assert_eq!(app.scene_message(), before);
    // scenes from a generated group and from the front and rear cameras' rendered images
    let r = ask(
        &app,
        json!({"id": 10, "type": "get_scene", "source": "group", "group": 2}),
    );
    assert_eq!(r["scene"]["cubes"].as_array().unwrap().len(), 7, "{r}");
    let r = ask(
        &app,
        json!({"id": 11, "type": "get_scene", "source": "perception", "group": 2}),
    );
    assert_eq!(r["type"], "reply", "{r}");
    assert!(r["label"].as_str().unwrap().starts_with("perception"), "{r}");
    assert!(!r["scene"]["cubes"].as_array().unwrap().is_empty(), "{r}");
    let r = ask(
        &app,
        json!({"id": 12, "type": "get_scene", "source": "group", "group": 1}),
    );
    assert_eq!(r["type"], "reply", "{r}");
    // a colliding plan is answered, drawn, and never executed
    let r = ask(&app, json!({"id": 8, "type": "plan", "cube": 1, "method": "ik"}));
    assert_eq!(r["type"], "reply", "{r}");
    assert_eq!(r["certified"], false);
    assert_eq!(r["task"]["screening"]["result"], "collision");
    let e = error_of(&ask(&app, json!({"id": 9, "type": "execute"})));
    assert!(e.contains("not certified"), "{e}");
}

#[test]
fn a_certified_plan_executes_on_the_emulator_and_is_recorded() {
    let dir = std::env::temp_dir().join(format!("twinarm_ui_api_record_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ui.recording.json");
    let app = recording_app(Some(file.clone()));
    let r = ask(&app, json!({"id": 1, "type": "plan", "cube": 0, "method": "ik"}));
    assert_eq!(r["type"], "reply", "{r}");
    assert_eq!(r["certified"], true, "{r}");
    let last: Vec<f64> = r["task"]["trajectory"].as_array().unwrap().last().unwrap()["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let r = ask(&app, json!({"id": 2, "type": "execute"}));
    assert_eq!(r["started"], true, "{r}");
    // while it moves: a second execute, a new plan or a new scene are refused
    let e = error_of(&ask(&app, json!({"id": 3, "type": "execute"})));
    assert!(e.contains("a motion is running"), "{e}");
    let e = error_of(&ask(&app, json!({"id": 4, "type": "plan", "cube": 2, "method": "ik"})));
    assert!(e.contains("a motion is running"), "{e}");
    let e = error_of(&ask(
        &app,
        json!({"id": 5, "type": "get_scene", "source": "group", "group": 3}),
    ));
    assert!(e.contains("a motion is running"), "{e}");
    let t0 = Instant::now();
    while app.executing() {
        assert!(t0.elapsed() < Duration::from_secs(300), "the motion did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
    let s = ask(&app, json!({"id": 6, "type": "state"}));
    let emu: Vec<f64> = s["emulator_joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let d = emu.iter().zip(&last).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d < 1e-3, "the emulator ends {d} rad from the plan's last point");
    // the placed cube left the table
    let scene = app.scene_message();
    assert!(scene["scene"]["cubes"].as_array().unwrap().iter().all(|c| c["id"] != 0));
    // the session's recording has the execution
    let r = ask(&app, json!({"id": 7, "type": "replay"}));
    let task = &r["recording"]["tasks"][0];
    assert!(task["executed"].as_array().unwrap().len() > 100);
    assert_eq!(task["gripper_events"].as_array().unwrap().len(), 3, "open, close, open");
    assert!(task["faults"].as_array().unwrap().is_empty(), "{}", task["faults"]);
    // the core bounds the following error itself (a fault, above); the
    // recorded figure pairs the status stream's joints, read on its own clock,
    // with the setpoints, so under load it lags: a gross-error guard only
    let fe = task["metrics"]["max_following_error_rad"].as_f64().unwrap();
    assert!(fe.is_finite() && fe < 0.2, "following error {fe} rad");
    // --record's file, appended after the plan and after the execution, reads back as the session's recording
    // (plans are deep values: read on a thread with the page's stack; both
    // sides through JSON text, whose f64 parse may move the last digit)
    let (read, session) = (file.clone(), r["recording"].to_string());
    let same = std::thread::Builder::new()
        .stack_size(twinarm_host::ui::STACK_BYTES)
        .spawn(move || {
            let written = twinarm_host::record::Recording::load(&read).unwrap();
            let session: twinarm_host::record::Recording = serde_json::from_str(&session).unwrap();
            (written.tasks.len(), written == session)
        })
        .unwrap()
        .join()
        .unwrap();
    assert_eq!(same, (1, true));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_stop_request_ends_the_motion_with_a_recorded_fault_and_the_arm_standing() {
    let app = app();
    let r = ask(&app, json!({"id": 1, "type": "plan", "cube": 0, "method": "ik"}));
    assert_eq!(r["certified"], true, "{r}");
    let e = error_of(&ask(&app, json!({"id": 2, "type": "stop"})));
    assert!(e.contains("no motion or experiment is running"), "{e}");
    assert_eq!(ask(&app, json!({"id": 3, "type": "execute"}))["started"], true);
    std::thread::sleep(Duration::from_millis(600));
    assert_eq!(ask(&app, json!({"id": 4, "type": "stop"}))["stopping"], true);
    let t0 = Instant::now();
    while app.executing() {
        assert!(t0.elapsed() < Duration::from_secs(60), "the motion did not stop");
        std::thread::sleep(Duration::from_millis(20));
    }
    let r = ask(&app, json!({"id": 5, "type": "replay"}));
    let task = &r["recording"]["tasks"][0];
    let faults = task["faults"].to_string();
    assert!(faults.contains("stopped by the operator"), "{faults}");
    // not placed: the cube is still on the table, and the plan is gone
    assert!(
        app.scene_message()["scene"]["cubes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c["id"] == 0)
    );
    let e = error_of(&ask(&app, json!({"id": 6, "type": "execute"})));
    assert!(e.contains("nothing to execute"), "{e}");
    // the arm stands where the controller stopped it
    let a = ask(&app, json!({"id": 7, "type": "state"}))["emulator_joints"].clone();
    std::thread::sleep(Duration::from_millis(200));
    let b = ask(&app, json!({"id": 8, "type": "state"}))["emulator_joints"].clone();
    let moved = a
        .as_array()
        .unwrap()
        .iter()
        .zip(b.as_array().unwrap())
        .map(|(x, y)| (x.as_f64().unwrap() - y.as_f64().unwrap()).abs())
        .fold(0.0, f64::max);
    assert!(
        moved < 1e-4,
        "the arm still moves after the stop ({moved} rad in 200 ms)"
    );
}

#[test]
fn a_controller_at_a_tcp_address_is_driven_the_same_way() {
    use twinarm_host::jaka::{SimController, SimControllerConfig};
    let mut config = SimControllerConfig::loopback(0, 0);
    config.start = twinarm_host::planner::HOME;
    let sim = SimController::spawn(config).unwrap();
    let link = Arm::connect(&RobotArg::Tcp(sim.command_addr()), &JAKA_ZU3, sim.status_addr().port()).unwrap();
    assert!(!link.is_sim());
    let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
    let app = App::new(
        SessionConfig {
            model: JAKA_ZU3,
            cell: PAPER_CELL,
            scene: (scene, "group 1".into()),
            adaptive: Err("not loaded in this test".into()),
            rl: Err("not loaded in this test".into()),
            record_path: None,
            policy_path: "none".into(),
            exec: exec(0.5),
            cameras: json!([]),
            data_dir: twinarm_host::ui::access::DataDir::new(std::path::Path::new("/")).unwrap(),
            sim_cell: None,
        },
        link,
    )
    .unwrap();
    let r = ask(&app, json!({"id": 1, "type": "plan", "cube": 0, "method": "ik"}));
    assert_eq!(r["certified"], true, "{r}");
    let last = r["task"]["trajectory"].as_array().unwrap().last().unwrap()["joints"].clone();
    assert_eq!(ask(&app, json!({"id": 2, "type": "execute"}))["started"], true);
    let t0 = Instant::now();
    while app.executing() {
        assert!(t0.elapsed() < Duration::from_secs(300), "the motion did not end");
        std::thread::sleep(Duration::from_millis(50));
    }
    // no emulator of its own: the state says so, the controller's joints are where the plan ends
    assert!(ask(&app, json!({"id": 3, "type": "state"}))["emulator_joints"].is_null());
    // leaving servo mode, the controller holds the arm where it stands: its
    // first-order servo (20 ms) and its jitter buffer's cycle behind the last
    // setpoint, so within 2 mrad of the plan's end, not on it (the executor
    // does not wait for the arm to settle before it leaves servo mode)
    let q = sim.joints();
    for (j, v) in last.as_array().unwrap().iter().enumerate() {
        let d = (f64::from(q.rad[j]) - v.as_f64().unwrap()).abs();
        assert!(d < 2e-3, "joint {j} ends {d} rad from the plan");
    }
}

#[test]
fn an_rl_plan_is_answered_with_its_path_or_its_own_error_and_only_a_certified_one_executes() {
    // as the server's threads: an rl plan's values need a deep stack in a debug build
    twinarm_host::plan_stack::on_plan_stack(rl_plan_case).unwrap();
}

fn rl_plan_case() {
    let scene = scene_gen::generate(&PAPER_CELL, 1, SceneMode::Paper).unwrap();
    let link = Arm::connect(&RobotArg::Sim, &JAKA_ZU3, JAKA_STATUS_PORT).unwrap();
    let rl = twinarm_host::ui::load_rl(&JAKA_ZU3, &PAPER_CELL);
    assert!(rl.is_ok(), "the shipped rl policies load: {:?}", rl.as_ref().err());
    let app = App::new(
        SessionConfig {
            model: JAKA_ZU3,
            cell: PAPER_CELL,
            scene: (scene, "group 1".into()),
            adaptive: Err("not loaded in this test".into()),
            rl,
            record_path: None,
            policy_path: "none".into(),
            exec: exec(0.3),
            cameras: json!([]),
            data_dir: twinarm_host::ui::access::DataDir::new(std::path::Path::new("/")).unwrap(),
            sim_cell: None,
        },
        link,
    )
    .unwrap();
    assert!(app.info()["methods"]["rl"].is_null(), "{}", app.info());
    let r = ask(&app, json!({"id": 1, "type": "plan", "cube": 0, "method": "rl"}));
    assert_eq!(r["type"], "reply", "{r}");
    let task = &r["task"];
    assert_eq!(task["method"], "rl", "{task}");
    match task["screening"]["result"].as_str().unwrap() {
        "certified" => {
            assert_eq!(r["executable"], true, "{r}");
            assert!(!task["trajectory"].as_array().unwrap().is_empty(), "{task}");
        }
        "collision" => assert_eq!(r["executable"], false, "{r}"),
        "not_planned" => {
            assert_eq!(r["executable"], false, "{r}");
            let reason = task["screening"]["reason"].as_str().unwrap();
            assert!(reason.starts_with("rl: "), "the rl method's own error: {reason}");
            let e = error_of(&ask(&app, json!({"id": 2, "type": "execute"})));
            assert!(e.contains("nothing to execute"), "{e}");
        }
        other => panic!("unexpected screening {other}: {task}"),
    }
}
