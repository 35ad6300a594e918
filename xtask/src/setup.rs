//! `cargo xtask setup [--no-install]`, the first step of `cargo xtask ci`:
//! every tool a later step needs is checked, in seconds. A missing one is
//! installed where this machine allows it (rustup, `cargo install`, pip,
//! `apt-get` when running as root); one that cannot be had fails the step
//! at once, before anything is installed or built, naming each missing tool
//! and how to install it. Optional tools (the bare-metal target, whose
//! absence makes the no_std proof fall back; cyclictest, for the latency
//! bench) only warn. Tools already present are kept as they are (no update).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Result, bail};
use serde_json::Value;

use crate::node_range::{Range, Version, parse_version};
use crate::step::{Timings, show};
use crate::{cargo, fuzz, nostd};

/// How much a tool matters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Need {
    /// A `ci` step fails without it.
    Required,
    /// Something falls back or a bench cannot run; the step warns.
    Optional,
}

/// How a missing tool is installed.
#[derive(Clone, Copy, Debug)]
enum Install {
    /// `rustup ARGS`.
    Rustup(&'static [&'static str]),
    /// `cargo install ARGS`.
    Cargo(&'static [&'static str]),
    /// `python3 -m pip install ARGS`.
    Pip(&'static [&'static str]),
    /// `apt-get install -y PACKAGES`, as root.
    Apt(&'static [&'static str]),
}

/// A look at this machine: what is there, or why not.
type Probe = fn(&Context) -> Result<String, String>;

/// A further condition, or why it does not hold.
type Condition = fn(&Context) -> Result<(), String>;

/// One tool a step needs.
struct Requirement {
    name: &'static str,
    /// The step that needs it.
    used_by: &'static str,
    need: Need,
    /// What is there (a version), or why it is missing.
    check: Probe,
    install: Install,
    /// A further condition for `install` to give what is needed here.
    install_gives_it: Option<Condition>,
    /// How to install it by hand.
    by_hand: &'static str,
}

