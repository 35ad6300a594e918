//! cyclictest (Debian's rt-tests), the independent measure of what this
//! machine's scheduler gives a real-time thread: it sleeps to absolute
//! deadlines at SCHED_FIFO and records how late each wake-up was, as
//! `twinarm-rt`'s loop does. The benches and the stress test run it beside
//! or between twinarm's own loops and compare (`twinarm bench loop`).
//!
//! [`Histogram::parse`] reads its `-q -h N` output: one line per microsecond
//! bin (`BIN COUNT...`, a count per thread), then `# Histogram Overflows:`
//! and `# Max Latencies:` (a number per thread) among its summary lines.
//! One thread ([`start`], [`run`]: the loop compared with `twinarm-rt`'s), or
//! one per CPU ([`start_per_cpu`]: the stalls any thread of a process spread
//! over the CPUs can meet), whose histograms are summed.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

/// Bins asked of cyclictest, microseconds: 20 ms, beyond the longest stall
/// seen on a busy VM; later wake-ups are counted as overflows.
pub const HISTOGRAM_US: u32 = 20_000;
/// Most bins a histogram may have (a longer one is refused, not allocated).
const MAX_BINS: usize = 1_000_000;
/// Most threads (histogram columns) read.
const MAX_THREADS: usize = 256;
/// Most bytes of cyclictest output read.
const MAX_OUTPUT_BYTES: u64 = 16 << 20;

/// A cyclictest histogram of wake-up lateness in one-microsecond bins.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Histogram {
    /// `counts[i]`: wake-ups between `i` and `i + 1` microseconds late.
    counts: Vec<u64>,
    /// Wake-ups later than the histogram's range.
    overflows: u64,
    /// The latest wake-up, microseconds.
    max_us: u64,
}

/// What went wrong with cyclictest or its output.
#[derive(Debug, thiserror::Error)]
pub enum CyclictestError {
    /// It could not be started or waited for.
    #[error("cyclictest: cannot run {0}: {1} (install Debian's rt-tests; `cargo xtask setup` does)")]
    Start(String, std::io::Error),
    /// It ended with an error (e.g. SCHED_FIFO refused).
    #[error("cyclictest ended with {status}: {stderr}")]
    Failed {
        /// Its exit status.
        status: String,
        /// The end of what it wrote to stderr.
        stderr: String,
    },
    /// Its output is not what `-q -h N` prints.
    #[error("cyclictest output, line {line}: {problem}")]
    Output {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        problem: String,
    },
}

fn output_error(line: usize, problem: impl Into<String>) -> CyclictestError {
    CyclictestError::Output {
        line,
        problem: problem.into(),
    }
}

