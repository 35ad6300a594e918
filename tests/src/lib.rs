//! Helpers for twinarm's cross-process tests: find (and if needed build) the
//! binaries under test and run them as a user would.
//!
//! Cargo only hands `CARGO_BIN_EXE_<name>` to the integration tests of the
//! package that owns the binary, and `twinarm` belongs to `twinarm-host`.
//! So this crate locates the target directory from its own test executable
//! (`<target>/<profile>/deps/<test>-<hash>`) and runs
//! `cargo build -p twinarm-host --bin twinarm` for the same profile and target
//! directory once per test process. That build is a no-op when the binary is
//! fresh (under `cargo test --workspace` cargo has just built it for the host's
//! own tests), and it makes `cargo test -p twinarm-tests` from a clean clone
//! work too, never running a stale binary. Cargo releases its build lock
//! before it runs the test executables, so the nested build does not block.
//! The nested build resolves features for `twinarm-host` alone, which can
//! differ from the outer command's unified set (dev-dependencies such as
//! proptest turn on features of shared dependencies): the first run then
//! compiles a second variant of the host's dependencies once (seconds);
//! cargo keeps both variants, so later runs are fresh.
//!
//! `TWINARM_BIN` overrides the lookup (e.g. to test an installed binary);
//! `twinarm-rt` (rt-core's binary, feature `runtime`) is found the same way,
//! `TWINARM_RT_BIN` overriding it.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// Where the test executable's profile directory is, and which cargo profile
/// made it: `(<target>/<profile>, profile name)`.
fn profile_dir() -> Result<(PathBuf, String), String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find the test executable: {e}"))?;
    // <target>/<profile>/deps/<test>-<hash>
    let deps = exe.parent().ok_or("test executable has no parent directory")?;
    let dir = if deps.file_name().is_some_and(|n| n == "deps") {
        deps.parent()
    } else {
        Some(deps)
    };
    let dir = dir
        .ok_or("test executable is not in <target>/<profile>/deps")?
        .to_path_buf();
    let name = dir
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or("profile directory has no name")?;
    // the dev and test profiles build into `debug`
    let profile = if name == "debug" {
        "dev".to_owned()
    } else {
        name.to_owned()
    };
    Ok((dir, profile))
}

fn build_twinarm() -> Result<PathBuf, String> {
    if let Some(bin) = std::env::var_os("TWINARM_BIN") {
        return Ok(PathBuf::from(bin));
    }
    let (dir, profile) = profile_dir()?;
    let target_dir = dir.parent().ok_or("profile directory has no parent")?;
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .args([
            "build",
            "--quiet",
            "-p",
            "twinarm-host",
            "--bin",
            "twinarm",
            "--profile",
            &profile,
        ])
        .arg("--target-dir")
        .arg(target_dir)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")))
        .status()
        .map_err(|e| format!("cannot run cargo to build twinarm: {e}"))?;
    if !status.success() {
        return Err(format!("`cargo build -p twinarm-host` failed: {status}"));
    }
    let bin = dir.join(format!("twinarm{}", std::env::consts::EXE_SUFFIX));
    if bin.is_file() {
        Ok(bin)
    } else {
        Err(format!("built twinarm, but {} is not there", bin.display()))
    }
}

/// Path of the `twinarm` binary, built for this test run's profile.
///
/// # Errors
///
/// When the binary cannot be found or built; the message says why.
pub fn twinarm_binary() -> Result<&'static Path, &'static str> {
    static BIN: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    BIN.get_or_init(build_twinarm).as_deref().map_err(String::as_str)
}

fn build_twinarm_rt() -> Result<PathBuf, String> {
    if let Some(bin) = std::env::var_os("TWINARM_RT_BIN") {
        return Ok(PathBuf::from(bin));
    }
    let (dir, profile) = profile_dir()?;
    let target_dir = dir.parent().ok_or("profile directory has no parent")?;
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .args([
            "build",
            "--quiet",
            "-p",
            "twinarm-rt-core",
            "--features",
            "runtime",
            "--bin",
            "twinarm-rt",
            "--profile",
            &profile,
        ])
        .arg("--target-dir")
        .arg(target_dir)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")))
        .status()
        .map_err(|e| format!("cannot run cargo to build twinarm-rt: {e}"))?;
    if !status.success() {
        return Err(format!(
            "`cargo build -p twinarm-rt-core --features runtime` failed: {status}"
        ));
    }
    let bin = dir.join(format!("twinarm-rt{}", std::env::consts::EXE_SUFFIX));
    if bin.is_file() {
        Ok(bin)
    } else {
        Err(format!("built twinarm-rt, but {} is not there", bin.display()))
    }
}

/// Path of the `twinarm-rt` binary (rt-core's, feature `runtime`), built for
/// this test run's profile; `TWINARM_RT_BIN` overrides it.
///
/// # Errors
///
/// When the binary cannot be found or built; the message says why.
pub fn twinarm_rt_binary() -> Result<&'static Path, &'static str> {
    static BIN: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    BIN.get_or_init(build_twinarm_rt).as_deref().map_err(String::as_str)
}

/// A finished run of a binary: exit code and output.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Run {
    /// Exit code; `None` when the process was killed by a signal.
    pub code: Option<i32>,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

/// Runs `twinarm` with `args` and waits for it, in the system's temporary
/// directory (so nothing depends on the workspace being the current directory).
///
/// # Errors
///
/// When the binary cannot be built or started.
pub fn run_twinarm(args: &[&str]) -> Result<Run, String> {
    let bin = twinarm_binary()?;
    let out = Command::new(bin)
        .args(args)
        .current_dir(std::env::temp_dir())
        .output()
        .map_err(|e| format!("cannot run {}: {e}", bin.display()))?;
    Ok(Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    })
}