/// Every requirement, in the order of the steps that need it.
const REQUIREMENTS: [Requirement; 11] = [
    Requirement {
        name: "rustfmt",
        used_by: "fmt",
        need: Need::Required,
        check: |c| version_of(&mut c.cmd("rustfmt", &["--version"])),
        install: Install::Rustup(&["component", "add", "rustfmt"]),
        install_gives_it: None,
        by_hand: "rustup component add rustfmt",
    },
    Requirement {
        name: "clippy",
        used_by: "clippy",
        need: Need::Required,
        check: |c| version_of(&mut c.cmd(&cargo(), &["clippy", "--version"])),
        install: Install::Rustup(&["component", "add", "clippy"]),
        install_gives_it: None,
        by_hand: "rustup component add clippy",
    },
    Requirement {
        name: "python3 with cv2 (opencv-python-headless)",
        used_by: "test (the detector's dictionaries checked against OpenCV)",
        need: Need::Required,
        check: |c| {
            version_of(&mut c.cmd(
                "python3",
                &[
                    "-c",
                    "import cv2; cv2.aruco.getPredefinedDictionary; print('cv2', cv2.__version__)",
                ],
            ))
        },
        install: Install::Pip(&["opencv-python-headless"]),
        install_gives_it: None,
        by_hand: "python3 -m pip install opencv-python-headless (Python 3 with pip, e.g. in a venv on PATH)",
    },
    Requirement {
        name: "DejaVu Sans font",
        used_by: "test (the figures' text)",
        need: Need::Required,
        check: |_| font(),
        install: Install::Apt(&["fonts-dejavu-core"]),
        install_gives_it: Some(|_| unset("TWINARM_FONT")),
        by_hand: "apt-get install fonts-dejavu-core, or set TWINARM_FONT to a .ttf file",
    },
    Requirement {
        name: "git",
        used_by: "ui (the fresh page build against the committed ui/web/dist)",
        need: Need::Required,
        check: |c| version_of(&mut c.cmd("git", &["--version"])),
        install: Install::Apt(&["git"]),
        install_gives_it: None,
        by_hand: "apt-get install git",
    },
    Requirement {
        name: "Node.js with npm",
        used_by: "ui (npm ci, the Vite build, the browser tests)",
        need: Need::Required,
        check: node,
        install: Install::Apt(&["nodejs", "npm"]),
        install_gives_it: Some(apt_node_is_new_enough),
        by_hand: "a Node.js release in the range the page's packages ask for (ui/web/package-lock.json) \
                  with npm, from https://nodejs.org/ or a distribution package that new",
    },
    Requirement {
        name: "chromium",
        used_by: "ui: browser tests (headless, driven by playwright-core)",
        need: Need::Required,
        check: |c| {
            let bin = chromium_path();
            version_of(&mut c.cmd(&bin.to_string_lossy(), &["--version"]))
        },
        install: Install::Apt(&["chromium"]),
        install_gives_it: Some(|_| unset("CHROMIUM")),
        by_hand: "apt-get install chromium, or set CHROMIUM to a Chromium or Chrome binary",
    },
    Requirement {
        name: "nightly toolchain",
        used_by: "fuzz (cargo-fuzz builds on nightly)",
        need: Need::Required,
        check: |c| version_of(&mut c.cmd("rustup", &["run", "nightly", "rustc", "--version"])),
        install: Install::Rustup(&["toolchain", "install", "nightly", "--profile", "minimal"]),
        install_gives_it: None,
        by_hand: "rustup toolchain install nightly --profile minimal",
    },
    Requirement {
        name: "cargo-fuzz",
        used_by: "fuzz",
        need: Need::Required,
        check: |c| version_of(fuzz::nightly_cargo().current_dir(&c.root).args(["fuzz", "--version"])),
        install: Install::Cargo(&["cargo-fuzz", "--locked"]),
        install_gives_it: None,
        by_hand: "cargo install cargo-fuzz --locked",
    },
    Requirement {
        name: nostd::TARGET,
        used_by: "no_std proof (without it: the host link check, a fallback)",
        need: Need::Optional,
        check: |_| match nostd::target_installed() {
            Ok(true) => Ok(String::from("installed")),
            Ok(false) => Err(String::from("not installed")),
            Err(why) => Err(why),
        },
        install: Install::Rustup(&["target", "add", nostd::TARGET]),
        install_gives_it: None,
        by_hand: "rustup target add thumbv7em-none-eabihf",
    },
    Requirement {
        name: "cyclictest (rt-tests)",
        used_by: "the machine's own wake-up latency, beside twinarm-rt's (not a ci step)",
        need: Need::Optional,
        check: |c| {
            on_path("cyclictest")
                .ok_or_else(|| String::from("`cyclictest` is not on PATH"))
                .and_then(|bin| version_of(&mut c.cmd(&bin.to_string_lossy(), &["--help"])))
        },
        install: Install::Apt(&["rt-tests"]),
        install_gives_it: None,
        by_hand: "apt-get install rt-tests",
    },
];

/// Prints `no`, or the EXTERNALLY-MANAGED file that makes pip refuse to install (outside a venv).
const PEP_668: &str = "import os, sys, sysconfig
f = os.path.join(sysconfig.get_path('stdlib'), 'EXTERNALLY-MANAGED')
print(f if sys.prefix == sys.base_prefix and os.path.exists(f) else 'no')";

/// Where the figures look for DejaVu Sans (host/src/plot_font.rs).
const FONT_PATHS: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
];

/// What the checks share.
struct Context {
    root: PathBuf,
    /// The `engines.node` ranges of the page's packages.
    node_ranges: Result<Vec<(String, Range)>, String>,
}

impl Context {
    fn cmd(&self, program: &str, args: &[&str]) -> Command {
        let mut c = Command::new(program);
        c.current_dir(&self.root).args(args);
        c
    }
}

/// `cargo xtask setup`: the checks and installs alone, with their timing.
pub(crate) fn run(root: &Path, install: bool) -> Result<()> {
    let mut t = Timings::default();
    let result = steps(root, install, &mut t);
    println!("xtask: step timings:\n{}", t.summary());
    result
}

