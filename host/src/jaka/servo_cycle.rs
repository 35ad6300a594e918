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
//! A cycle takes at most one target: the newest one received since the last
//! cycle (a newer one replaces one not yet taken, and is counted), so a host
//! that was late does not leave a backlog that keeps the robot behind for the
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
    /// Targets replaced by a newer one before a cycle took them.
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
    /// The newest target received and not yet taken.
    pending: Option<ServoTarget>,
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
            pending: None,
            covered: 0,
            streaming: false,
        }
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
        self.pending = None;
        self.covered = 0;
        self.streaming = false;
    }

    /// A `servo_j` the robot accepted ([`SimRobot::accept_servo_j`]), for the next cycle.
    pub fn receive(&mut self, target: ServoTarget) {
        if self.pending.replace(target).is_some() {
            self.counts.replaced_targets += 1;
        }
    }

    /// One controller cycle of [`SERVO_TICK_S`]: takes the pending target,
    /// holds the last one, or (out of servo mode) lets time pass.
    pub fn run(&mut self, robot: &mut SimRobot) -> CycleOutcome {
        if !robot.in_servo_mode() {
            self.pending = None;
            self.covered = 0;
            self.streaming = false;
            self.counts.consecutive_late = 0;
            robot.advance(SERVO_TICK_S);
            return CycleOutcome::Idle;
        }
        if let Some(t) = self.pending.take() {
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
            return CycleOutcome::Idle;
        }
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
    fn a_cycle_without_a_target_holds_the_last_one_and_is_counted() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        // the ramp ends at the target within the cycle; the setpoint stays there
        assert!((r.setpoint().rad[0] - 0.01).abs() < 1e-6);
        for n in 1..=3 {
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
        send(&mut r, &mut cycle, 0.02);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        let c = cycle.counts();
        assert_eq!((c.late_cycles, c.max_consecutive_late, c.consecutive_late), (3, 3, 0));
        assert!(r.in_servo_mode());
    }

    #[test]
    fn one_late_cycle_beyond_the_bound_is_a_stream_fault_that_holds_and_latches() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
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
        let joints = JointVector::from_rad([0.03, 0.0, 0.0, 0.0, 0.0, 0.0]);
        r.accept_servo_j(&joints, 4).unwrap();
        cycle.receive(ServoTarget { joints, step_num: 4 });
        for _ in 0..4 {
            assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        }
        assert!((r.setpoint().rad[0] - 0.03).abs() < 1e-6);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
        assert_eq!(cycle.counts().late_cycles, 1);
    }

    #[test]
    fn a_newer_target_replaces_one_not_yet_taken_and_no_backlog_is_left() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
        send(&mut r, &mut cycle, 0.02);
        send(&mut r, &mut cycle, 0.03);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
        assert!((r.setpoint().rad[0] - 0.03).abs() < 1e-6);
        assert_eq!(cycle.counts().replaced_targets, 2);
        assert_eq!(cycle.run(&mut r), CycleOutcome::Held);
    }

    #[test]
    fn entering_servo_mode_again_counts_a_new_stream() {
        let (mut r, mut cycle) = ready();
        send(&mut r, &mut cycle, 0.01);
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
        #[test]
        fn the_counts_match_a_simple_reference(arrivals in proptest::collection::vec(proptest::bool::ANY, 1..200)) {
            // a target before the first cycle, then arrivals[i]: a target before cycle i
            let (mut r, _) = ready();
            let mut cycle = ServoCycle::new(5);
            cycle.servo_entered();
            send(&mut r, &mut cycle, 0.0);
            cycle.run(&mut r);
            let (mut late, mut run, mut max, mut faulted) = (0u64, 0u32, 0u32, false);
            for &a in &arrivals {
                if faulted {
                    break;
                }
                if a {
                    send(&mut r, &mut cycle, 0.0);
                    run = 0;
                    proptest::prop_assert_eq!(cycle.run(&mut r), CycleOutcome::Moved);
                } else {
                    late += 1;
                    run += 1;
                    max = max.max(run);
                    let out = cycle.run(&mut r);
                    if run > 5 {
                        faulted = true;
                        proptest::prop_assert_eq!(out, CycleOutcome::StreamFault { late_cycles: run });
                    } else {
                        proptest::prop_assert_eq!(out, CycleOutcome::Held);
                    }
                }
            }
            let c = cycle.counts();
            proptest::prop_assert_eq!((c.late_cycles, c.max_consecutive_late), (late, max));
            proptest::prop_assert_eq!(r.in_servo_mode(), !faulted);
        }
    }
}
