//! `twinarm sim-controller`, `sim-gripper` and `diag` as processes: the
//! emulators print where they serve, diag reads them; bad arguments and
//! unreachable links are clear one-line errors.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

use serde_json::Value;

use crate::cli_common::twinarm;

/// An emulator process, killed when dropped.
struct Emulator {
    child: Child,
    ready: Value,
}

impl Emulator {
    fn start(args: &[&str]) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_twinarm"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let ready = serde_json::from_str(&line).unwrap_or_else(|e| panic!("ready line is not JSON ({e}): {line}"));
        Self { child, ready }
    }

    fn get(&self, key: &str) -> &str {
        self.ready[key].as_str().unwrap()
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn diag_jaka_reads_the_emulated_controller_without_moving_it() {
    let sim = Emulator::start(&[
        "sim-controller",
        "--port",
        "0",
        "--status-port",
        "0",
        "--start",
        "0,1.2,-1.1,0.5,0.3,0",
    ]);
    assert_eq!(sim.ready["servo_time_constant_s"], 0.02);
    let status_port = sim.get("status_addr").rsplit(':').next().unwrap().to_string();
    let run = twinarm(&[
        "diag",
        "jaka",
        "--addr",
        sim.get("command_addr"),
        "--status-port",
        &status_port,
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let v = run.json();
    assert_eq!(
        (v["powered_on"].as_bool(), v["enabled"].as_bool()),
        (Some(false), Some(false))
    );
    assert!((v["joints"]["rad"][1].as_f64().unwrap() - 1.2).abs() < 1e-5, "{v}");
    assert!(
        (v["joints"]["deg"][1].as_f64().unwrap() - 1.2f64.to_degrees()).abs() < 1e-3,
        "{v}"
    );
    assert_eq!(v["within_limits"], true);
    assert!(
        (v["status"]["joint_actual"]["rad"][2].as_f64().unwrap() + 1.1).abs() < 1e-5,
        "{v}"
    );
    assert_eq!(v["status"]["inpos"], true);
}

#[test]
fn diag_jaka_bad_address_is_bad_input() {
    for bad in ["localhost", "127.0.0.1:70000", "127.0.0.1:x"] {
        twinarm(&["diag", "jaka", "--addr", bad]).assert_bad_input(&["--addr", bad]);
    }
    twinarm(&["diag", "jaka", "--addr", "127.0.0.1:1", "--timeout-ms", "0"]).assert_bad_input(&["--timeout-ms"]);
}

#[test]
fn diag_jaka_with_no_controller_says_it_cannot_connect() {
    let run = twinarm(&["diag", "jaka", "--addr", "127.0.0.1:1", "--timeout-ms", "500"]);
    assert_eq!(run.code, 4, "{}", run.stderr);
    assert!(run.stdout.is_empty());
    assert!(
        run.stderr
            .contains("cannot connect to the JAKA controller at 127.0.0.1:1"),
        "{}",
        run.stderr
    );
}

#[test]
fn sim_controller_on_a_busy_port_is_refused() {
    let sim = Emulator::start(&["sim-controller", "--port", "0", "--status-port", "0"]);
    let port = sim.get("command_addr").rsplit(':').next().unwrap().to_string();
    twinarm(&["sim-controller", "--port", &port, "--status-port", "0"]).assert_bad_input(&["--port", "cannot listen"]);
}

#[test]
fn diag_gripper_reads_the_emulated_gripper() {
    let sim = Emulator::start(&["sim-gripper", "--pty", "--cube-width-m", "0.03"]);
    assert!((sim.ready["cube_width_m"].as_f64().unwrap() - 0.03).abs() < 1e-6);
    let run = twinarm(&["diag", "gripper", "--port", sim.get("port"), "--timeout-ms", "1000"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let v = run.json();
    assert_eq!(v["status"]["initialized"], false);
    assert_eq!(v["status"]["state"], "reached");
    assert!((v["status"]["opening_m"].as_f64().unwrap() - 0.05).abs() < 1e-6, "{v}");
    let regs = v["registers"].as_array().unwrap();
    assert_eq!(regs.len(), 10);
    let speed = regs.iter().find(|r| r["name"] == "speed").unwrap();
    assert_eq!(
        (speed["address"].as_str(), speed["value"].as_u64()),
        (Some("0x0104"), Some(50))
    );
}

#[test]
fn sim_gripper_and_diag_gripper_bad_arguments() {
    twinarm(&["sim-gripper"]).assert_bad_input(&["--pty", "pseudo-terminal"]);
    twinarm(&["sim-gripper", "--pty", "--cube-width-m", "0.2"]).assert_bad_input(&["--cube-width-m", "0.2"]);
    let run = twinarm(&["diag", "gripper", "--port", "/dev/twinarm-no-such-port"]);
    assert_eq!(run.code, 4, "{}", run.stderr);
    assert!(run.stderr.contains("/dev/twinarm-no-such-port"), "{}", run.stderr);
}