impl Histogram {
    /// Reads the output of `cyclictest -q -h N`, the threads' counts summed.
    pub fn parse(text: &str) -> Result<Self, CyclictestError> {
        let mut counts: Vec<u64> = Vec::new();
        let mut overflows = None;
        let mut max_us = None;
        let mut threads: Option<usize> = None;
        for (i, line) in text.lines().enumerate() {
            let n = i + 1;
            let line = line.trim();
            if let Some(rest) = line.strip_prefix('#') {
                // one number per thread
                let numbers = |field: &str| -> Result<Option<Vec<u64>>, CyclictestError> {
                    let Some(v) = rest.trim().strip_prefix(field) else {
                        return Ok(None);
                    };
                    let v: Vec<u64> = v
                        .split_whitespace()
                        .take(MAX_THREADS + 1)
                        .map(str::parse)
                        .collect::<Result<_, _>>()
                        .map_err(|_| output_error(n, format!("{field} not a number: {line:?}")))?;
                    if v.is_empty() || v.len() > MAX_THREADS {
                        return Err(output_error(n, format!("{field} with {} numbers: {line:?}", v.len())));
                    }
                    Ok(Some(v))
                };
                if let Some(v) = numbers("Histogram Overflows:")? {
                    overflows = Some(v.iter().fold(0_u64, |a, &c| a.saturating_add(c)));
                }
                if let Some(v) = numbers("Max Latencies:")? {
                    max_us = v.iter().copied().max();
                }
                continue;
            }
            if line.is_empty() {
                continue;
            }
            let mut parts = line.split_whitespace();
            let bin: usize = parts
                .next()
                .unwrap_or_default()
                .parse()
                .map_err(|_| output_error(n, format!("bin not a number: {line:?}")))?;
            let mut count = 0_u64;
            let mut columns = 0_usize;
            for c in parts {
                columns += 1;
                if columns > MAX_THREADS {
                    return Err(output_error(n, format!("more than {MAX_THREADS} threads: {line:?}")));
                }
                let c: u64 = c
                    .parse()
                    .map_err(|_| output_error(n, format!("count not a number: {line:?}")))?;
                count = count.saturating_add(c);
            }
            match (columns, threads) {
                (0, _) => return Err(output_error(n, format!("not `BIN COUNT...`: {line:?}"))),
                (c, None) => threads = Some(c),
                (c, Some(t)) if c != t => {
                    return Err(output_error(n, format!("{c} counts where the lines before had {t}")));
                }
                _ => {}
            }
            if bin != counts.len() {
                return Err(output_error(n, format!("bin {bin} where bin {} was due", counts.len())));
            }
            if bin >= MAX_BINS {
                return Err(output_error(n, format!("more than {MAX_BINS} bins")));
            }
            counts.push(count);
        }
        let overflows = overflows.ok_or_else(|| output_error(0, "no `# Histogram Overflows:` line (was -h given?)"))?;
        let max_us = max_us.ok_or_else(|| output_error(0, "no `# Max Latencies:` line"))?;
        if counts.is_empty() {
            return Err(output_error(0, "no histogram bins"));
        }
        Ok(Self {
            counts,
            overflows,
            max_us,
        })
    }

    /// Wake-ups recorded.
    pub fn count(&self) -> u64 {
        self.counts.iter().fold(self.overflows, |a, &c| a.saturating_add(c))
    }

    /// The latest wake-up, microseconds.
    pub fn max_us(&self) -> u64 {
        self.max_us
    }

    /// The `q` quantile of the lateness, microseconds, as the upper edge of
    /// its bin (as `twinarm-rt` reports its own); the max when it falls
    /// among the overflows.
    pub fn quantile_us(&self, q: f64) -> u64 {
        let total = self.count();
        if total == 0 {
            return 0;
        }
        let want = ((total as f64) * q.clamp(0.0, 1.0)).ceil().max(1.0) as u64;
        let mut seen = 0_u64;
        for (i, &c) in self.counts.iter().enumerate() {
            seen = seen.saturating_add(c);
            if seen >= want {
                return i as u64 + 1;
            }
        }
        self.max_us
    }

    /// Wake-ups at least `us` microseconds late (bins from `us` on, and the
    /// overflows).
    pub fn at_least_us(&self, us: u64) -> u64 {
        let from = usize::try_from(us).unwrap_or(usize::MAX);
        self.counts
            .iter()
            .skip(from)
            .fold(self.overflows, |a, &c| a.saturating_add(c))
    }
}

impl Histogram {
    /// The cycles of `period_us` that the wake-ups at least one period late
    /// span, each with one more after it: a thread of that period held off
    /// as long as such a wake-up could miss `ceil(lateness / period)`
    /// cycles, and a stream with a one-cycle reserve needs one more cycle to
    /// fill it again after the gap. Overflows (past the bins) count at the max.
    pub fn stall_cycles(&self, period_us: u64) -> u64 {
        let p = period_us.max(1);
        let from = usize::try_from(p).unwrap_or(usize::MAX);
        let binned = self.counts.iter().enumerate().skip(from).fold(0_u64, |a, (i, &c)| {
            // a wake-up in bin i is between i and i + 1 us late
            a.saturating_add(c.saturating_mul((i as u64 + 1).div_ceil(p) + 1))
        });
        if self.max_us < p {
            return binned;
        }
        binned.saturating_add(self.overflows.saturating_mul(self.max_us.div_ceil(p) + 1))
    }
}

/// The cyclictest binary: on PATH (`/usr/bin/cyclictest` from rt-tests).
pub fn binary() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("cyclictest"))
        .find(|p| p.is_file())
}

