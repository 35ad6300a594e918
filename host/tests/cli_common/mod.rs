//! Running the `twinarm` binary from a test: exit code, stdout, stderr, and
//! the checks every CLI test makes of them.
#![allow(dead_code, unreachable_pub, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

use serde_json::Value;

/// One run of the binary.
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    /// Stdout as JSON.
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", self.stdout))
    }

    /// Asserts exit code 2, nothing on stdout and a single stderr line
    /// containing every one of `needles`.
    pub fn assert_bad_input(&self, needles: &[&str]) {
        assert_eq!(self.code, 2, "stdout: {} stderr: {}", self.stdout, self.stderr);
        assert!(self.stdout.is_empty(), "stdout: {}", self.stdout);
        assert_eq!(
            self.stderr.trim_end().lines().count(),
            1,
            "one error line expected: {}",
            self.stderr
        );
        for n in needles {
            assert!(self.stderr.contains(n), "stderr lacks `{n}`: {}", self.stderr);
        }
    }
}

/// Runs `twinarm` with `args`.
pub fn twinarm(args: &[&str]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_twinarm")).args(args).output().unwrap();
    Run {
        code: out.status.code().expect("exited by a signal"),
        stdout: String::from_utf8(out.stdout).unwrap(),
        stderr: String::from_utf8(out.stderr).unwrap(),
    }
}
