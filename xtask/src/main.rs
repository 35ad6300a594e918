//! twinarm developer tasks, run as `cargo xtask <task>` (the alias lives in
//! `.cargo/config.toml`; see matklad's cargo-xtask).
//!
//! - `cargo xtask run [-- ARGS]`: builds `twinarm` and `twinarm-rt` (release)
//!   and runs the main job, `twinarm run ARGS`, through the built core;
//!   `cargo xtask ui [-- ARGS]` likewise serves the operator page.
//! - `cargo xtask ci`: the paths check, the setup (every tool the steps need, installed where
//!   it can be), rustfmt check, clippy with `-D warnings`, the whole test
//!   suite, the main job from a target directory without `twinarm-rt`, the
//!   page, the fuzz smoke and the no_std proof, in that order, stopping at the
//!   first failure.
//! - `cargo xtask setup [--no-install]`: the setup step alone.
//! - `cargo xtask paths`: every path a tracked file names is in the repository
//!   and exists (file:line for each that is not).
//! - `cargo xtask fuzz [--seconds N]`: every fuzz target of `fuzz/` (nightly,
//!   cargo-fuzz) for N seconds each; `ci` runs it as a short smoke.
//! - `cargo xtask bench`: the criterion benches of rt-core, `twinarm bench ik` and `twinarm bench loop` (beside cyclictest).
//! - `cargo xtask train`: trains the shipped policies into `policies/`.
//! - `cargo xtask hil`: the emulators, the host and the core as separate
//!   processes, the standard groups end to end.
//! - `cargo xtask figures`: runs the commands of `docs/figures.md`'s rows and
//!   prints each output beside the stored values.

// A std-only tool: the core-over-std lints are for the no_std crates.
#![allow(clippy::std_instead_of_core, clippy::alloc_instead_of_core)]

mod bench;
mod ci;
mod figures;
mod fuzz;
mod hil;
mod job;
mod node_range;
mod nostd;
mod paths;
mod setup;
mod step;
mod train;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

