//! Running one named step: print it, time it, and say clearly when it failed.

use std::fmt::Write as _;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

/// Timings of the steps run so far.
#[derive(Debug, Default)]
pub(crate) struct Timings {
    steps: Vec<(String, Duration)>,
}

impl Timings {
    /// Runs `cmd` as the step `name`; an error names the step and the command.
    pub(crate) fn run(&mut self, name: &str, cmd: &mut Command) -> Result<()> {
        let shown = show(cmd);
        println!("xtask: ==> {name}: {shown}");
        let start = Instant::now();
        let status = cmd
            .status()
            .with_context(|| format!("step `{name}`: could not start `{shown}`"))?;
        let took = start.elapsed();
        self.record(name, took);
        if !status.success() {
            let code = status
                .code()
                .map_or_else(|| String::from("a signal"), |c| format!("exit code {c}"));
            bail!(
                "step `{name}` FAILED ({code} after {:.1} s): `{shown}`",
                took.as_secs_f64()
            );
        }
        println!("xtask: <== {name}: ok in {:.1} s", took.as_secs_f64());
        Ok(())
    }

    /// Runs `f` in this process as the step `name`; an error names the step.
    pub(crate) fn run_here(&mut self, name: &str, f: impl FnOnce() -> Result<()>) -> Result<()> {
        println!("xtask: ==> {name} (in xtask)");
        let start = Instant::now();
        let result = f();
        let took = start.elapsed();
        self.record(name, took);
        result.with_context(|| format!("step `{name}` FAILED after {:.1} s", took.as_secs_f64()))?;
        println!("xtask: <== {name}: ok in {:.1} s", took.as_secs_f64());
        Ok(())
    }

    /// Records a step timed by the caller.
    pub(crate) fn record(&mut self, name: &str, took: Duration) {
        self.steps.push((name.to_owned(), took));
    }

    /// A table of step timings and their total.
    pub(crate) fn summary(&self) -> String {
        let mut out = String::new();
        let mut total = Duration::ZERO;
        for (name, took) in &self.steps {
            total += *took;
            let _ = writeln!(out, "  {name:<44} {:>8.1} s", took.as_secs_f64());
        }
        let _ = write!(out, "  {:<44} {:>8.1} s", "total", total.as_secs_f64());
        out
    }
}

/// The command line as a user would type it, with the env vars we set.
pub(crate) fn show(cmd: &Command) -> String {
    let mut s = String::new();
    for (k, v) in cmd.get_envs() {
        if let Some(v) = v {
            let _ = write!(s, "{}={} ", k.to_string_lossy(), v.to_string_lossy());
        }
    }
    s.push_str(&cmd.get_program().to_string_lossy());
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}