/// Checks every requirement, installs the missing ones this machine can
/// (unless `install` is false), and fails naming every required one that is
/// still missing; `t` gets the checks' time and each install's.
pub(crate) fn steps(root: &Path, install: bool, t: &mut Timings) -> Result<()> {
    let start = Instant::now();
    println!("xtask: ==> setup: checking what the steps need");
    let ctx = Context {
        root: root.to_path_buf(),
        node_ranges: node_ranges(root),
    };
    let mut missing = Vec::new();
    for r in &REQUIREMENTS {
        match (r.check)(&ctx) {
            Ok(what) => println!("setup: ok      {:<44} {what}", r.name),
            Err(why) => {
                println!("setup: MISSING {:<44} {why}", r.name);
                missing.push((r, why));
            }
        }
    }
    let mut planned = Vec::new();
    let mut unmet = Vec::new();
    for (r, why) in missing {
        let can = if install {
            installable(&ctx, r)
        } else {
            Err(String::from("setup runs with --no-install"))
        };
        match can {
            Ok(cmd) => planned.push((r, cmd)),
            Err(cannot) => unmet.push((r, why, cannot)),
        }
    }
    t.record("setup: checks", start.elapsed());
    let (required, optional): (Vec<_>, Vec<_>) = unmet.into_iter().partition(|(r, ..)| r.need == Need::Required);
    for (r, why, cannot) in &optional {
        println!(
            "setup: warning: {} ({}) is missing: {why}; not installed here ({cannot}); to install: {}",
            r.name, r.used_by, r.by_hand
        );
    }
    if !required.is_empty() {
        let mut msg = format!(
            "setup: {} required tool(s) missing that cannot be installed here:\n",
            required.len()
        );
        for (r, why, cannot) in &required {
            let _ = writeln!(
                msg,
                "  - {} (for {}): {why}; not installed: {cannot}; to install: {}",
                r.name, r.used_by, r.by_hand
            );
        }
        if !planned.is_empty() {
            let names: Vec<&str> = planned.iter().map(|(r, _)| r.name).collect();
            let _ = writeln!(msg, "  (setup would install these itself: {})", names.join(", "));
        }
        bail!("{}", msg.trim_end());
    }
    let mut apt_updated = false;
    let mut failed = Vec::new();
    for (r, mut cmd) in planned {
        if matches!(r.install, Install::Apt(_)) && !apt_updated {
            apt_updated = true;
            // a failed update still leaves the old lists; the install says what is wrong
            let _ = t.run("setup: apt-get update", &mut apt(&["update", "-qq"]));
        }
        let step = format!("setup: install {}", r.name);
        let ran = t.run(&step, &mut cmd);
        match (ran, (r.check)(&ctx)) {
            (Ok(()), Ok(what)) => println!("setup: installed {}: {what}", r.name),
            (ran, now) => {
                let why = match (ran, now) {
                    (Err(e), _) => format!("{e:#}"),
                    (Ok(()), Err(still)) => format!("installed, but still: {still}"),
                    (Ok(()), Ok(_)) => String::new(),
                };
                if r.need == Need::Required {
                    failed.push(format!(
                        "  - {} (for {}): {why}; to install: {}",
                        r.name, r.used_by, r.by_hand
                    ));
                } else {
                    println!(
                        "setup: warning: {} ({}) could not be installed: {why}; to install: {}",
                        r.name, r.used_by, r.by_hand
                    );
                }
            }
        }
    }
    if !failed.is_empty() {
        bail!("setup: could not install what the steps need:\n{}", failed.join("\n"));
    }
    println!(
        "xtask: <== setup: ok in {:.1} s{}",
        start.elapsed().as_secs_f64(),
        if optional.is_empty() {
            ""
        } else {
            " (optional tools missing, see the warnings)"
        }
    );
    Ok(())
}

/// The command that installs `r` here, or why there is none.
fn installable(ctx: &Context, r: &Requirement) -> Result<Command, String> {
    let cmd = match r.install {
        Install::Rustup(args) => {
            version_of(&mut ctx.cmd("rustup", &["--version"])).map_err(|e| format!("no rustup ({e})"))?;
            ctx.cmd("rustup", args)
        }
        Install::Cargo(args) => {
            version_of(&mut ctx.cmd(&cargo(), &["--version"])).map_err(|e| format!("no cargo ({e})"))?;
            let mut c = ctx.cmd(&cargo(), &["install"]);
            c.args(args);
            c
        }
        Install::Pip(args) => {
            version_of(&mut ctx.cmd("python3", &["-m", "pip", "--version"]))
                .map_err(|e| format!("no python3 with pip ({e})"))?;
            // PEP 668: a distribution's own Python refuses pip outside a venv
            let managed = version_of(&mut ctx.cmd("python3", &["-c", PEP_668]))?;
            if managed != "no" {
                return Err(format!(
                    "python3 is the distribution's ({managed}): pip installs only into a venv"
                ));
            }
            let mut c = ctx.cmd("python3", &["-m", "pip", "install", "--quiet"]);
            c.args(args);
            c
        }
        Install::Apt(packages) => {
            if on_path("apt-get").is_none() {
                return Err(String::from("no apt-get on this machine"));
            }
            if !is_root() {
                return Err(String::from("apt-get needs root and this is not root"));
            }
            let mut c = apt(&["install", "-y", "-qq"]);
            c.args(packages);
            c
        }
    };
    if let Some(gives) = r.install_gives_it {
        gives(ctx)?;
    }
    Ok(cmd)
}

