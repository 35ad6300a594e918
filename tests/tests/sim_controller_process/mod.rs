//! A `twinarm sim-controller` process and a `twinarm run` against it over
//! TCP, for the tests that stop one of the two (`mod sim_controller_process;`).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

use twinarm_host::planner::task::HOME;
use twinarm_tests::{twinarm_binary, twinarm_rt_binary};

/// Sends `sig` (e.g. `-STOP`, `-CONT`) to process `pid`.
pub(crate) fn signal(pid: u32, sig: &str) {
    let s = Command::new("kill").arg(sig).arg(pid.to_string()).status().unwrap();
    assert!(s.success(), "kill {sig} {pid}");
}

/// The controller emulator as a process, at the home pose.
pub(crate) struct SimControllerProcess {
    pub(crate) child: Child,
    /// Its ready line (not every test that includes this module reads it).
    #[allow(dead_code)]
    pub(crate) ready: serde_json::Value,
    /// Its command address, `HOST:PORT`.
    pub(crate) command: String,
    /// Its status port.
    pub(crate) status_port: String,
}

impl SimControllerProcess {
    /// Starts `twinarm sim-controller` on free ports and reads its ready line.
    pub(crate) fn spawn() -> Self {
        let start: Vec<String> = HOME.rad.iter().map(|v| v.to_string()).collect();
        let mut child = Command::new(twinarm_binary().unwrap())
            .args(["sim-controller", "--port", "0", "--status-port", "0", "--start"])
            .arg(start.join(","))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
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
        Self {
            child,
            ready,
            command,
            status_port,
        }
    }

    /// `twinarm run --method ik --groups GROUPS` on this controller, in `dir`,
    /// its report to `json`, stdout and stderr piped.
    pub(crate) fn run_ik(&self, groups: u32, dir: &Path, json: &Path) -> Child {
        Command::new(twinarm_binary().unwrap())
            .args(["--robot", &format!("tcp://{}", self.command), "run", "--method", "ik"])
            .args(["--groups", &groups.to_string()])
            .args(["--status-port", &self.status_port, "--json"])
            .arg(json)
            .env("TWINARM_RT_BIN", twinarm_rt_binary().unwrap())
            .current_dir(dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    }

    /// Ends the process.
    pub(crate) fn end(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