/// twinarm developer tasks.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Debug, Subcommand)]
enum Task {
    /// The main job: build twinarm and twinarm-rt, then `twinarm run ARGS` through the built core.
    Run(LaunchArgs),
    /// The operator page: build twinarm and twinarm-rt, then `twinarm ui ARGS` through the built core.
    Ui(LaunchArgs),
    /// paths check, setup, fmt --check, clippy -D warnings, the tests, the main job, the page, fuzz smoke, no_std proof; fails fast.
    Ci {
        /// Profile the test suite is built with (dev, with the numeric crates optimised, builds fastest).
        #[arg(long, value_enum, default_value_t = TestProfile::Debug)]
        test_profile: TestProfile,
        /// Only check the tools the steps need; install nothing.
        #[arg(long)]
        no_install: bool,
    },
    /// Check the tools ci's steps need and install the missing ones where possible (the first step of ci).
    Setup {
        /// Only check and report; install nothing.
        #[arg(long)]
        no_install: bool,
    },
    /// Only the no_std proof (the last step of `ci`).
    Nostd,
    /// Only the paths check (the first step of `ci`): no tracked file names a path outside the
    /// repository, a Markdown link to no tracked file, or a docs or assets file that is not tracked.
    Paths,
    /// Every fuzz target (fuzz/, cargo-fuzz on nightly) for N seconds each, with executions per target.
    Fuzz {
        /// Seconds per target.
        #[arg(long, default_value_t = 60)]
        seconds: u64,
    },
    /// criterion benches of rt-core, then `twinarm bench ik` and `twinarm bench loop` (beside cyclictest).
    Bench {
        /// Samples for `twinarm bench ik`.
        #[arg(long, default_value_t = 10_000)]
        samples: u32,
        /// Extra arguments for the criterion harness (e.g. `-- --quick`).
        #[arg(last = true)]
        criterion_args: Vec<String>,
    },
    /// Hardware-in-the-loop simulation: emulators, host and core as separate processes, groups end to end.
    Hil {
        /// Standard groups to run.
        #[arg(long, default_value_t = 10)]
        groups: u32,
        /// Planning method (ik or adaptive).
        #[arg(long, default_value = "adaptive")]
        method: String,
    },
    /// Re-measure docs/figures.md: run its rows' commands, print the outputs beside the stored values.
    Figures {
        /// Only list the rows and what each runs.
        #[arg(long)]
        list: bool,
        /// Only these rows (1-based; repeat or comma-separate).
        #[arg(long, value_delimiter = ',')]
        row: Vec<usize>,
    },
    /// Train the shipped policies into policies/ (all curricula; adaptive, then rl).
    Train {
        /// Start modes to train.
        #[arg(long, value_delimiter = ',', default_value = "adaptive,rl")]
        start: Vec<String>,
        /// Steps per curriculum (default: extra.max_steps of assets/policy/ppo.toml).
        #[arg(long)]
        steps: Option<u64>,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

/// How `run` and `ui` build and start twinarm.
#[derive(Debug, clap::Args)]
struct LaunchArgs {
    /// Cargo profile the binaries are built with.
    #[arg(long, default_value = "release")]
    profile: String,
    /// Build the test targets too (the features `cargo test` resolves, so a target directory the tests built is reused).
    #[arg(long, hide = true)]
    as_tested: bool,
    /// Arguments for twinarm's command, after `--` (e.g. `-- --method ik --groups 2`).
    #[arg(last = true, value_name = "ARGS")]
    args: Vec<String>,
}

impl LaunchArgs {
    fn launch(self, job: job::Job) -> job::Launch {
        job::Launch {
            job,
            profile: self.profile,
            as_tested: self.as_tested,
            args: self.args,
        }
    }
}

/// Which cargo profile `cargo test` uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum TestProfile {
    /// `cargo test --workspace`
    Debug,
    /// `cargo test --workspace --release`
    Release,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let root = workspace_root();
    let result = match cli.task {
        Task::Run(a) => return exit_code(job::run(&root, &a.launch(job::Job::Run))),
        Task::Ui(a) => return exit_code(job::run(&root, &a.launch(job::Job::Ui))),
        Task::Ci {
            test_profile,
            no_install,
        } => ci::run(&root, test_profile, !no_install),
        Task::Setup { no_install } => setup::run(&root, !no_install),
        Task::Nostd => nostd::run(&root),
        Task::Paths => paths::run(&root),
        Task::Fuzz { seconds } => fuzz::run(&root, seconds),
        Task::Bench {
            samples,
            criterion_args,
        } => bench::run(&root, samples, &criterion_args),
        Task::Train { start, steps, seed } => train::run(&root, &start, steps, seed),
        Task::Hil { groups, method } => hil::run(&root, groups, &method),
        Task::Figures { list, row } => figures::run(&root, list, &row),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The job's exit code, or ours when it could not be started.
fn exit_code(r: anyhow::Result<ExitCode>) -> ExitCode {
    r.unwrap_or_else(|e| {
        eprintln!("xtask: error: {e:#}");
        ExitCode::FAILURE
    })
}

/// The workspace root: the parent of this crate's directory.
fn workspace_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().map_or_else(|| here.to_path_buf(), Path::to_path_buf)
}

/// The cargo that runs us (so `cargo +toolchain xtask` keeps its toolchain).
fn cargo() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| String::from("cargo"))
}

#[cfg(test)]
mod tests {
    use clap::Parser as _;

    use super::{Cli, Task};

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("cargo xtask").chain(args.iter().copied()))
    }

    #[test]
    fn run_takes_twinarms_arguments_after_the_double_dash_and_builds_release_by_default() {
        let Task::Run(a) = parse(&["run", "--", "--method", "ik", "--groups", "1"]).unwrap().task else {
            panic!("not run")
        };
        assert_eq!(a.profile, "release");
        assert!(!a.as_tested);
        assert_eq!(a.args, ["--method", "ik", "--groups", "1"]);
        let Task::Ui(a) = parse(&["ui", "--profile", "dev", "--as-tested"]).unwrap().task else {
            panic!("not ui")
        };
        assert_eq!((a.profile.as_str(), a.as_tested, a.args.len()), ("dev", true, 0));
    }

    #[test]
    fn a_twinarm_option_without_the_double_dash_is_an_error_that_shows_it() {
        let e = parse(&["run", "--method", "ik"]).unwrap_err().to_string();
        assert!(e.contains("--method") && e.contains("-- --method"), "{e}");
    }

    #[test]
    fn ci_and_setup_take_no_install() {
        assert!(matches!(
            parse(&["ci", "--no-install"]).unwrap().task,
            Task::Ci { no_install: true, .. }
        ));
        assert!(matches!(
            parse(&["setup"]).unwrap().task,
            Task::Setup { no_install: false }
        ));
    }
}
