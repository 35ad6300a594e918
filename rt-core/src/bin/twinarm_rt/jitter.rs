//! Loop jitter statistics: how late each wake-up was against its absolute
//! deadline, in a fixed histogram (no allocation in the loop); and the
//! controller's steps without a fresh measurement.

use twinarm_rt_core::StaleMeasurements;

/// Bins of one microsecond; later wake-ups land in the last bin (and `max_ns`).
const BINS: usize = 20_000;

/// Lateness histogram, overruns and the worst case; and the same for the
/// work of each step (receive, controller step, publish).
pub(crate) struct Jitter {
    bins: Vec<u32>,
    count: u64,
    max_ns: u64,
    overruns: u64,
    work_bins: Vec<u32>,
    work_max_ns: u64,
    stale: StaleMeasurements,
}

impl Jitter {
    /// Empty statistics (the one allocation, before the loop).
    pub(crate) fn new() -> Self {
        Self {
            bins: vec![0; BINS],
            count: 0,
            max_ns: 0,
            overruns: 0,
            work_bins: vec![0; BINS],
            work_max_ns: 0,
            stale: StaleMeasurements::default(),
        }
    }

    /// Records a wake-up `late_ns` after its deadline; `overrun` when the
    /// step ran past the next deadline.
    pub(crate) fn record(&mut self, late_ns: u64, work_ns: u64, overrun: bool) {
        let bin = ((late_ns / 1_000) as usize).min(BINS - 1);
        if let Some(b) = self.bins.get_mut(bin) {
            *b = b.saturating_add(1);
        }
        let bin = ((work_ns / 1_000) as usize).min(BINS - 1);
        if let Some(b) = self.work_bins.get_mut(bin) {
            *b = b.saturating_add(1);
        }
        self.work_max_ns = self.work_max_ns.max(work_ns);
        self.count += 1;
        self.max_ns = self.max_ns.max(late_ns);
        if overrun {
            self.overruns += 1;
        }
    }

    /// The controller's stale-measurement counts so far.
    pub(crate) fn stale(&mut self, s: StaleMeasurements) {
        self.stale = s;
    }

    /// Deadlines missed.
    pub(crate) fn overruns(&self) -> u64 {
        self.overruns
    }

    /// The `q` quantile of the lateness, microseconds (bin upper edge).
    fn quantile_us(bins: &[u32], count: u64, q: f64) -> u64 {
        if count == 0 {
            return 0;
        }
        let want = ((count as f64) * q).ceil().max(1.0) as u64;
        let mut seen = 0_u64;
        for (i, &n) in bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= want {
                return i as u64 + 1;
            }
        }
        BINS as u64
    }

    /// One line of JSON: steps, overruns, wake-up lateness and step work
    /// p50 / p99 (microseconds, 1 us bins: upper edges) and max, and the
    /// steps a moving arm had no fresh measurement (all, longest run).
    pub(crate) fn report(&self, period_us: u64) -> String {
        let q = |bins: &[u32], p| Self::quantile_us(bins, self.count, p);
        format!(
            "{{\"steps\": {}, \"period_us\": {}, \"overruns\": {}, \"jitter_p50_us\": {}, \"jitter_p99_us\": {}, \"jitter_max_us\": {:.1}, \"step_work_p50_us\": {}, \"step_work_p99_us\": {}, \"step_work_max_us\": {:.1}, \"stale_measurements\": {}, \"max_consecutive_stale\": {}}}",
            self.count,
            period_us,
            self.overruns,
            q(&self.bins, 0.5),
            q(&self.bins, 0.99),
            self.max_ns as f64 / 1e3,
            q(&self.work_bins, 0.5),
            q(&self.work_bins, 0.99),
            self.work_max_ns as f64 / 1e3,
            self.stale.steps,
            self.stale.max_consecutive
        )
    }
}
