//! `cargo xtask run [-- ARGS]` and `cargo xtask ui [-- ARGS]`: the main job
//! and the operator page from a fresh clone in one command. `cargo run
//! --bin twinarm` builds only `twinarm`, never the core `twinarm-rt` (another
//! package's binary, behind rt-core's "runtime" feature) that both execute
//! through, so this builds the workspace's binaries (`cargo build --bins`,
//! release by default: the same build, features and artifacts as the
//! README's `cargo build --release --bins`), then starts `twinarm run ARGS`
//! (or `twinarm ui ARGS`) with `--rt-bin` set to the `twinarm-rt` just built.
//! twinarm's standard output, standard error and exit code are the
//! command's own (on Unix the job replaces this process).

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{Context, Result, bail};
use serde_json::Value;

use crate::cargo;
use crate::step::show;

/// Which of twinarm's commands to start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Job {
    /// `twinarm run`: the standard groups planned and executed.
    Run,
    /// `twinarm ui`: the operator page.
    Ui,
}

impl Job {
    fn subcommand(self) -> &'static str {
        match self {
            Self::Run => "run",
            Self::Ui => "ui",
        }
    }
}

/// How to build and start a job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Launch {
    /// twinarm's command.
    pub(crate) job: Job,
    /// The cargo profile the binaries are built with.
    pub(crate) profile: String,
    /// Build the test targets too: the features `cargo test` resolves (with
    /// the dev-dependencies), so that in a target directory the tests built
    /// only what is missing is built again.
    pub(crate) as_tested: bool,
    /// Arguments for twinarm's command.
    pub(crate) args: Vec<String>,
}

impl Launch {
    /// `cargo build --profile P --workspace --bins [--tests]`.
    fn build_args(&self) -> Vec<String> {
        let mut a: Vec<String> = ["build", "--profile", &self.profile, "--workspace", "--bins"]
            .map(String::from)
            .into();
        if self.as_tested {
            a.push("--tests".into());
        }
        a
    }

    /// twinarm's arguments: the command, `--rt-bin RT` unless ARGS give one, then ARGS.
    fn job_args(&self, rt: &Path) -> Vec<String> {
        let mut a = vec![self.job.subcommand().to_owned()];
        let explicit = self.args.iter().any(|x| x == "--rt-bin" || x.starts_with("--rt-bin="));
        if !explicit {
            a.push("--rt-bin".into());
            a.push(rt.to_string_lossy().into_owned());
        }
        a.extend(self.args.iter().cloned());
        a
    }
}

/// The directory cargo puts a profile's binaries in (`dev` and `test` in `debug`, `bench` in `release`).
pub(crate) fn profile_dir(profile: &str) -> &str {
    match profile {
        "dev" | "test" => "debug",
        "bench" => "release",
        other => other,
    }
}

/// Builds, then runs the job; its exit code is returned (or, on Unix, the job replaces this process).
pub(crate) fn run(root: &Path, launch: &Launch) -> Result<ExitCode> {
    let target = target_dir(root)?;
    let mut build = cargo_in(root);
    build.args(launch.build_args());
    eprintln!("xtask: building twinarm and twinarm-rt: {}", show(&build));
    let status = build
        .status()
        .with_context(|| format!("cannot start `{}`", show(&build)))?;
    if !status.success() {
        bail!("the build failed ({status}): `{}`", show(&build));
    }
    let dir = target.join(profile_dir(&launch.profile));
    let twinarm = dir.join(format!("twinarm{}", std::env::consts::EXE_SUFFIX));
    let rt = dir.join(format!("twinarm-rt{}", std::env::consts::EXE_SUFFIX));
    for bin in [&twinarm, &rt] {
        if !bin.is_file() {
            bail!("the build succeeded but left no {}", bin.display());
        }
    }
    let mut job = Command::new(&twinarm);
    job.args(launch.job_args(&rt));
    eprintln!("xtask: {}", show(&job));
    exec(job)
}