/// The arguments of one cyclictest run: memory locked, one thread at
/// SCHED_FIFO `priority`, waking every `interval_us` for `loops` wake-ups
/// (0: until stopped), a histogram of [`HISTOGRAM_US`] bins.
fn args(priority: u8, interval_us: u32, loops: u64) -> Vec<String> {
    vec![
        "-m".into(),
        "-p".into(),
        priority.to_string(),
        "-i".into(),
        interval_us.to_string(),
        "-l".into(),
        loops.to_string(),
        "-q".into(),
        "-h".into(),
        HISTOGRAM_US.to_string(),
    ]
}

/// A cyclictest run in the background, until [`Running::stop`].
pub struct Running {
    child: Child,
    shown: String,
}

/// Spawns cyclictest with `args`, its output piped; with its command line for messages.
fn spawn(args: &[String]) -> Result<(Child, String), CyclictestError> {
    let bin = binary().ok_or_else(|| {
        CyclictestError::Start(
            "cyclictest".into(),
            std::io::Error::new(std::io::ErrorKind::NotFound, "not on PATH"),
        )
    })?;
    let shown = format!("{} {}", bin.display(), args.join(" "));
    let child = Command::new(&bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| CyclictestError::Start(shown.clone(), e))?;
    Ok((child, shown))
}

/// Starts cyclictest waking every `interval_us` at SCHED_FIFO `priority`
/// until stopped.
pub fn start(priority: u8, interval_us: u32) -> Result<Running, CyclictestError> {
    let (child, shown) = spawn(&args(priority, interval_us, 0))?;
    Ok(Running { child, shown })
}

/// As [`start`], with one thread on each CPU (`-S`): the histogram then
/// holds every CPU's wake-ups, so a stall on any CPU is in it.
pub fn start_per_cpu(priority: u8, interval_us: u32) -> Result<Running, CyclictestError> {
    let mut a = args(priority, interval_us, 0);
    a.push("-S".into());
    let (child, shown) = spawn(&a)?;
    Ok(Running { child, shown })
}

