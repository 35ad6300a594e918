//! `cargo xtask bench`: rt-core's criterion benches, the CLI's IK bench, and
//! the 1 kHz loop's wake-up lateness beside cyclictest's (`twinarm bench
//! loop`, which needs rt-tests: `cargo xtask setup` installs it).

use std::path::Path;
use std::process::Command;

use anyhow::Result;

use crate::cargo;
use crate::step::Timings;

/// Runs `cargo bench -p twinarm-rt-core`, `twinarm bench ik --samples N`
/// and `twinarm bench loop`.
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
        t.run("twinarm bench ik", &mut cli)?;
        // both binaries of the release build (the loop runs twinarm-rt)
        let mut build = Command::new(cargo());
        build
            .current_dir(root)
            .args(["build", "--release", "--workspace", "--bins"]);
        t.run("build twinarm-rt", &mut build)?;
        let mut lateness = Command::new(cargo());
        lateness.current_dir(root).args([
            "run",
            "--release",
            "-p",
            "twinarm-host",
            "--",
            "bench",
            "loop",
            "--steps",
            "10000",
            "--pairs",
            "3",
        ]);
        t.run("twinarm bench loop (beside cyclictest)", &mut lateness)
    });
    println!("xtask: step timings:\n{}", t.summary());
    result
}
