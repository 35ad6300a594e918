//! `twinarm run` on a tcp:// robot, a separate `twinarm sim-controller`
//! process that runs the controller's own 8 ms cycle, while the host process
//! is stopped (SIGSTOP) mid-motion: the controller sees the servo stream's
//! late cycles. A 50 ms stop is a few late cycles, reported, and the run ends
//! OK; a 300 ms stop is beyond the controller's bound (12 cycles): its stream
//! fault, named with the late cycles, ends the run.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::time::Duration;
use std::process::Output;

mod sim_controller_process;
use sim_controller_process::{SimControllerProcess, signal};

/// A one-group run with the host stopped for `stop` once it is under way: its output and report.
fn run_with_the_host_stopped_for(stop: Duration, name: &str) -> (Output, serde_json::Value) {
    let ctrl = SimControllerProcess::spawn();
    assert_eq!(ctrl.ready["late_limit_cycles"].as_u64(), Some(12), "{}", ctrl.ready);
    let dir = std::env::temp_dir().join(format!("twinarm_run_stream_stall_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("run.json");
    let run = ctrl.run_ik(1, &dir, &json);
    // planning takes a few seconds; the first task's motion follows
    std::thread::sleep(Duration::from_secs(8));
    signal(run.id(), "-STOP");
    std::thread::sleep(stop);
    signal(run.id(), "-CONT");
    let out = run.wait_with_output().unwrap();
    ctrl.end();
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    (out, report)
}

#[test]
fn a_host_stopped_50_ms_is_a_few_late_cycles_reported_and_the_run_ends_ok() {
    let (out, report) = run_with_the_host_stopped_for(Duration::from_millis(50), "50ms");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains("faults: 0"), "{stdout}");
    let f = &report["figures"];
    // the 50 ms the host stood still are at least 5 consecutive 8 ms cycles without a target
    let run = f["servo_max_consecutive_late"].as_u64().unwrap();
    assert!((5..=12).contains(&run), "{f}");
    assert!(f["servo_late_cycles"].as_u64().unwrap() >= run, "{f}");
    assert_eq!(f["servo_late_limit"].as_u64(), Some(12), "{f}");
    // the core had no fresh measurement on those steps either, counted, not filled in
    assert!(f["max_consecutive_stale"].as_u64().unwrap() >= 4, "{f}");
    assert!(stdout.contains("controller late cycles"), "{stdout}");
    // a tcp:// robot is held to the robot model's bound
    assert!((f["following_error_rad"].as_f64().unwrap() - 0.1).abs() < 1e-6, "{f}");
    assert!(
        f["following_error_source"]
            .as_str()
            .unwrap()
            .contains("servo.following_error_rad"),
        "{f}"
    );
}

#[test]
fn a_host_stopped_300_ms_is_the_controllers_stream_fault_naming_the_late_cycles() {
    let (out, report) = run_with_the_host_stopped_for(Duration::from_millis(300), "300ms");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stdout}\n{stderr}");
    assert!(stdout.contains("faults: 1"), "{stdout}");
    let f = &report["figures"];
    let fault = f["fault"].as_str().unwrap();
    assert!(
        fault.contains("servo stream fault: 13 consecutive late cycles"),
        "{fault}"
    );
    assert_eq!(f["servo_max_consecutive_late"].as_u64(), Some(13), "{f}");
}
