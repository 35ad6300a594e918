//! `cargo xtask train`: trains the shipped policies into `policies/`: the
//! three curricula chained for the adaptive start, then for the rl start
//! (release build of `twinarm train`, the settings of
//! `assets/policy/train.toml`, 2 threads: a run is deterministic for a seed
//! and a thread count), and draws the Fig. 6 plot there.
//! Earlier files of a start mode are moved to `policies/previous/` first,
//! so nothing already saved is lost.

use std::path::Path;
use std::process::Command;

use anyhow::{Context, Result};

use crate::cargo;
use crate::step::Timings;

/// The stems of one start mode's files.
const CURRICULA: [&str; 3] = ["approach", "grab", "place"];

fn move_old(root: &Path, start: &str) -> Result<()> {
    let dir = root.join("policies");
    let previous = dir.join("previous");
    for c in CURRICULA {
        for ext in ["onnx", "int8.onnx", "md", "csv", "ckpt.json"] {
            let f = dir.join(format!("{start}_{c}.{ext}"));
            if f.exists() {
                std::fs::create_dir_all(&previous).with_context(|| format!("creating {}", previous.display()))?;
                let to = previous.join(format!("{start}_{c}.{ext}"));
                std::fs::rename(&f, &to).with_context(|| format!("moving {} to {}", f.display(), to.display()))?;
            }
        }
    }
    Ok(())
}

/// Trains `starts` (both by default) with `steps` per curriculum (the config's default if `None`).
pub(crate) fn run(root: &Path, starts: &[String], steps: Option<u64>, seed: u64) -> Result<()> {
    let mut t = Timings::default();
    for start in starts {
        move_old(root, start)?;
        let mut cmd = Command::new(cargo());
        cmd.current_dir(root).args([
            "run",
            "--release",
            "-p",
            "twinarm-host",
            "--",
            "train",
            "--start",
            start,
            "--curriculum",
            "all",
            "--out",
            "policies",
            "--ppo-config",
            "assets/policy/train.toml",
            "--threads",
            "2",
            "--seed",
        ]);
        cmd.arg(seed.to_string());
        if let Some(s) = steps {
            cmd.args(["--steps", &s.to_string()]);
        }
        t.run(&format!("twinarm train --start {start}"), &mut cmd)?;
    }
    println!("xtask: step timings:\n{}", t.summary());
    Ok(())
}
