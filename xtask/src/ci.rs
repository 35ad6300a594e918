//! `cargo xtask ci`: the checks a change must pass, in order, failing fast.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::step::{Timings, show};
use crate::{TestProfile, cargo, fuzz, job, nostd, paths, setup};

/// Runs the paths check, the setup (installing what is missing when `install`), fmt, clippy,
/// the tests, the main job, the page's build and browser tests, the fuzz
/// smoke and the no_std proof in `root`.
pub(crate) fn run(root: &Path, test_profile: TestProfile, install: bool) -> Result<()> {
    let mut t = Timings::default();
    let result = steps(root, test_profile, install, &mut t);
    println!("xtask: step timings:\n{}", t.summary());
    match &result {
        Ok(nostd) => println!("xtask: ci passed (no_std proof: {nostd})"),
        Err(_) => println!("xtask: ci FAILED"),
    }
    result.map(|_| ())
}

fn steps(root: &Path, test_profile: TestProfile, install: bool, t: &mut Timings) -> Result<nostd::Proof> {
    // first, in seconds: every tool a later step needs, or what is missing and how to get it
    setup::steps(root, install, t)?;
    let cargo_in = |args: &[&str]| {
        let mut c = Command::new(cargo());
        c.current_dir(root).args(args);
        c
    };
    // the cheapest check first: every path the tracked files name is ours and exists
    t.run_here("paths", || paths::run(root))?;
    t.run("fmt", &mut cargo_in(&["fmt", "--all", "--", "--check"]))?;
    // not a workspace member, so `cargo fmt --all` does not see it
    let mut fmt_check_crate = Command::new("rustfmt");
    fmt_check_crate
        .current_dir(root)
        .args(["--edition", "2024", "--check", "xtask/nostd-check/src/main.rs"]);
    t.run("fmt (xtask/nostd-check)", &mut fmt_check_crate)?;
    // nor the fuzz crate (its own workspace)
    let mut fmt_fuzz = Command::new("rustfmt");
    fmt_fuzz
        .current_dir(root)
        .args(["--edition", "2024", "--check"])
        .args(fuzz::TARGETS.map(|t| format!("fuzz/fuzz_targets/{t}.rs")));
    t.run("fmt (fuzz)", &mut fmt_fuzz)?;
    t.run(
        "clippy",
        &mut cargo_in(&["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"]),
    )?;
    let (test_args, profile): (&[&str], &str) = match test_profile {
        TestProfile::Debug => (&["test", "--workspace"], "dev"),
        TestProfile::Release => (&["test", "--workspace", "--release"], "release"),
    };
    let profile_dir = job::profile_dir(profile);
    // `cargo test --workspace` builds the `twinarm` binary for the host's own
    // integration tests before any test runs; the cross-process tests use that
    // very binary instead of building a second variant of the host for themselves
    let target_dir = job::target_dir(root)?;
    let mut test = cargo_in(test_args);
    test.env("TWINARM_BIN", target_dir.join(profile_dir).join("twinarm"));
    // likewise `twinarm-rt`: the tests crate turns on rt-core's "runtime", so the workspace build makes it
    test.env("TWINARM_RT_BIN", target_dir.join(profile_dir).join("twinarm-rt"));
    t.run("test", &mut test)?;
    main_job(root, &target_dir.join(profile_dir), profile, t)?;
    model_cards(root, &target_dir.join(profile_dir).join("twinarm"), t)?;
    ui(root, &target_dir.join(profile_dir).join("twinarm"), t)?;
    // every decoder's fuzz target for a short smoke (`cargo xtask fuzz` runs them longer)
    fuzz::steps(root, fuzz::SMOKE_SECONDS, t)?;
    nostd::prove(root, t)
}

/// The shipped policies' model cards (`policies/*.md` but the README): each
/// card's held-out section equals what `twinarm policy card --check`
/// measures from the files beside it today (their sha256 checked first).
fn model_cards(root: &Path, twinarm: &Path, t: &mut Timings) -> Result<()> {
    let dir = root.join("policies");
    let mut cards: Vec<_> = std::fs::read_dir(&dir)
        .with_context(|| format!("model cards: cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md") && p.file_name().is_some_and(|n| n != "README.md"))
        .collect();
    cards.sort();
    if cards.is_empty() {
        bail!("model cards: none in {}", dir.display());
    }
    let mut check = Command::new(twinarm);
    check.current_dir(root).args(["policy", "card", "--check"]).args(&cards);
    t.run("model cards (policy card --check)", &mut check)
}