/// `var` is not set: a package installs to its own place, not where `var` points.
fn unset(var: &str) -> Result<(), String> {
    match std::env::var_os(var) {
        None => Ok(()),
        Some(v) => Err(format!(
            "{var} is set ({}), and a package would not put it there",
            v.to_string_lossy()
        )),
    }
}

/// `apt-get ARGS`, not asking anything.
fn apt(args: &[&str]) -> Command {
    let mut c = Command::new("apt-get");
    c.env("DEBIAN_FRONTEND", "noninteractive").args(args);
    c
}

/// The first line `cmd` prints (its version), or why it did not run.
fn version_of(cmd: &mut Command) -> Result<String, String> {
    let shown = show(cmd);
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("`{shown}` cannot run: {e}"))?;
    let first = |b: &[u8]| {
        String::from_utf8_lossy(b)
            .lines()
            .map(str::trim)
            .find(|l| !l.is_empty())
            .map(str::to_owned)
    };
    if !out.status.success() {
        // the line naming the error (`error: no such command`, Python's
        // `ModuleNotFoundError: ...` after its traceback), else the first
        let text = String::from_utf8_lossy(if out.stderr.is_empty() {
            &out.stdout
        } else {
            &out.stderr
        })
        .into_owned();
        let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        let said = lines
            .iter()
            .find(|l| l.to_ascii_lowercase().contains("error"))
            .or(lines.first())
            .copied()
            .unwrap_or_default();
        return Err(format!("`{shown}` failed ({}): {said}", out.status));
    }
    Ok(first(&out.stdout)
        .or_else(|| first(&out.stderr))
        .unwrap_or_else(|| String::from("present")))
}

/// Whether this process runs as root (`id -u` is 0).
fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// `name` as found on PATH.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(name)).find(|p| p.is_file())
}

/// The Chromium the browser tests start: CHROMIUM, else /usr/bin/chromium (ui/tests/browser.mjs).
fn chromium_path() -> PathBuf {
    std::env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from)
}

/// The font the figures use: TWINARM_FONT, else DejaVu Sans in one of its usual places.
fn font() -> Result<String, String> {
    if let Some(f) = std::env::var_os("TWINARM_FONT") {
        let f = PathBuf::from(f);
        return if f.is_file() {
            Ok(format!("TWINARM_FONT={}", f.display()))
        } else {
            Err(format!("TWINARM_FONT={} is not a file", f.display()))
        };
    }
    FONT_PATHS
        .iter()
        .find(|p| Path::new(p).is_file())
        .map(|p| (*p).to_owned())
        .ok_or_else(|| format!("none of {}", FONT_PATHS.join(", ")))
}

