//! The `twinarm-rt` child process: where its binary is, starting it on a
//! service prefix of its own, its stderr forwarded line by line, and its loop
//! statistics (the JSON line it prints at exit) read back.

use core::time::Duration;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::error::RunError;

/// Name of the core's binary.
pub const CORE_BIN: &str = "twinarm-rt";

/// The loop statistics `twinarm-rt` prints at exit (microseconds).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoreReport {
    /// Servo steps run.
    pub steps: u64,
    /// The servo period, microseconds.
    pub period_us: u64,
    /// Steps that ran past the next deadline.
    pub overruns: u64,
    /// Wake-up lateness against the absolute deadline, median.
    pub jitter_p50_us: f64,
    /// Wake-up lateness, 99th percentile.
    pub jitter_p99_us: f64,
    /// Wake-up lateness, worst.
    pub jitter_max_us: f64,
    /// Work per step (receive, controller step, publish), median.
    pub step_work_p50_us: f64,
    /// Work per step, 99th percentile.
    pub step_work_p99_us: f64,
    /// Work per step, worst.
    pub step_work_max_us: f64,
    /// Steps a moving arm had no fresh measurement (the host answered late).
    #[serde(default)]
    pub stale_measurements: u64,
    /// The longest run of such steps.
    #[serde(default)]
    pub max_consecutive_stale: u32,
}

/// Where `twinarm-rt` is: `explicit` (`--rt-bin`), else `TWINARM_RT_BIN`,
/// else beside the running executable (cargo puts both binaries of a
/// `cargo build --bins` there).
pub fn locate(explicit: Option<&Path>) -> Result<PathBuf, RunError> {
    let mut looked = Vec::new();
    let candidates: Vec<PathBuf> = if let Some(p) = explicit {
        vec![p.to_path_buf()]
    } else if let Some(p) = std::env::var_os("TWINARM_RT_BIN") {
        vec![PathBuf::from(p)]
    } else {
        std::env::current_exe()
            .ok()
            .and_then(|exe| exe.parent().map(Path::to_path_buf))
            .map(|dir| {
                let name = format!("{CORE_BIN}{}", std::env::consts::EXE_SUFFIX);
                // beside the exe; from a test or bench executable in deps/, one up
                let mut v = vec![dir.join(&name)];
                if dir.file_name().is_some_and(|n| n == "deps")
                    && let Some(up) = dir.parent()
                {
                    v.push(up.join(&name));
                }
                v
            })
            .unwrap_or_default()
    };
    for c in candidates {
        if c.is_file() {
            return Ok(c);
        }
        looked.push(c);
    }
    Err(RunError::CoreBinaryMissing { looked })
}

/// A running `twinarm-rt`; dropping it kills the process if it still runs.
#[derive(Debug)]
pub struct CoreProcess {
    child: Child,
    path: PathBuf,
    stderr: Arc<Mutex<Vec<String>>>,
    stderr_thread: Option<JoinHandle<()>>,
}

impl CoreProcess {
    /// Starts `path` on services `prefix/*` at `period_ms`, with `extra` arguments.
    pub fn spawn(path: &Path, prefix: &str, period_ms: u32, extra: &[&str]) -> Result<Self, RunError> {
        let period = period_ms.to_string();
        let mut command = Command::new(path);
        // a host that dies (even by SIGKILL) takes the core down with it: SIGTERM,
        // on which the core stops the arm and ends (its watchdog would stop it too)
        // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
        unsafe {
            std::os::unix::process::CommandExt::pre_exec(&mut command, || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) == 0 {
                    Ok(())
                } else {
                    Err(std::io::Error::last_os_error())
                }
            });
        }
        let mut child = command
            .args(["--period-ms", &period, "--service-prefix", prefix])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|source| RunError::CoreSpawn {
                path: path.to_path_buf(),
                source,
            })?;
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let stderr_thread = child.stderr.take().and_then(|pipe| {
            let lines = Arc::clone(&stderr);
            std::thread::Builder::new()
                .name("twinarm-rt-stderr".into())
                .spawn(move || {
                    for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                        eprintln!("{line}");
                        lines.lock().unwrap_or_else(PoisonError::into_inner).push(line);
                    }
                })
                .ok()
        });
        Ok(Self {
            child,
            path: path.to_path_buf(),
            stderr,
            stderr_thread,
        })
    }

    /// The binary.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The process id.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// How the process ended, `None` while it runs.
    pub fn exit(&mut self) -> Option<String> {
        match self.child.try_wait() {
            Ok(Some(status)) => Some(format!("twinarm-rt exited: {status}")),
            Ok(None) => None,
            Err(e) => Some(format!("cannot wait for twinarm-rt: {e}")),
        }
    }

    /// What it wrote on stderr so far.
    pub fn stderr_lines(&self) -> Vec<String> {
        self.stderr.lock().unwrap_or_else(PoisonError::into_inner).clone()
    }

    /// Waits (at most `within`) for the process to end and reads its loop
    /// statistics; kills it when it does not end in time.
    pub fn finish(mut self, within: Duration) -> Result<CoreReport, String> {
        let t0 = Instant::now();
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break s,
                Ok(None) if t0.elapsed() < within => std::thread::sleep(Duration::from_millis(5)),
                Ok(None) => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    return Err(format!("twinarm-rt did not end within {within:?}; killed"));
                }
                Err(e) => return Err(format!("cannot wait for twinarm-rt: {e}")),
            }
        };
        if let Some(t) = self.stderr_thread.take() {
            let _ = t.join();
        }
        let mut out = String::new();
        if let Some(mut s) = self.child.stdout.take() {
            let _ = s.read_to_string(&mut out);
        }
        if !status.success() {
            return Err(format!("twinarm-rt ended with {status}"));
        }
        let line = out
            .lines()
            .rev()
            .find(|l| l.trim_start().starts_with('{'))
            .ok_or_else(|| format!("twinarm-rt printed no statistics line (stdout: {out:?})"))?;
        serde_json::from_str(line).map_err(|e| format!("twinarm-rt's statistics line {line:?}: {e}"))
    }
}

impl Drop for CoreProcess {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_explicit_binary_names_the_path_and_how_to_build_it() {
        let e = locate(Some(Path::new("/nonexistent/twinarm-rt"))).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("/nonexistent/twinarm-rt"), "{text}");
        assert!(text.contains("cargo xtask run"), "{text}");
        assert!(text.contains("cargo build --release --bins"), "{text}");
    }

    #[test]
    fn the_statistics_line_parses() {
        let line = "{\"steps\": 10, \"period_us\": 8000, \"overruns\": 0, \"jitter_p50_us\": 16, \"jitter_p99_us\": 37, \"jitter_max_us\": 40.5, \"step_work_p50_us\": 4, \"step_work_p99_us\": 6, \"step_work_max_us\": 8.9}";
        let r: CoreReport = serde_json::from_str(line).unwrap();
        assert_eq!(r.steps, 10);
        assert_eq!(r.jitter_max_us, 40.5);
    }
}