impl Running {
    /// Stops it (SIGINT: it prints its histogram and ends) and reads the histogram.
    pub fn stop(mut self) -> Result<Histogram, CyclictestError> {
        if let Ok(pid) = libc::pid_t::try_from(self.child.id()) {
            // SAFETY: kill has no memory-safety preconditions; the pid is our child's.
            unsafe { libc::kill(pid, libc::SIGINT) };
        }
        finish(&mut self.child, &self.shown)
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Runs cyclictest for `loops` wake-ups every `interval_us` at SCHED_FIFO
/// `priority` and reads its histogram.
pub fn run(priority: u8, interval_us: u32, loops: u64) -> Result<Histogram, CyclictestError> {
    let (mut child, shown) = spawn(&args(priority, interval_us, loops.max(1)))?;
    finish(&mut child, &shown)
}

fn finish(child: &mut Child, shown: &str) -> Result<Histogram, CyclictestError> {
    let mut out = Vec::new();
    let mut err = Vec::new();
    let read = child
        .stdout
        .take()
        .map(|s| s.take(MAX_OUTPUT_BYTES).read_to_end(&mut out));
    if let Some(e) = child.stderr.take() {
        let _ = e.take(64 * 1024).read_to_end(&mut err);
    }
    let status = child.wait().map_err(|e| CyclictestError::Start(shown.to_owned(), e))?;
    if let Some(Err(e)) = read {
        return Err(CyclictestError::Start(shown.to_owned(), e));
    }
    let stderr = String::from_utf8_lossy(&err);
    // SIGINT ends it with status 0 after the histogram; anything else is its error
    if !status.success() {
        let tail: String = stderr.lines().rev().take(3).collect::<Vec<_>>().join(" / ");
        return Err(CyclictestError::Failed {
            status: status.to_string(),
            stderr: tail,
        });
    }
    Histogram::parse(&String::from_utf8_lossy(&out))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use proptest::prelude::*;

    use super::*;

    const SAMPLE: &str = "# /dev/cpu_dma_latency set to 0us\n\
        000000 000000\n000001 000003\n000002 000005\n000003 000002\n\
        # Histogram\n# Total: 000000010\n# Min Latencies: 00001\n# Avg Latencies: 00002\n\
        # Max Latencies: 00077\n# Histogram Overflows: 00002\n# Histogram Overflow at cycle number:\n\
        # Thread 0: 00065 00213\n";

    #[test]
    fn the_histogram_its_overflows_and_max_are_read() {
        let h = Histogram::parse(SAMPLE).unwrap();
        assert_eq!(h.count(), 12);
        assert_eq!(h.max_us(), 77);
        // 6 of 12 are within bin 1 (upper edge 2 us)
        assert_eq!(h.quantile_us(0.5), 3);
        assert_eq!(h.quantile_us(0.25), 2);
        // the top two are overflows: the max
        assert_eq!(h.quantile_us(0.99), 77);
        assert_eq!(h.at_least_us(2), 9);
        assert_eq!(h.at_least_us(1_000_000), 2);
        // period 2 us: bin 2 (2-3 us: 2 cycles, +1) x 5, bin 3 (2 cycles, +1) x 2,
        // the 2 overflows at 77 us (39 cycles, +1)
        assert_eq!(h.stall_cycles(2), 5 * 3 + 2 * 3 + 2 * 40);
        assert_eq!(h.stall_cycles(1_000_000), 0);
    }

    #[test]
    fn output_without_its_summary_or_with_a_gap_in_the_bins_is_refused_naming_the_line() {
        let e = Histogram::parse("000000 000001\n").unwrap_err().to_string();
        assert!(e.contains("Histogram Overflows"), "{e}");
        let e = Histogram::parse("000000 000001\n000002 000001\n# Histogram Overflows: 0\n# Max Latencies: 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("bin 2 where bin 1"), "{e}");
        let e = Histogram::parse("000000 000001 000002\n000001 000001\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 2") && e.contains("1 counts where the lines before had 2"),
            "{e}"
        );
        let e = Histogram::parse("000000\n").unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("BIN COUNT"), "{e}");
    }

    #[test]
    fn one_thread_per_cpu_is_summed_and_the_latest_of_them_is_the_max() {
        // `cyclictest -S` on two CPUs, as it prints it (a tab between the threads' counts)
        let text = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n\
            000000 000000\t000000\n000001 000002\t000001\n000002 000000\t000004\n\
            # Total: 000000003 000000005\n# Max Latencies: 00094 00369\n\
            # Histogram Overflows: 00001 00000\n# Histogram Overflow at cycle number:\n\
            # Thread 0: 00007 # 00000 others\n# Thread 1:\n";
        let h = Histogram::parse(text).unwrap();
        assert_eq!(h.count(), 2 + 1 + 4 + 1);
        assert_eq!(h.max_us(), 369);
        assert_eq!(h.at_least_us(2), 4 + 1);
    }

    proptest! {
        /// Against a simple reference: the quantile is the smallest upper
        /// edge with at least that share of the wake-ups at or below it.
        #[test]
        fn the_quantile_agrees_with_sorting_every_wake_up(counts in proptest::collection::vec(0_u64..20, 1..60), q in 0.01_f64..1.0) {
            let mut text: String = counts.iter().enumerate().map(|(i, c)| format!("{i:06} {c:06}\n")).collect();
            text.push_str("# Max Latencies: 00999\n# Histogram Overflows: 00000\n");
            let h = Histogram::parse(&text).unwrap();
            let mut all: Vec<u64> = counts.iter().enumerate().flat_map(|(i, &c)| core::iter::repeat_n(i as u64 + 1, c as usize)).collect();
            all.sort_unstable();
            let want = if all.is_empty() { 0 } else { all[(((all.len() as f64) * q).ceil() as usize).max(1) - 1] };
            prop_assert_eq!(h.quantile_us(q), want);
        }

        #[test]
        fn any_text_is_read_or_refused_without_a_panic(text in "\\PC{0,300}") {
            let _ = Histogram::parse(&text);
        }
    }
}
