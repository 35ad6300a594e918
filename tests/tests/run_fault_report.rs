//! `twinarm run` against a separate `twinarm sim-controller` process that is
//! stopped (SIGSTOP) for a while mid-run: a real lag, so a fault. The run's
//! report still covers every task planned, says which were not executed and
//! why, and carries the loop figures measured up to the fault.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use core::time::Duration;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use twinarm_host::planner::task::HOME;
use twinarm_tests::{twinarm_binary, twinarm_rt_binary};

fn signal(pid: u32, sig: &str) {
    let s = Command::new("kill").arg(sig).arg(pid.to_string()).status().unwrap();
    assert!(s.success(), "kill {sig} {pid}");
}

#[test]
fn a_stalled_controller_is_a_fault_and_the_report_still_covers_every_task() {
    let bin = twinarm_binary().unwrap();
    let start: Vec<String> = HOME.rad.iter().map(|v| v.to_string()).collect();
    let mut ctrl = Command::new(bin)
        .args(["sim-controller", "--port", "0", "--status-port", "0", "--start"])
        .arg(start.join(","))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(ctrl.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let ready: serde_json::Value = serde_json::from_str(&line).unwrap();
    let command = ready["command_addr"].as_str().unwrap().to_string();
    let status_port = ready["status_addr"]
        .as_str()
        .unwrap()
        .rsplit(':')
        .next()
        .unwrap()
        .to_string();
    let dir = std::env::temp_dir().join(format!("twinarm_run_fault_report_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("run.json");
    let run = Command::new(bin)
        .args([
            "--robot",
            &format!("tcp://{command}"),
            "run",
            "--method",
            "ik",
            "--groups",
            "2",
        ])
        .args(["--status-port", &status_port, "--json"])
        .arg(&json)
        .env("TWINARM_RT_BIN", twinarm_rt_binary().unwrap())
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // the controller stops answering for a while once the run is under way
    std::thread::sleep(Duration::from_secs(8));
    signal(ctrl.id(), "-STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(ctrl.id(), "-CONT");
    let out = run.wait_with_output().unwrap();
    let _ = ctrl.kill();
    let _ = ctrl.wait();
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
