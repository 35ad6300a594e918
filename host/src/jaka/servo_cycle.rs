//! One cycle of the emulated controller's servo loop, apart from any clock
//! (the cycle thread, [`cycle_thread`](super::cycle_thread), calls it every
//! 8 ms; the tests call it directly).
//!
//! The real controller runs its own 8 ms cycle. JAKA's `servo_j` moves to
//! its target over `stepNum` x 8 ms (the SDK's `servo_j(joint_pos, move_mode,
//! step_num)`), and the SDK's `set_network_exception_handle(ms, MOT_KEEP |
//! MOT_PAUSE | MOT_ABORT)` says what the controller does with a client that
//! went silent for `ms`: keep going, pause, or abort the motion. What the
//! controller does in a cycle with no new target is not documented; this
//! emulator holds the last target (the setpoint ramp ends there and stays)
//! and counts the cycle as late. More than `late_limit` consecutive late
//! cycles is a stream fault, the emulated `MOT_ABORT`: the robot holds,
//! leaves servo mode and reports [`STREAM_FAULT_ERRCODE`] until
//! `clear_error`.
//!
//! Chosen: targets wait in a jitter buffer of [`JITTER_BUFFER_TARGETS`]
//! (two): the stream starts when the buffer is full, and each cycle takes
//! the oldest target. The second target is a reserve of one cycle (8 ms), the
//! way controllers fed from a non-real-time network keep one (a look-ahead,
//! a command queue), so a target that arrives a little after the cycle it
//! was meant for is still in time: without it, a host whose send phase sits
//! near the controller's cycle boundary is counted late on every wake-up
//! jitter, though nothing was missed. It costs one cycle of latency. A cycle
//! that finds the buffer empty holds the last target and is late; the
//! buffer then fills again (two targets, or one that waited a cycle) before
//! the stream goes on (those cycles are late too), so the reserve is back
//! after every gap. A target that arrives with
//! the buffer full replaces the oldest one waiting (counted), so a host that
//! was late does not leave a backlog that keeps the robot behind for the
//! rest of the stream; the robot catches up at its speed limits.

use twinarm_shared::JointVector;

use super::protocol::SERVO_TICK_S;
use super::sim_robot::SimRobot;

#[cfg(doc)]
use super::sim_robot::STREAM_FAULT_ERRCODE;

/// The default bound on consecutive late cycles: 12 cycles (96 ms), chosen
/// as the network-exception time of JAKA's examples (about 100 ms; the SDK
/// leaves it to the caller), and below the host's own servo watchdog
/// (100 ms) plus one cycle, so the controller notices first.
pub const DEFAULT_LATE_LIMIT_CYCLES: u32 = 12;

/// Targets the controller keeps waiting: the one for the next cycle and a
/// reserve of one cycle (module docs).
pub const JITTER_BUFFER_TARGETS: usize = 2;

/// A received `servo_j` target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoTarget {
    /// Target joints.
    pub joints: JointVector,
    /// Ticks of 8 ms to reach it (at least 1).
    pub step_num: u32,
}

/// The servo stream's timing as the controller saw it, since servo mode was
/// last entered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LateCycles {
    /// Cycles in servo mode, the stream started, with no new target.
    pub late_cycles: u64,
    /// The longest run of consecutive late cycles.
    pub max_consecutive_late: u32,
    /// The current run of consecutive late cycles.
    pub consecutive_late: u32,
    /// Targets replaced by a newer one before a cycle took them (the
    /// jitter buffer was full).
    pub replaced_targets: u64,
}

/// What a cycle did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CycleOutcome {
    /// Out of servo mode, or in servo mode before the first target: time passed.
    Idle,
    /// A target was taken (or a multi-tick target went on).
    Moved,
    /// No target: the last one held, a late cycle.
    Held,
    /// This late cycle was one beyond the bound: the stream fault was latched.
    StreamFault {
        /// Consecutive late cycles.
        late_cycles: u32,
    },
}

/// The servo loop's state between cycles.
#[derive(Clone, Debug)]
pub struct ServoCycle {
    late_limit: u32,
    counts: LateCycles,
    /// Targets received and not yet taken, oldest first (a fixed ring: the
    /// cycle thread does not allocate).
    buffer: [Option<ServoTarget>; JITTER_BUFFER_TARGETS],
    /// Where the oldest waiting target is in `buffer`.
    head: usize,
    /// Targets waiting.
    waiting: usize,
    /// The buffer was full, or a target waited a whole cycle, since the
    /// stream started or last ran dry: cycles take targets.
    primed: bool,
    /// Not primed, and a cycle passed with a target waiting.
    waited: bool,
    /// Cycles the target last taken still covers (its `step_num` - 1 left).
    covered: u32,
    /// A target was taken since servo mode was entered.
    streaming: bool,
}

