//! The host heartbeat watchdog: the host's counter must change at least once
//! every `timeout_steps` steps while the arm is under way.

/// Counts steps since the host's heartbeat counter last changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Watchdog {
    last: u32,
    stale_steps: u32,
    timeout_steps: u32,
}

impl Watchdog {
    /// A watchdog that trips after `timeout_steps` steps without a new heartbeat.
    pub(crate) fn new(timeout_steps: u32) -> Self {
        Self {
            last: 0,
            stale_steps: 0,
            timeout_steps: timeout_steps.max(1),
        }
    }

    /// Sees this step's counter; `Some(steps)` when the heartbeat is lost.
    pub(crate) fn observe(&mut self, heartbeat: u32) -> Option<u32> {
        if heartbeat != self.last {
            self.last = heartbeat;
            self.stale_steps = 0;
            return None;
        }
        self.stale_steps = self.stale_steps.saturating_add(1);
        (self.stale_steps >= self.timeout_steps).then_some(self.stale_steps)
    }

    /// Takes `heartbeat` as fresh (a plan starting).
    pub(crate) fn rearm(&mut self, heartbeat: u32) {
        self.last = heartbeat;
        self.stale_steps = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stuck_counter_trips_after_the_timeout_and_a_new_one_rearms() {
        let mut w = Watchdog::new(3);
        assert_eq!(w.observe(1), None);
        assert_eq!(w.observe(1), None);
        assert_eq!(w.observe(1), None);
        assert_eq!(w.observe(1), Some(3));
        assert_eq!(w.observe(2), None);
        assert_eq!(w.observe(2), None);
    }
}