/// The README's main-job command, `cargo xtask run`, from a target directory
/// without `twinarm-rt` (`dir`, the tests' binaries, with `twinarm-rt`
/// deleted), in the tests' profile: it must build the missing binary (only
/// that: the tests built the rest with the same features) and run the job to
/// exit 0, printing the Fig. 9 table and the execution figures.
fn main_job(root: &Path, dir: &Path, profile: &str, t: &mut Timings) -> Result<()> {
    let rt = dir.join(format!("twinarm-rt{}", std::env::consts::EXE_SUFFIX));
    match std::fs::remove_file(&rt) {
        Ok(()) => println!("xtask: main job: deleted {} (the command must build it)", rt.display()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => bail!("main job: cannot delete {}: {e}", rt.display()),
    }
    let mut cmd = Command::new(cargo());
    cmd.current_dir(root)
        .args(["xtask", "run", "--profile", profile, "--as-tested", "--"])
        .args(["--method", "ik", "--groups", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    let shown = show(&cmd);
    let name = "main job (cargo xtask run)";
    println!("xtask: ==> {name}: {shown}");
    let start = Instant::now();
    let out = cmd
        .output()
        .with_context(|| format!("{name}: cannot start `{shown}`"))?;
    let took = start.elapsed();
    t.record(name, took);
    let stdout = String::from_utf8_lossy(&out.stdout);
    print!("{stdout}");
    let missing: Vec<&str> = [
        "| method | source |",
        "| IK (CCD) | twinarm, emulated cell |",
        "execution through twinarm-rt",
        "tasks done:",
        "faults: 0",
    ]
    .into_iter()
    .filter(|want| !stdout.contains(want))
    .collect();
    if !out.status.success() || !missing.is_empty() || !rt.is_file() {
        bail!(
            "step `{name}` FAILED ({} after {:.1} s): `{shown}`; output without {missing:?}; {} {}",
            out.status,
            took.as_secs_f64(),
            rt.display(),
            if rt.is_file() { "was built" } else { "was not built" }
        );
    }
    println!("xtask: <== {name}: ok in {:.1} s", took.as_secs_f64());
    Ok(())
}

/// The page (`ui/web`): npm packages from the committed lock, the Vite build
/// (which must equal the committed `ui/web/dist` that `twinarm` embeds), and
/// the browser tests in headless Chromium against the `twinarm` binary the
/// tests built.
fn ui(root: &Path, twinarm: &Path, t: &mut Timings) -> Result<()> {
    let web = root.join("ui/web");
    let npm = |args: &[&str]| {
        let mut c = Command::new("npm");
        c.current_dir(&web).args(args);
        c
    };
    t.run("ui: npm ci", &mut npm(&["ci", "--no-audit", "--no-fund"]))?;
    t.run("ui: build the page", &mut npm(&["run", "build"]))?;
    embedded_page_is_fresh(root)?;
    let mut browser = Command::new("node");
    browser.current_dir(root).arg("ui/tests/browser.mjs").arg(twinarm);
    t.run("ui: browser tests", &mut browser)
}

/// The fresh build in `ui/web/dist` equals the committed one (what `twinarm`
/// embeds): `git status` shows no change and no new file there.
fn embedded_page_is_fresh(root: &Path) -> Result<()> {
    let out = Command::new("git")
        .current_dir(root)
        .args(["status", "--porcelain", "--untracked-files=all", "--", "ui/web/dist"])
        .output()
        .context("ui: running `git status -- ui/web/dist`")?;
    if !out.status.success() {
        bail!(
            "ui: `git status -- ui/web/dist` failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let changes = String::from_utf8_lossy(&out.stdout);
    if !changes.trim().is_empty() {
        bail!(
            "ui: the embedded page (ui/web/dist, committed) differs from a fresh `npm run build`:\n{}\n\
             commit the fresh build: `git add -A ui/web/dist` (twinarm embeds it at build time)",
            changes.trim_end()
        );
    }
    println!("ui: the embedded page equals the fresh build");
    Ok(())
}