impl ServoCycle {
    /// A loop whose stream faults after more than `late_limit` consecutive late cycles.
    pub fn new(late_limit: u32) -> Self {
        Self {
            late_limit,
            counts: LateCycles::default(),
            buffer: [None; JITTER_BUFFER_TARGETS],
            head: 0,
            waiting: 0,
            primed: false,
            waited: false,
            covered: 0,
            streaming: false,
        }
    }

    fn clear_buffer(&mut self) {
        self.buffer = [None; JITTER_BUFFER_TARGETS];
        self.head = 0;
        self.waiting = 0;
        self.primed = false;
        self.waited = false;
    }

    /// The oldest waiting target, taken out.
    fn take_oldest(&mut self) -> Option<ServoTarget> {
        if self.waiting == 0 {
            return None;
        }
        let t = self.buffer.get_mut(self.head).and_then(Option::take);
        self.head = (self.head + 1) % JITTER_BUFFER_TARGETS;
        self.waiting -= 1;
        t
    }

    /// The bound on consecutive late cycles.
    pub fn late_limit(&self) -> u32 {
        self.late_limit
    }

    /// The counts since servo mode was last entered.
    pub fn counts(&self) -> LateCycles {
        self.counts
    }

    /// Servo mode was entered: a new stream, counted from zero.
    pub fn servo_entered(&mut self) {
        self.counts = LateCycles::default();
        self.clear_buffer();
        self.covered = 0;
        self.streaming = false;
    }

    /// A `servo_j` the robot accepted ([`SimRobot::accept_servo_j`]), into
    /// the jitter buffer (a full one drops its oldest target, counted).
    pub fn receive(&mut self, target: ServoTarget) {
        if self.waiting == JITTER_BUFFER_TARGETS {
            let _ = self.take_oldest();
            self.counts.replaced_targets += 1;
        }
        let at = (self.head + self.waiting) % JITTER_BUFFER_TARGETS;
        if let Some(slot) = self.buffer.get_mut(at) {
            *slot = Some(target);
            self.waiting += 1;
        }
    }

    /// One controller cycle of [`SERVO_TICK_S`]: takes the oldest waiting
    /// target, holds the last one, or (out of servo mode) lets time pass.
    pub fn run(&mut self, robot: &mut SimRobot) -> CycleOutcome {
        if !robot.in_servo_mode() {
            self.clear_buffer();
            self.covered = 0;
            self.streaming = false;
            self.counts.consecutive_late = 0;
            robot.advance(SERVO_TICK_S);
            return CycleOutcome::Idle;
        }
        if !self.primed && self.waiting > 0 {
            // full, or the one target waited a cycle (a stream of one still runs)
            self.primed = self.waiting == JITTER_BUFFER_TARGETS || self.waited;
            self.waited = !self.primed;
        }
        if self.primed
            && let Some(t) = self.take_oldest()
        {
            robot.start_servo_ramp(&t.joints, t.step_num);
            robot.advance(SERVO_TICK_S);
            self.covered = t.step_num.saturating_sub(1);
            self.streaming = true;
            self.counts.consecutive_late = 0;
            return CycleOutcome::Moved;
        }
        robot.advance(SERVO_TICK_S);
        if self.covered > 0 {
            self.covered -= 1;
            return CycleOutcome::Moved;
        }
        if !self.streaming {
            // the stream's start: the buffer fills first
            return CycleOutcome::Idle;
        }
        // ran dry: the reserve must fill again before the stream goes on
        self.primed = false;
        let c = &mut self.counts;
        c.late_cycles += 1;
        c.consecutive_late += 1;
        c.max_consecutive_late = c.max_consecutive_late.max(c.consecutive_late);
        if c.consecutive_late > self.late_limit {
            robot.stream_fault(c.consecutive_late, self.late_limit);
            self.streaming = false;
            return CycleOutcome::StreamFault {
                late_cycles: c.consecutive_late,
            };
        }
        CycleOutcome::Held
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::jaka::protocol::Command;
    use crate::jaka::sim_robot::STREAM_FAULT_ERRCODE;
    use twinarm_shared::JAKA_ZU3;

    fn ready() -> (SimRobot, ServoCycle) {
        let mut r = SimRobot::new(JAKA_ZU3, JointVector::ZERO);
        for c in [Command::PowerOn, Command::EnableRobot, Command::ServoMove(true)] {
            r.apply(&c).unwrap();
        }
        let mut cycle = ServoCycle::new(3);
        cycle.servo_entered();
        (r, cycle)
    }

    fn send(r: &mut SimRobot, cycle: &mut ServoCycle, q0: f32) {
        let joints = JointVector::from_rad([q0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        r.accept_servo_j(&joints, 1).unwrap();
        cycle.receive(ServoTarget { joints, step_num: 1 });
    }

    #[test]
    fn before_the_first_target_no_cycle_is_late() {
        let (mut r, mut cycle) = ready();
        for _ in 0..20 {
            assert_eq!(cycle.run(&mut r), CycleOutcome::Idle);
        }
        assert_eq!(cycle.counts(), LateCycles::default());
        assert!(r.in_servo_mode());
    }

    #[test]
    fn the_stream_starts_when_the_buffer_is_full_one_cycle_behind() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
        // one target waiting: the reserve is not there yet, and the start is not late
        assert_eq!(cycle.run(&mut r), CycleOutcome::Idle);
        assert!(r.setpoint().rad[0].abs() < 1e-6);
        send(&mut r, &mut cycle, 0.02);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!((r.setpoint().rad[0] - 0.01).abs() < 1e-6, "the oldest first");
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!((r.setpoint().rad[0] - 0.02).abs() < 1e-6);
        assert_eq!(cycle.counts(), LateCycles::default());
    }

    #[test]
    fn a_single_target_is_taken_after_waiting_one_cycle() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Idle);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!((r.setpoint().rad[0] - 0.01).abs() < 1e-6);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
    }

