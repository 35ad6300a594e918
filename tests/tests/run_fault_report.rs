//! `twinarm run` against a separate `twinarm sim-controller` process that is
//! stopped (SIGSTOP) for a while mid-run: a real lag, so a fault. The run's
//! report still covers every task planned, says which were not executed and
//! why, and carries the loop figures measured up to the fault.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::time::Duration;

mod sim_controller_process;
use sim_controller_process::{SimControllerProcess, signal};

#[test]
fn a_stalled_controller_is_a_fault_and_the_report_still_covers_every_task() {
    let ctrl = SimControllerProcess::spawn();
    let dir = std::env::temp_dir().join(format!("twinarm_run_fault_report_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("run.json");
    let run = ctrl.run_ik(2, &dir, &json);
    // the controller stops answering for a while once the run is under way
    std::thread::sleep(Duration::from_secs(8));
    signal(ctrl.child.id(), "-STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(ctrl.child.id(), "-CONT");
    let out = run.wait_with_output().unwrap();
    ctrl.end();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(4), "{stdout}\n{stderr}");
    assert!(stdout.contains("faults: 1"), "{stdout}");
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let f = &report["figures"];
    // every task of both groups is planned and in the report
    assert_eq!(report["tasks"].as_array().unwrap().len(), 14, "{f}");
    assert_eq!(f["tasks"].as_u64(), Some(14), "{f}");
    let missing = f["not_executed_tasks"].as_array().unwrap();
    assert_eq!(missing.len() as u64, f["not_executed"].as_u64().unwrap(), "{f}");
    assert_eq!(
        f["executed"].as_u64().unwrap() + f["not_executed"].as_u64().unwrap(),
        14,
        "{f}"
    );
    let faulted: Vec<_> = missing.iter().filter(|t| t["reason"] == "faulted").collect();
    assert_eq!(faulted.len(), 1, "{missing:?}");
    assert!(
        faulted[0]["detail"].as_str().unwrap().contains("robot"),
        "{:?}",
        faulted[0]
    );
    assert!(
        stdout.contains("not executed:") && stdout.contains("faulted (group"),
        "{stdout}"
    );
    // the loop figures measured up to the fault are there
    assert!(f["core_steps"].as_u64().unwrap() > 0, "{f}");
    assert!(f["jitter_p99_us"].as_f64().is_some(), "{f}");
    assert!(f["answer_p50_us"].as_f64().is_some(), "{f}");
    assert!(!stdout.contains("- / -"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}
