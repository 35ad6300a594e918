//! The no_std proof: build `twinarm-shared` and `twinarm-rt-core` for a
//! bare-metal target, or, where that target cannot be installed, link them
//! into a `#![no_std] #![no_main]` binary for the host (`xtask/nostd-check/`),
//! which fails to build if anything pulls in std (a duplicate `panic_impl`).

use std::ffi::OsString;
use std::fmt;
use std::path::Path;
use std::process::{Command, Stdio};

use anyhow::{Context, Result};

use crate::cargo;
use crate::step::Timings;

/// The bare-metal target the core is built for.
pub(crate) const TARGET: &str = "thumbv7em-none-eabihf";

/// Set to anything but `0` or empty to skip the target and run the fallback.
const FORCE_FALLBACK_VAR: &str = "XTASK_FORCE_NOSTD_FALLBACK";

/// The link-check crate, relative to the workspace root (not a workspace member).
const CHECK_CRATE: &str = "xtask/nostd-check";

/// Which proof ran.
#[derive(Debug)]
pub(crate) enum Proof {
    /// Built for the bare-metal target.
    Target,
    /// The host link check ran, because of the reason given.
    Fallback(String),
}

impl fmt::Display for Proof {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Target => write!(f, "built for {TARGET}"),
            Self::Fallback(why) => write!(f, "host no_std link check (fallback: {why})"),
        }
    }
}

/// `cargo xtask nostd`: the proof alone, with its timing.
pub(crate) fn run(root: &Path) -> Result<()> {
    let mut t = Timings::default();
    let result = prove(root, &mut t);
    println!("xtask: step timings:\n{}", t.summary());
    result.map(|_| ())
}

/// Runs the proof, choosing the target build when the target is (or can be) installed.
pub(crate) fn prove(root: &Path, t: &mut Timings) -> Result<Proof> {
    let proof = match choose() {
        None => {
            println!("xtask: no_std proof: building for {TARGET}");
            let mut libs = cargo_deny_warnings(root);
            libs.args([
                "build",
                "-p",
                "twinarm-shared",
                "-p",
                "twinarm-rt-core",
                "--target",
                TARGET,
                "--release",
            ]);
            t.run(&format!("no_std ({TARGET})"), &mut libs)?;
            // Linking a binary too catches unresolved symbols, not only std.
            let mut link = check_crate_build(root, "release")?;
            link.args(["--target", TARGET]);
            t.run(&format!("no_std link ({TARGET})"), &mut link)?;
            Proof::Target
        }
        Some(why) => {
            println!("xtask: no_std proof: FALLBACK host link check, because {why}");
            let mut link = check_crate_build(root, "nostd-host")?;
            // No C runtime start files: the check crate brings its own `_start`.
            // libc only for memcpy/memset, which the host's compiler-builtins
            // leaves to it; std would still clash with the crate's panic handler.
            link.args(["--", "-C", "link-arg=-nostartfiles", "-C", "link-arg=-lc"]);
            t.run("no_std link (host fallback)", &mut link)?;
            Proof::Fallback(why)
        }
    };
    println!("xtask: no_std proof ran: {proof}");
    Ok(proof)
}

/// `None` to build for the target, or why the fallback must run.
fn choose() -> Option<String> {
    if std::env::var_os(FORCE_FALLBACK_VAR).is_some_and(|v| !v.is_empty() && v != "0") {
        return Some(format!("{FORCE_FALLBACK_VAR} is set"));
    }
    match target_installed() {
        Ok(true) => return None,
        Ok(false) => println!("xtask: {TARGET} is not installed; trying `rustup target add {TARGET}`"),
        Err(why) => return Some(why),
    }
    let added = Command::new("rustup").args(["target", "add", TARGET]).status();
    match added {
        Ok(s) if s.success() => None,
        Ok(s) => Some(format!("`rustup target add {TARGET}` failed ({s})")),
        Err(e) => Some(format!("`rustup target add {TARGET}` could not run: {e}")),
    }
}

/// Whether rustup lists the target as installed for the active toolchain.
pub(crate) fn target_installed() -> Result<bool, String> {
    let out = Command::new("rustup")
        .args(["target", "list", "--installed"])
        .stderr(Stdio::inherit())
        .output()
        .map_err(|e| format!("rustup is not available ({e})"))?;
    if !out.status.success() {
        return Err(format!("`rustup target list --installed` failed ({})", out.status));
    }
    Ok(String::from_utf8_lossy(&out.stdout).lines().any(|l| l.trim() == TARGET))
}

/// `cargo rustc --profile <profile>` of the link-check crate.
///
/// The crate's lock file starts as a copy of the workspace's, so the check
/// links the very dependency versions the workspace uses (cargo prunes the
/// rest). It builds into the workspace's target directory, where its
/// `release` profile (equal to the workspace's) reuses the libraries the
/// target build made.
fn check_crate_build(root: &Path, profile: &str) -> Result<Command> {
    let lock = root.join(CHECK_CRATE).join("Cargo.lock");
    std::fs::copy(root.join("Cargo.lock"), &lock)
        .with_context(|| format!("copying the workspace Cargo.lock to {}", lock.display()))?;
    let mut c = cargo_deny_warnings(root);
    if std::env::var_os("CARGO_TARGET_DIR").is_none() {
        c.env("CARGO_TARGET_DIR", root.join("target"));
    }
    let manifest = root.join(CHECK_CRATE).join("Cargo.toml");
    c.args(["rustc", "--profile", profile, "--manifest-path"]).arg(manifest);
    Ok(c)
}

/// A cargo command in `root` with `-D warnings` added to `RUSTFLAGS`.
///
/// Only the no_std builds get it: they have target directories of their own,
/// so it costs no rebuild elsewhere (clippy's `-D warnings` covers the rest).
fn cargo_deny_warnings(root: &Path) -> Command {
    let mut flags = std::env::var_os("RUSTFLAGS").unwrap_or_default();
    if !flags.is_empty() {
        flags.push(" ");
    }
    flags.push(OsString::from("-D warnings"));
    let mut c = Command::new(cargo());
    c.current_dir(root).env("RUSTFLAGS", flags);
    c
}