    #[test]
    fn a_target_a_little_late_for_its_cycle_is_taken_from_the_reserve_and_no_cycle_is_late() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.0);
        send(&mut r, &mut cycle, 0.0);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        // the send phase at the cycle boundary: a target that misses its
        // cycle lands in the next one beside that cycle's own
        for k in 0..60 {
            for _ in 0..[0, 2, 1][k % 3] {
                send(&mut r, &mut cycle, 0.0);
            }
            assert_eq!(cycle.run(&mut r), CycleOutcome::Moved, "cycle {k}");
        }
        assert_eq!(cycle.counts(), LateCycles::default());
    }

    #[test]
    fn a_cycle_with_the_buffer_empty_holds_the_last_target_and_the_reserve_fills_before_it_goes_on() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
        send(&mut r, &mut cycle, 0.01);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        // the ramp ends at the target within the cycle; the setpoint stays there
        assert!((r.setpoint().rad[0] - 0.01).abs() < 1e-6);
        for n in 1..=2 {
            assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
            assert!((r.setpoint().rad[0] - 0.01).abs() < 1e-6);
            assert_eq!(cycle.counts().consecutive_late, n);
        }
        // the joint goes on converging on the held target
        assert!(
            r.joints().rad[0] > 0.005 && r.joints().rad[0] < 0.01,
            "{:?}",
            r.joints()
        );
        // one target back: still late, the reserve is filling
        send(&mut r, &mut cycle, 0.02);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
        send(&mut r, &mut cycle, 0.03);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!((r.setpoint().rad[0] - 0.02).abs() < 1e-6);
        let c = cycle.counts();
        assert_eq!((c.late_cycles, c.max_consecutive_late, c.consecutive_late), (3, 3, 0));
        assert!(r.in_servo_mode());
    }

    #[test]
    fn one_late_cycle_beyond_the_bound_is_a_stream_fault_that_holds_and_latches() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
        send(&mut r, &mut cycle, 0.01);
        cycle.run(&mut r);
        cycle.run(&mut r);
        for _ in 0..3 {
            assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
        }
        assert_eq!(cycle.run(&mut r), CycleOutcome::StreamFault { late_cycles: 4 });
        assert!(!r.in_servo_mode());
        let s = r.status();
        assert_eq!(s.errcode, STREAM_FAULT_ERRCODE);
        assert!(s.errmsg.contains("4 consecutive late cycles (32 ms)"), "{}", s.errmsg);
        assert!(s.errmsg.contains("bound of 3 cycles"), "{}", s.errmsg);
        let held = r.joints();
        for _ in 0..50 {
            assert_eq!(cycle.run(&mut r), CycleOutcome::Idle);
        }
        assert!(r.joints().max_abs_diff_rad(&held) < 1e-6);
        assert_eq!(cycle.counts().max_consecutive_late, 4);
        r.apply(&Command::ClearError).unwrap();
        assert_eq!(r.errcode(), 0);
    }

    #[test]
    fn a_multi_tick_target_covers_its_cycles() {
        let (mut r, mut cycle) = ready();
        for q in [0.01, 0.03] {
            let joints = JointVector::from_rad([q, 0.0, 0.0, 0.0, 0.0, 0.0]);
            r.accept_servo_j(&joints, 4).unwrap();
            cycle.receive(ServoTarget { joints, step_num: 4 });
        }
        // a newer target is taken at once, the first one's ramp cut short
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!(r.setpoint().rad[0] < 0.01);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        for _ in 0..3 {
            assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        }
        assert!((r.setpoint().rad[0] - 0.03).abs() < 1e-6);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
        assert_eq!(cycle.counts().late_cycles, 1);
    }

    #[test]
    fn a_target_into_a_full_buffer_replaces_the_oldest_and_no_backlog_is_left() {
        let (mut r, mut cycle) = ready();
        for q in [0.01, 0.02, 0.03, 0.04] {
            send(&mut r, &mut cycle, q);
        }
        assert_eq!(cycle.counts().replaced_targets, 2);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!((r.setpoint().rad[0] - 0.03).abs() < 1e-6);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!((r.setpoint().rad[0] - 0.04).abs() < 1e-6);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
    }

    #[test]
    fn entering_servo_mode_again_counts_a_new_stream() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
        send(&mut r, &mut cycle, 0.01);
        cycle.run(&mut r);
        cycle.run(&mut r);
        cycle.run(&mut r);
        assert_eq!(cycle.counts().late_cycles, 1);
        r.apply(&Command::ServoMove(false)).unwrap();
        assert_eq!(cycle.run(&mut r), CycleOutcome::Idle);
        r.apply(&Command::ServoMove(true)).unwrap();
        cycle.servo_entered();
        assert_eq!(cycle.counts(), LateCycles::default());
        assert_eq!(cycle.run(&mut r), CycleOutcome::Idle);
    }

    proptest::proptest! {
        /// Against a simple reference of the jitter buffer: a queue of at
        /// most two targets, the stream on once it held two (or one for a
        /// whole cycle), off when a cycle found it empty.
        #[test]
        fn the_counts_match_a_simple_reference(arrivals in proptest::collection::vec(0_usize..4, 1..200)) {
            // two targets before the first cycle, then arrivals[i] targets before cycle i
            let (mut r, _) = ready();
            let mut cycle = ServoCycle::new(5);
            cycle.servo_entered();
            send(&mut r, &mut cycle, 0.0);
            send(&mut r, &mut cycle, 0.0);
            proptest::prop_assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
            let (mut queue, mut on, mut waited) = (1_usize, true, false);
            let (mut late, mut run, mut max, mut replaced, mut faulted) = (0_u64, 0_u32, 0_u32, 0_u64, false);
            for &a in &arrivals {
                if faulted {
                    break;
                }
                for _ in 0..a {
                    send(&mut r, &mut cycle, 0.0);
                    if queue == 2 {
                        replaced += 1;
                    } else {
                        queue += 1;
                    }
                }
                if !on && queue > 0 {
                    on = queue == 2 || waited;
                    waited = !on;
                }
                let out = cycle.run(&mut r);
                if on && queue > 0 {
                    queue -= 1;
                    run = 0;
                    proptest::prop_assert_eq!(out, CycleOutcome::Moved);
                } else {
                    if on {
                        on = false;
                        waited = false;
                    }
                    late += 1;
                    run += 1;
                    max = max.max(run);
                    if run > 5 {
                        faulted = true;
                        proptest::prop_assert_eq!(out, CycleOutcome::StreamFault { late_cycles: run });
                    } else {
                        proptest::prop_assert_eq!(out, CycleOutcome::Held);
                    }
                }
            }
            let c = cycle.counts();
            proptest::prop_assert_eq!((c.late_cycles, c.max_consecutive_late, c.replaced_targets), (late, max, replaced));
            proptest::prop_assert_eq!(r.in_servo_mode(), !faulted);
        }
    }
}
