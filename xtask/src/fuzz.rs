//! `cargo xtask fuzz [--seconds N]`: builds the `fuzz/` crate with cargo-fuzz
//! on the nightly toolchain and runs every target for N seconds, each with a
//! 512 MiB RSS limit and a 10 s per-input timeout (a hang or a blow-up is a
//! crash), seeded from the shipped files. Reports executions per target;
//! `cargo xtask ci` runs it as a short smoke. See docs/fuzzing.md.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::step::{Timings, show};

/// Every fuzz target, one per decoder (`fuzz/fuzz_targets/NAME.rs`).
pub(crate) const TARGETS: [&str; 11] = [
    "ipc",
    "cyclictest",
    "jaka_json",
    "jaka_stream",
    "modbus",
    "scene_json",
    "settings_toml",
    "recording",
    "onnx_import",
    "png_input",
    "ui_request",
];

/// Codegen units per crate, for the build and every run (which would
/// rebuild on another value): cargo-fuzz's default, 1, compiles each large
/// crate (the host, tract) on one core; 16 lets LLVM use both, at some cost
/// to executions per second.
const CODEGEN: [&str; 2] = ["--codegen-units", "16"];

/// Seconds per target in `cargo xtask ci`'s smoke.
pub(crate) const SMOKE_SECONDS: u64 = 20;

/// The nightly cargo, through rustup.
pub(crate) fn nightly_cargo() -> Command {
    let mut c = Command::new("rustup");
    c.args(["run", "nightly", "cargo"]);
    c
}

/// Builds every target, then runs each for `seconds`; fails on the first crash.
pub(crate) fn run(root: &Path, seconds: u64) -> Result<()> {
    let mut t = Timings::default();
    let result = steps(root, seconds, &mut t);
    println!("xtask: step timings:\n{}", t.summary());
    result
}

/// The fuzz steps into `t`: the build, then one run per target.
pub(crate) fn steps(root: &Path, seconds: u64, t: &mut Timings) -> Result<()> {
    let fuzz = root.join("fuzz");
    // no sanitizer: the targets are safe Rust; libFuzzer's coverage, RSS limit and timeouts stay
    t.run(
        "fuzz: build",
        nightly_cargo()
            .current_dir(&fuzz)
            .args(["fuzz", "build", "--sanitizer", "none"])
            .args(CODEGEN),
    )?;
    let logs = fuzz.join("target").join("logs");
    fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let mut table = String::new();
    let mut total: u64 = 0;
    for target in TARGETS {
        let corpus = fuzz.join("corpus").join(target);
        seed(root, target, &corpus)?;
        let log = logs.join(format!("{target}.log"));
        let mut cmd = nightly_cargo();
        cmd.current_dir(&fuzz)
            .args(["fuzz", "run", "--sanitizer", "none", target])
            .args(CODEGEN)
            .arg(&corpus)
            .arg("--")
            .arg(format!("-max_total_time={seconds}"))
            .args(["-rss_limit_mb=512", "-malloc_limit_mb=512", "-timeout=10"])
            .arg(format!("-max_len={}", max_len(target)))
            .args(["-print_final_stats=1", "-close_fd_mask=1"])
            .stdout(Stdio::null())
            .stderr(fs::File::create(&log).with_context(|| format!("cannot create {}", log.display()))?);
        let shown = show(&cmd);
        println!(
            "xtask: ==> fuzz {target} for {seconds} s: {shown} (log: {})",
            log.display()
        );
        let start = Instant::now();
        let status = cmd.status().with_context(|| format!("cannot start `{shown}`"))?;
        let took = start.elapsed();
        t.record(&format!("fuzz: {target}"), took);
        let text = fs::read_to_string(&log).unwrap_or_default();
        let execs = stat(&text, "stat::number_of_executed_units:");
        if !status.success() {
            let tail: Vec<&str> = text.lines().rev().take(30).collect();
            let tail: Vec<&str> = tail.into_iter().rev().collect();
            bail!(
                "fuzz target `{target}` FAILED after {:.1} s ({} executions); the input is in fuzz/artifacts/{target}/; log {}:\n{}",
                took.as_secs_f64(),
                execs.map_or_else(|| "?".to_string(), |e| e.to_string()),
                log.display(),
                tail.join("\n")
            );
        }
        let execs = execs.unwrap_or(0);
        total += execs;
        let _ = writeln!(
            table,
            "  {target:<16} {execs:>12} executions in {:>6.1} s, 0 crashes",
            took.as_secs_f64()
        );
        println!("xtask: <== fuzz {target}: {execs} executions, no crash");
    }
    println!(
        "xtask: fuzz results ({seconds} s per target):\n{table}  {:<16} {total:>12} executions",
        "total"
    );
    Ok(())
}

/// Longest input per target: a shipped policy file is about 100 KiB.
fn max_len(target: &str) -> usize {
    match target {
        "onnx_import" => 160 * 1024,
        "png_input" | "recording" => 128 * 1024,
        _ => 16 * 1024,
    }
}

/// The value of a libFuzzer final-stats line.
fn stat(log: &str, key: &str) -> Option<u64> {
    log.lines()
        .rev()
        .find_map(|l| l.strip_prefix(key).and_then(|v| v.trim().parse().ok()))
}

/// Puts the shipped files a target reads into its corpus (once: the corpus keeps growing).
fn seed(root: &Path, target: &str, corpus: &Path) -> Result<()> {
    fs::create_dir_all(corpus).with_context(|| format!("cannot create {}", corpus.display()))?;
    let files: Vec<(u8, PathBuf)> = match target {
        "settings_toml" => [
            (0, "assets/robot/jaka_zu3.toml"),
            (1, "assets/cell/paper.toml"),
            (2, "assets/policy/rewards.toml"),
            (3, "assets/policy/ppo.toml"),
            (4, "assets/cameras/front.toml"),
            (5, "assets/cameras/markers.toml"),
        ]
        .into_iter()
        .map(|(b, p)| (b, root.join(p)))
        .collect(),
        "onnx_import" => ["policies/adaptive_grab.onnx", "policies/adaptive_grab.int8.onnx"]
            .into_iter()
            .map(|p| (u8::MAX, root.join(p)))
            .collect(),
        _ => Vec::new(),
    };
    for (prefix, path) in files {
        let name = path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let to = corpus.join(format!("seed-{name}"));
        if to.exists() {
            continue;
        }
        let mut bytes = Vec::new();
        if prefix != u8::MAX {
            bytes.push(prefix);
        }
        bytes.extend(fs::read(&path).with_context(|| format!("seed {}", path.display()))?);
        fs::write(&to, bytes).with_context(|| format!("cannot write {}", to.display()))?;
    }
    Ok(())
}
