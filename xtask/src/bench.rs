//! `cargo xtask bench`: rt-core's criterion benches and the CLI's IK bench.

use std::path::Path;
use std::process::Command;

use anyhow::Result;

use crate::cargo;
use crate::step::Timings;

/// Runs `cargo bench -p twinarm-rt-core` and `twinarm bench ik --samples N`.
pub(crate) fn run(root: &Path, samples: u32, criterion_args: &[String]) -> Result<()> {
    let mut t = Timings::default();
    let mut criterion = Command::new(cargo());
    // only the criterion targets: the lib and tests/ would run under libtest,
    // which refuses criterion's arguments
    criterion
        .current_dir(root)
        .args(["bench", "-p", "twinarm-rt-core", "--bench", "*"]);
    if !criterion_args.is_empty() {
        criterion.arg("--").args(criterion_args);
    }
    let result = t.run("criterion (rt-core)", &mut criterion).and_then(|()| {
        let mut cli = Command::new(cargo());
        cli.current_dir(root).args([
            "run",
            "--release",
            "-p",
            "twinarm-host",
            "--",
            "bench",
            "ik",
            "--samples",
        ]);
        cli.arg(samples.to_string());
        t.run("twinarm bench ik", &mut cli)
    });
    println!("xtask: step timings:\n{}", t.summary());
    result
}
