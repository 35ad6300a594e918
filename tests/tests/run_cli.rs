//! `twinarm run` from another process: one standard group end to end through
//! `twinarm-rt` (a child of `twinarm run`) on the emulated controller and
//! gripper, and its bad input.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::Path;
use std::process::Command;

use twinarm_tests::{run_twinarm, twinarm_binary, twinarm_rt_binary};

#[test]
fn one_group_runs_end_to_end_with_every_certified_task_done_and_no_fault() {
    let dir = std::env::temp_dir().join(format!("twinarm_run_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rec = dir.join("run.recording.json");
    let rec_arg = rec.to_str().unwrap();
    let (stdout, report) = run_one_group(&dir, &["--record", rec_arg]);
    assert!(stdout.contains("| IK (CCD) | twinarm, emulated cell |"), "{stdout}");
    assert!(stdout.contains("placing accuracy (rear camera)"), "{stdout}");
    assert!(stdout.contains("faults: 0"), "{stdout}");
    let f = &report["figures"];
    let certified = every_certified_task_ran(f);
    assert_eq!(f["missed_grasps"].as_u64(), Some(0), "{f}");
    let dev = f["max_deviation_rad"].as_f64().unwrap();
    let bound = f["tracking_bound_rad"].as_f64().unwrap();
    assert!(dev > 0.0 && dev <= bound, "deviation {dev} rad, bound {bound} rad");
    assert!(f["max_setpoint_deviation_rad"].as_f64().unwrap() < 1e-4, "{f}");
    assert!(f["core_steps"].as_u64().unwrap() > 0);
    let tasks = report["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 7);
    // every executed task is a certified one, with the core's digest
    for e in report["executions"].as_array().unwrap() {
        let cube = e["cube"].as_u64().unwrap();
        let t = tasks.iter().find(|t| t["cube"].as_u64() == Some(cube)).unwrap();
        assert_eq!(t["collided"], serde_json::Value::Bool(false), "{t}");
        assert!(t["failure"].is_null(), "{t}");
        // gripped in the world, placed, and measured by the rear camera within a few mm
        let w = &e["world"];
        assert_eq!(w["gripped"], serde_json::Value::Bool(true), "{w}");
        let err_mm = w["placing_error_camera_mm"].as_f64().unwrap();
        assert!(err_mm < 3.0, "{w}");
        assert!(w["placed_xy_m"].is_array() && w["failure"].is_null(), "{w}");
        assert_eq!(t["placing_error_mm"].as_f64().unwrap() as f32, err_mm as f32, "{t}");
        assert_eq!(t["first_attempt_success"], serde_json::Value::Bool(true), "{t}");
    }
    // the recording holds every task, and the executed ones with their samples
    let replay = Command::new(twinarm_binary().unwrap())
        .arg("replay")
        .arg(&rec)
        .output()
        .unwrap();
    assert_eq!(
        replay.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&replay.stdout).unwrap();
    assert_eq!(r["source"], "run");
    assert_eq!(r["tasks"].as_u64(), Some(7));
    assert_eq!(r["executed_tasks"].as_u64(), Some(certified));
    assert!(r["executed_steps"].as_u64().unwrap() > 0, "{r}");
    // and every gripper command of the executed tasks with its outcome: a close on the cube, an open
    assert!(r["gripper_events"].as_u64().unwrap() >= 2 * certified, "{r}");
    let recording: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    for t in recording["tasks"].as_array().unwrap() {
        let events = t["gripper_events"].as_array().unwrap();
        if t["executed"].as_array().unwrap().is_empty() {
            assert!(events.is_empty(), "{events:?}");
            continue;
        }
        let close = events.iter().find(|e| e["command"] == "close").unwrap();
        assert_eq!(close["object_held"], serde_json::Value::Bool(true), "{close}");
        assert!(close["fault"].is_null(), "{close}");
        let (at, done) = (close["t_s"].as_f64().unwrap(), close["done_t_s"].as_f64().unwrap());
        assert!(done > at && at > 0.0, "{close}");
        let gap = close["opening_m"].as_f64().unwrap();
        assert!(gap > 0.0 && gap < 0.05, "{close}");
        assert!(
            events
                .iter()
                .any(|e| e["command"] == "open" && e["object_held"] == false),
            "{events:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_cube_displaced_by_2_cm_is_a_missed_grasp_not_a_placement() {
    let dir = std::env::temp_dir().join(format!("twinarm_run_cli_displaced_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // cube 0 of group 1 (certified by the IK method) stands 2 cm off the planner's scene
    let (stdout, report) = run_one_group(&dir, &["--displace-cube", "0:0.02,0"]);
    assert!(stdout.contains("grasps that closed on nothing: 1"), "{stdout}");
    let f = &report["figures"];
    every_certified_task_ran(f);
    assert_eq!(f["missed_grasps"].as_u64(), Some(1), "{f}");
    let executions = report["executions"].as_array().unwrap();
    let missed = executions.iter().find(|e| e["cube"].as_u64() == Some(0)).unwrap();
    let w = &missed["world"];
    assert_eq!(w["gripped"], serde_json::Value::Bool(false), "{w}");
    assert!(
        w["placed_xy_m"].is_null() && w["placing_error_camera_mm"].is_null(),
        "{w}"
    );
    assert!(w["failure"].as_str().unwrap().contains("closed on nothing"), "{w}");
    // the gripper reported no object: the close logged so, and the run went on
    let close = missed["gripper_events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["command"] == "close")
        .unwrap();
    assert_eq!(close["object_held"], serde_json::Value::Bool(false), "{close}");
    let tasks = report["tasks"].as_array().unwrap();
    let t = tasks.iter().find(|t| t["cube"].as_u64() == Some(0)).unwrap();
    assert_eq!(t["first_attempt_success"], serde_json::Value::Bool(false), "{t}");
    assert!(t["placing_error_mm"].is_null(), "{t}");
    // the other executed tasks placed their cubes
    assert!(executions.len() >= 2, "{executions:?}");
    for e in executions.iter().filter(|e| e["cube"].as_u64() != Some(0)) {
        assert_eq!(e["world"]["gripped"], serde_json::Value::Bool(true), "{e}");
        assert!(e["world"]["placing_error_camera_mm"].as_f64().unwrap() < 3.0, "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn one_group_runs_on_the_emulated_arm_and_gripper_in_process() {
    let dir = std::env::temp_dir().join(format!("twinarm_run_cli_emulated_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (stdout, report) = run_one_group(&dir, &["--robot", "emulated", "--gripper", "emulated"]);
    assert!(
        stdout.contains("robot the emulated arm (in process), gripper the emulated gripper (in process)"),
        "{stdout}"
    );
    // the same world as the controller emulator's: the rear camera measures each placement
    assert!(stdout.contains("| IK (CCD) | twinarm, emulated cell |"), "{stdout}");
    assert!(stdout.contains("placing accuracy (rear camera)"), "{stdout}");
    let f = &report["figures"];
    every_certified_task_ran(f);
    assert_eq!(f["missed_grasps"].as_u64(), Some(0), "{f}");
    for e in report["executions"].as_array().unwrap() {
        let events = e["gripper_events"].as_array().unwrap();
        let close = events.iter().find(|e| e["command"] == "close").unwrap();
        assert_eq!(close["object_held"], serde_json::Value::Bool(true), "{close}");
        assert_eq!(e["world"]["gripped"], serde_json::Value::Bool(true), "{e}");
        assert!(e["world"]["placing_error_camera_mm"].as_f64().is_some(), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_that_is_not_sim_or_tcp_and_a_missing_core_binary_are_bad_input() {
    let r = run_twinarm(&["run", "--robot", "assets/robot/jaka_zu3.toml"]).unwrap();
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(
        r.stderr.contains("--robot") && r.stderr.contains("tcp://HOST:PORT"),
        "{}",
        r.stderr
    );
    let r = run_twinarm(&["run", "--rt-bin", "/nonexistent/twinarm-rt"]).unwrap();
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("/nonexistent/twinarm-rt"), "{}", r.stderr);
    assert!(r.stderr.contains("cargo xtask run"), "{}", r.stderr);
    let r = run_twinarm(&["run", "--robot", "tcp://nowhere"]).unwrap();
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("not a HOST:PORT"), "{}", r.stderr);
    let r = run_twinarm(&["run", "--displace-cube", "0:0.02"]).unwrap();
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(
        r.stderr.contains("--displace-cube") && r.stderr.contains("ID:DX_M,DY_M"),
        "{}",
        r.stderr
    );
    let r = run_twinarm(&["run", "--robot", "tcp://127.0.0.1:1", "--displace-cube", "0:0.02,0"]).unwrap();
    assert_eq!(r.code, Some(2), "{r:?}");
    assert!(r.stderr.contains("--robot sim"), "{}", r.stderr);
}

/// `twinarm run ARGS --method ik --groups 1 --json DIR/run.json` in `dir`,
/// which must succeed: its standard output and the JSON report.
fn run_one_group(dir: &Path, args: &[&str]) -> (String, serde_json::Value) {
    let json = dir.join("run.json");
    let out = Command::new(twinarm_binary().unwrap())
        .arg("run")
        .args(args)
        .args(["--method", "ik", "--groups", "1", "--json"])
        .arg(&json)
        .env("TWINARM_RT_BIN", twinarm_rt_binary().unwrap())
        .current_dir(dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    let report = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (stdout, report)
}

/// The run's figures say every certified task (at least one) ran with no
/// fault and the core's digests equal to the certified ones; the certified count.
fn every_certified_task_ran(f: &serde_json::Value) -> u64 {
    let certified = f["certified"].as_u64().unwrap();
    assert!(certified >= 1, "{f}");
    assert_eq!(f["executed"].as_u64().unwrap(), certified, "every certified task ran");
    assert_eq!(f["faults"].as_u64().unwrap(), 0);
    assert_eq!(f["digests_equal"], serde_json::Value::Bool(true));
    certified
}
