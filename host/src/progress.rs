//! Progress of a long command on stderr (stdout stays the result): on a
//! terminal an indicatif bar (tasks done of total, the current group, time
//! taken and left); when stderr is not a terminal, one line per group.

use std::io::IsTerminal;
use std::time::Instant;

/// The progress of tasks done in groups of `per_group`.
#[derive(Debug)]
pub struct Progress {
    what: String,
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    per_group: u64,
    done: u64,
    started: Instant,
}

impl Progress {
    /// `total` tasks in groups of `per_group`, named `what` (e.g. `run ik`);
    /// a bar when stderr is a terminal, else lines.
    pub fn tasks(what: &str, total: u64, per_group: u64) -> Self {
        Self::new(what, total, per_group, std::io::stderr().is_terminal())
    }

    /// As [`tasks`](Self::tasks), the bar chosen by the caller (`false`: lines).
    pub fn new(what: &str, total: u64, per_group: u64, terminal: bool) -> Self {
        let bar = terminal.then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix} [{bar:30}] {pos}/{len} tasks, {msg}, {elapsed} elapsed, eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar.set_prefix(what.to_string());
            bar
        });
        let p = Self {
            what: what.to_string(),
            bar,
            total,
            per_group: per_group.max(1),
            done: 0,
            started: Instant::now(),
        };
        if let Some(b) = &p.bar {
            b.set_message(p.group_text(1));
        }
        p
    }

    fn groups(&self) -> u64 {
        self.total.div_ceil(self.per_group)
    }

    fn group_text(&self, group: u64) -> String {
        format!("group {} of {}", group.min(self.groups()), self.groups())
    }

    /// `done` tasks are done: the bar moves; without one, a line once a group is complete.
    pub fn set(&mut self, done: u64) {
        let before = self.done;
        self.done = done.min(self.total);
        match &self.bar {
            Some(b) => {
                b.set_position(self.done);
                b.set_message(self.group_text(self.done / self.per_group + 1));
            }
            None => {
                if let Some(line) = self.line(before) {
                    eprintln!("{line}");
                }
            }
        }
    }

    /// The line for the groups completed since `before` tasks, if any.
    fn line(&self, before: u64) -> Option<String> {
        let group = self.done / self.per_group;
        let complete = group > before / self.per_group || (self.done == self.total && before < self.total);
        if !complete || self.done == 0 {
            return None;
        }
        let elapsed_s = self.started.elapsed().as_secs_f64();
        let left_s = elapsed_s / self.done as f64 * (self.total - self.done) as f64;
        Some(format!(
            "{}: group {} of {} done, {}/{} tasks, {:.0} s elapsed, about {:.0} s left",
            self.what,
            if self.done == self.total { self.groups() } else { group },
            self.groups(),
            self.done,
            self.total,
            elapsed_s,
            left_s
        ))
    }

    /// Clears the bar (the lines stay).
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn without_a_terminal_there_is_one_line_per_completed_group() {
        let mut p = Progress::new("run ik", 14, 7, false);
        let mut lines = Vec::new();
        for done in 1..=14 {
            let before = p.done;
            p.done = done;
            lines.extend(p.line(before));
        }
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(
            lines[0].starts_with("run ik: group 1 of 2 done, 7/14 tasks"),
            "{}",
            lines[0]
        );
        assert!(
            lines[1].starts_with("run ik: group 2 of 2 done, 14/14 tasks"),
            "{}",
            lines[1]
        );
        // a jump over a group boundary is one line, and a finished run says so once
        let mut p = Progress::new("x", 10, 4, false);
        p.done = 9;
        assert!(p.line(0).unwrap().contains("group 2 of 3 done, 9/10"));
        p.done = 10;
        assert!(p.line(9).unwrap().contains("10/10"));
        assert!(p.line(10).is_none());
    }
}