/// Replaces this process with `cmd` (Unix), else waits for it and returns its exit code.
fn exec(mut cmd: Command) -> Result<ExitCode> {
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt as _;
        let e = cmd.exec();
        Err(e).with_context(|| format!("cannot start `{}`", show(&cmd)))
    }
    #[cfg(not(unix))]
    {
        let status = cmd.status().with_context(|| format!("cannot start `{}`", show(&cmd)))?;
        Ok(status
            .code()
            .and_then(|c| u8::try_from(c).ok())
            .map_or(ExitCode::FAILURE, ExitCode::from))
    }
}

/// Cargo in `root`; a relative CARGO_TARGET_DIR is taken from where the
/// command was typed, as cargo took it for this xtask.
fn cargo_in(root: &Path) -> Command {
    let mut c = Command::new(cargo());
    c.current_dir(root);
    if let Some(dir) = std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from)
        && dir.is_relative()
        && let Ok(here) = std::env::current_dir()
    {
        c.env("CARGO_TARGET_DIR", here.join(dir));
    }
    c
}

/// The workspace's target directory as cargo sees it (CARGO_TARGET_DIR, `build.target-dir`, else `target/`).
pub(crate) fn target_dir(root: &Path) -> Result<PathBuf> {
    let out = cargo_in(root)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .output()
        .context("cannot run `cargo metadata`")?;
    if !out.status.success() {
        bail!(
            "`cargo metadata` failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let meta: Value = serde_json::from_slice(&out.stdout).context("reading `cargo metadata`'s output")?;
    meta.get("target_directory")
        .and_then(Value::as_str)
        .map(PathBuf::from)
        .context("`cargo metadata` gave no target_directory")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn launch(job: Job, profile: &str, args: &[&str]) -> Launch {
        Launch {
            job,
            profile: profile.into(),
            as_tested: false,
            args: args.iter().map(|s| (*s).to_owned()).collect(),
        }
    }

    #[test]
    fn the_built_core_goes_first_and_the_users_arguments_follow_unchanged() {
        let l = launch(Job::Run, "release", &["--method", "ik", "--groups", "1"]);
        let a = l.job_args(Path::new("/t/release/twinarm-rt"));
        assert_eq!(
            a,
            [
                "run",
                "--rt-bin",
                "/t/release/twinarm-rt",
                "--method",
                "ik",
                "--groups",
                "1"
            ]
        );
        let l = launch(Job::Ui, "release", &["--port", "0"]);
        assert_eq!(l.job_args(Path::new("/rt")), ["ui", "--rt-bin", "/rt", "--port", "0"]);
    }

    #[test]
    fn an_rt_bin_of_the_users_own_is_kept_and_not_doubled() {
        for given in [&["--rt-bin", "/mine"][..], &["--rt-bin=/mine"][..]] {
            let l = launch(Job::Run, "release", given);
            let a = l.job_args(Path::new("/built"));
            assert!(!a.iter().any(|x| x == "/built"), "{a:?}");
            assert_eq!(a.iter().filter(|x| x.starts_with("--rt-bin")).count(), 1, "{a:?}");
        }
    }

    #[test]
    fn the_build_is_the_workspaces_bins_in_the_profile_and_the_tests_only_when_asked() {
        let mut l = launch(Job::Run, "dev", &[]);
        assert_eq!(l.build_args(), ["build", "--profile", "dev", "--workspace", "--bins"]);
        l.as_tested = true;
        assert_eq!(l.build_args().last().map(String::as_str), Some("--tests"));
    }

    #[test]
    fn profiles_map_to_cargos_output_directories() {
        assert_eq!(profile_dir("dev"), "debug");
        assert_eq!(profile_dir("test"), "debug");
        assert_eq!(profile_dir("release"), "release");
        assert_eq!(profile_dir("bench"), "release");
        assert_eq!(profile_dir("dist"), "dist");
    }
}
