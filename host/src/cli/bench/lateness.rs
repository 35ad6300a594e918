//! `twinarm bench loop`: the wake-up lateness of `twinarm-rt`'s 1 kHz loop
//! beside cyclictest's (Debian's rt-tests) on the same machine in the same
//! run. Both sleep to absolute CLOCK_MONOTONIC deadlines at SCHED_FIFO 80
//! with memory locked and the CPUs' wake-up latency held at 0; the runs
//! alternate (cyclictest first in odd pairs, `twinarm-rt` first in even
//! ones) so a change of the machine's load falls on both. `twinarm-rt` runs
//! the bench plan, answered by this process as in `bench ipc`'s jitter run.
//! What it measures: how much later than the scheduler's own best (what
//! cyclictest gets) the core's loop wakes, the ratio of the two p99s.

use std::path::PathBuf;

use serde::Serialize;
use twinarm_shared::RobotModel;

use super::ipc::{bench_task, jitter_run};
use crate::cli::{CmdError, Output};
use crate::cyclictest;
use crate::input::InputError;
use crate::run::locate;

/// cyclictest's priority: `twinarm-rt`'s.
const PRIORITY: u8 = 80;

/// Arguments of `twinarm bench loop`.
#[derive(Debug, clap::Args)]
pub(crate) struct BenchLoopArgs {
    /// Wake-ups of each run (1 ms apart)
    #[arg(long, value_name = "N", default_value_t = 10_000,
          value_parser = clap::value_parser!(u64).range(100..=10_000_000))]
    steps: u64,
    /// Pairs of runs (one cyclictest, one twinarm-rt each)
    #[arg(long, value_name = "N", default_value_t = 3,
          value_parser = clap::value_parser!(u64).range(1..=50))]
    pairs: u64,
    /// The twinarm-rt binary (default: TWINARM_RT_BIN, else beside this executable)
    #[arg(long, value_name = "PATH")]
    rt_bin: Option<PathBuf>,
}

/// One run's lateness, microseconds (1 us bins, upper edges).
#[derive(Debug, Serialize)]
struct Lateness {
    wake_ups: u64,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
}

#[derive(Debug, Serialize)]
struct Pair {
    cyclictest: Lateness,
    twinarm_rt: Lateness,
    /// twinarm-rt's p99 over cyclictest's.
    p99_ratio: f64,
}

#[derive(Debug, Serialize)]
struct BenchLoopJson {
    what: &'static str,
    period_us: u32,
    priority: u8,
    pairs: Vec<Pair>,
    /// Medians over the pairs.
    cyclictest_p99_us: f64,
    twinarm_rt_p99_us: f64,
    p99_ratio: f64,
    twinarm_rt_overruns: u64,
}

/// The median (the mean of the middle two of an even count).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v.get(n / 2).copied().unwrap_or(f64::NAN),
        n => (v.get(n / 2 - 1).copied().unwrap_or(f64::NAN) + v.get(n / 2).copied().unwrap_or(f64::NAN)) / 2.0,
    }
}

/// Runs `twinarm bench loop`.
pub(crate) fn run(args: &BenchLoopArgs, model: &RobotModel) -> Result<Output, CmdError> {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let bin = locate(args.rt_bin.as_deref()).map_err(|e| InputError::new("--rt-bin", e.to_string()))?;
    if cyclictest::binary().is_none() {
        return Err(CmdError::Link(
            "cyclictest is not on PATH: install Debian's rt-tests (`cargo xtask setup` does) to compare against it"
                .into(),
        ));
    }
    let task = bench_task(model)?;
    eprintln!(
        "twinarm: {}",
        crate::run::thread_priority::make_this_thread_realtime(
            "bench thread",
            crate::run::thread_priority::RELAY_PRIORITY
        )
    );
    let cyclic = || -> Result<Lateness, CmdError> {
        let h = cyclictest::run(PRIORITY, 1_000, args.steps).map_err(|e| CmdError::Link(e.to_string()))?;
        Ok(Lateness {
            wake_ups: h.count(),
            p50_us: h.quantile_us(0.5) as f64,
            p99_us: h.quantile_us(0.99) as f64,
            max_us: h.max_us() as f64,
        })
    };
    let mut overruns = 0;
    let mut ours = || -> Result<Lateness, CmdError> {
        let r = jitter_run(&bin, &task, args.steps)?;
        overruns += r.overruns;
        Ok(Lateness {
            wake_ups: r.steps,
            p50_us: r.jitter_p50_us,
            p99_us: r.jitter_p99_us,
            max_us: r.jitter_max_us,
        })
    };
    let mut pairs = Vec::new();
    for i in 0..args.pairs {
        let (cyclictest, twinarm_rt) = if i % 2 == 0 {
            let c = cyclic()?;
            (c, ours()?)
        } else {
            let t = ours()?;
            (cyclic()?, t)
        };
        eprintln!(
            "twinarm: pair {} of {}: p99 cyclictest {} us, twinarm-rt {} us",
            i + 1,
            args.pairs,
            cyclictest.p99_us,
            twinarm_rt.p99_us
        );
        pairs.push(Pair {
            p99_ratio: super::two_decimals(twinarm_rt.p99_us / cyclictest.p99_us.max(1.0)),
            cyclictest,
            twinarm_rt,
        });
    }
    let c99 = median(pairs.iter().map(|p| p.cyclictest.p99_us).collect());
    let t99 = median(pairs.iter().map(|p| p.twinarm_rt.p99_us).collect());
    Output::json(
        &BenchLoopJson {
            what: "wake-up lateness at 1 kHz (SCHED_FIFO 80, memory locked), cyclictest and twinarm-rt's loop alternating; p99 ratio = twinarm-rt over cyclictest",
            period_us: 1_000,
            priority: PRIORITY,
            p99_ratio: super::two_decimals(median(pairs.iter().map(|p| p.p99_ratio).collect())),
            pairs,
            cyclictest_p99_us: c99,
            twinarm_rt_p99_us: t99,
            twinarm_rt_overruns: overruns,
        },
        0,
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_the_middle_two() {
        assert_eq!(super::median(vec![82.0, 47.0]), 64.5);
        assert_eq!(super::median(vec![3.0, 1.0, 2.0]), 2.0);
        assert!(super::median(Vec::new()).is_nan());
    }
}