/// The `engines.node` range of every package `npm ci` installs on every
/// platform (the optional ones are other platforms' builds), from the lock.
fn node_ranges(root: &Path) -> Result<Vec<(String, Range)>, String> {
    let path = root.join("ui/web/package-lock.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let lock: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let packages = lock
        .get("packages")
        .and_then(Value::as_object)
        .ok_or_else(|| format!("{}: no `packages`", path.display()))?;
    let mut ranges = Vec::new();
    for (name, p) in packages {
        if p.get("optional").and_then(Value::as_bool) == Some(true) {
            continue;
        }
        if let Some(range) = p.pointer("/engines/node").and_then(Value::as_str) {
            let name = name.strip_prefix("node_modules/").unwrap_or(name);
            ranges.push((
                name.to_owned(),
                Range::parse(range).map_err(|e| format!("{name}: {e}"))?,
            ));
        }
    }
    Ok(ranges)
}

/// The packages whose range excludes `v`.
fn refusing(ranges: &[(String, Range)], v: Version) -> Vec<String> {
    ranges
        .iter()
        .filter(|(_, r)| !r.contains(v))
        .map(|(name, r)| format!("{name} wants {r}"))
        .collect()
}

/// Node in the range of every package, and npm.
fn node(c: &Context) -> Result<String, String> {
    let ranges = c.node_ranges.as_ref().map_err(String::clone)?;
    let text = version_of(&mut c.cmd("node", &["--version"]))?;
    let v = parse_version(&text).ok_or_else(|| format!("cannot read the version of `node --version`: {text:?}"))?;
    let refused = refusing(ranges, v);
    if !refused.is_empty() {
        return Err(format!("node {text} is too old or too new: {}", refused.join("; ")));
    }
    let npm = version_of(&mut c.cmd("npm", &["--version"]))?;
    Ok(format!("node {text}, npm {npm}"))
}

/// apt's `nodejs` candidate is in the page's range (Debian 12's Node 18 is not).
fn apt_node_is_new_enough(c: &Context) -> Result<(), String> {
    let ranges = c.node_ranges.as_ref().map_err(String::clone)?;
    let out = c
        .cmd("apt-cache", &["policy", "nodejs"])
        .output()
        .map_err(|e| format!("apt-cache policy nodejs: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let candidate = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("Candidate:"))
        .map(str::trim)
        .unwrap_or("(none)");
    let v = parse_version(candidate).ok_or_else(|| format!("apt has no nodejs package (candidate {candidate})"))?;
    let refused = refusing(ranges, v);
    if refused.is_empty() {
        Ok(())
    } else {
        Err(format!("apt's nodejs is {candidate}: {}", refused.join("; ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> PathBuf {
        crate::workspace_root()
    }

    #[test]
    fn the_font_paths_are_the_ones_the_figures_look_in() {
        let src = std::fs::read_to_string(root().join("host/src/plot_font.rs")).unwrap();
        for p in FONT_PATHS {
            assert!(src.contains(p), "{p} is not in host/src/plot_font.rs");
        }
    }

    #[test]
    fn the_locks_node_ranges_all_parse_and_want_at_least_vites() {
        let ranges = node_ranges(&root()).unwrap();
        assert!(ranges.iter().any(|(n, _)| n == "vite"), "{ranges:?}");
        // Debian 12's Node and 21 are refused by vite; 20.19 and 22.12 are taken by all
        assert!(!refusing(&ranges, (18, 20, 4)).is_empty());
        assert!(!refusing(&ranges, (21, 7, 0)).is_empty());
        assert!(
            refusing(&ranges, (20, 19, 0)).is_empty(),
            "{:?}",
            refusing(&ranges, (20, 19, 0))
        );
        assert!(refusing(&ranges, (22, 12, 0)).is_empty());
    }

    #[test]
    fn every_requirement_says_how_to_install_it_by_hand() {
        for r in &REQUIREMENTS {
            assert!(!r.by_hand.is_empty() && !r.used_by.is_empty(), "{}", r.name);
        }
        let optional: Vec<&str> = REQUIREMENTS
            .iter()
            .filter(|r| r.need == Need::Optional)
            .map(|r| r.name)
            .collect();
        assert_eq!(optional, [nostd::TARGET, "cyclictest (rt-tests)"]);
    }

    #[test]
    fn a_missing_program_is_named_with_why() {
        let e = version_of(&mut Command::new("/nonexistent/twinarm-no-such-tool")).unwrap_err();
        assert!(
            e.contains("/nonexistent/twinarm-no-such-tool") && e.contains("cannot run"),
            "{e}"
        );
        let e = version_of(Command::new("sh").args(["-c", "echo broken >&2; exit 3"])).unwrap_err();
        assert!(e.contains("broken") && e.contains("exit status: 3"), "{e}");
        let traceback = "echo 'Traceback (most recent call last):' >&2; echo \"ModuleNotFoundError: No module named 'cv2'\" >&2; exit 1";
        let e = version_of(Command::new("sh").args(["-c", traceback])).unwrap_err();
        assert!(e.contains("No module named 'cv2'"), "{e}");
        assert_eq!(
            version_of(Command::new("sh").args(["-c", "echo; echo v1.2"])).unwrap(),
            "v1.2"
        );
    }
}
