//! The emulated controller's own clock: a thread that owns the robot model
//! and runs one [`ServoCycle`] every 8 ms on absolute deadlines, at the
//! highest SCHED_FIFO priority the system allows (when refused, it says so
//! once on stderr and runs with normal scheduling).
//!
//! Nothing the cycle thread shares with other threads is behind a lock:
//! commands come in through a wait-free ring ([`spsc`](super::spsc)) and
//! their replies go back through another; the state of each cycle goes out
//! through a sequence-locked slot ([`StatusSlot`]). The threads that send
//! commands share the sending end among themselves behind a mutex the cycle
//! thread never touches. A command is carried out as soon as the cycle
//! thread wakes for it (it is unparked), between cycles; a cycle allocates
//! nothing (a command's reply may: a refusal's message, a query's fields).

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::{self, JoinHandle, Thread};
use std::time::Instant;

use serde_json::{Map, Value};

use super::joints_tap::JointsTap;
use super::protocol::{Command, ErrorKind, Refusal, SERVO_TICK_S};
use super::servo_cycle::{ServoCycle, ServoTarget};
use super::sim_robot::{STREAM_FAULT_ERRCODE, SimRobot};
use super::spsc::{self, Consumer, Producer};
use super::status::RobotStatus;
use super::status_slot::{Snapshot, StatusSlot};

/// Commands that may wait in the ring (the senders take turns: one at a time).
const RING: usize = 4;
/// How long a command waits for the cycle thread before it is refused.
const ANSWER_WITHIN: Duration = Duration::from_secs(1);

type Reply = Result<Map<String, Value>, Refusal>;

struct Request {
    cmd: Command,
    /// The sender, unparked when the reply is in the ring.
    from: Thread,
}

/// The senders' end: the request ring's producer and the reply ring's consumer.
struct Port {
    requests: Producer<Request, RING>,
    replies: Consumer<Reply, RING>,
}

/// Absolute deadlines of a fixed period, on any clock (the tests' is fake).
#[derive(Clone, Copy, Debug)]
pub struct Deadlines {
    next: Instant,
    period: Duration,
}

impl Deadlines {
    /// The first deadline one period after `start`.
    pub fn new(start: Instant, period: Duration) -> Self {
        Self {
            next: start + period,
            period,
        }
    }

    /// The next deadline.
    pub fn next(&self) -> Instant {
        self.next
    }

    /// At `now`: the cycles due (0 before the next deadline; one per period
    /// passed, so the model's time keeps up with the wall clock), and the
    /// deadline moves past `now`.
    pub fn due(&mut self, now: Instant) -> u32 {
        let mut n = 0u32;
        while self.next <= now {
            self.next += self.period;
            n = n.saturating_add(1);
        }
        n
    }
}

/// The emulated controller behind its clock. Dropping it stops the thread.
#[derive(Debug)]
pub struct CycledRobot {
    slot: Arc<StatusSlot>,
    port: Mutex<Port>,
    /// The stream fault in the status was said on stderr (by a reader of
    /// the status, not the cycle thread, which writes nothing).
    fault_said: AtomicBool,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl core::fmt::Debug for Port {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("Port")
    }
}

/// Puts the calling thread on SCHED_FIFO at the highest priority; the reason when refused.
fn highest_fifo_priority() -> Result<i32, std::io::Error> {
    // SAFETY: sched_get_priority_max only reads its argument.
    let max = unsafe { libc::sched_get_priority_max(libc::SCHED_FIFO) };
    if max < 0 {
        return Err(std::io::Error::last_os_error());
    }
    let param = libc::sched_param { sched_priority: max };
    // SAFETY: pthread_self is always valid for the calling thread; `param` lives for the call.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(max)
    } else {
        Err(std::io::Error::from_raw_os_error(r))
    }
}

impl CycledRobot {
    /// Starts the cycle thread with `robot`; more than `late_limit`
    /// consecutive late cycles in servo mode is a stream fault.
    /// Every cycle's measured joints go to `tap` too (the emulated cell's
    /// world reads them there, lock-free).
    pub fn spawn(robot: SimRobot, late_limit: u32, tap: Option<Arc<JointsTap>>) -> std::io::Result<Self> {
        let cycle = ServoCycle::new(late_limit);
        let slot = Arc::new(StatusSlot::new(&Snapshot::of(&robot, cycle.counts(), late_limit, 0)));
        let (requests, inbox) = spsc::channel::<Request, RING>();
        let (outbox, replies) = spsc::channel::<Reply, RING>();
        let stop = Arc::new(AtomicBool::new(false));
        if let Some(t) = &tap {
            t.publish(&robot.joints());
        }
        let (s, st) = (Arc::clone(&slot), Arc::clone(&stop));
        let thread = thread::Builder::new().name("sim-jaka-cycle".into()).spawn(move || {
            if let Err(e) = highest_fifo_priority() {
                eprintln!(
                    "sim-controller: the controller cycle is not real-time, SCHED_FIFO refused ({e}); it runs with normal scheduling (needs CAP_SYS_NICE or rtprio)"
                );
            }
            Cycler {
                robot,
                cycle,
                slot: s,
                inbox,
                outbox,
                overruns: 0,
                tap,
            }
            .run(&st);
        })?;
        Ok(Self {
            slot,
            port: Mutex::new(Port { requests, replies }),
            fault_said: AtomicBool::new(false),
            stop,
            thread: Some(thread),
        })
    }

    /// The state of the last cycle.
    pub fn snapshot(&self) -> Snapshot {
        self.slot.read()
    }

    /// The status of the last cycle. A stream fault the cycle latched is
    /// said once on stderr here, on the reader's thread.
    pub fn status(&self) -> RobotStatus {
        let s = self.slot.read().status();
        if s.errcode == STREAM_FAULT_ERRCODE {
            if !self.fault_said.swap(true, Ordering::Relaxed) {
                eprintln!("sim-controller: {}", s.errmsg);
            }
        } else {
            self.fault_said.store(false, Ordering::Relaxed);
        }
        s
    }

    /// Carries out `cmd` on the cycle thread and gives its reply.
    pub fn apply(&self, cmd: &Command) -> Reply {
        let mut port = self.port.lock().unwrap_or_else(PoisonError::into_inner);
        // a reply a timed-out sender left behind belongs to nobody
        while port.replies.pop().is_some() {}
        let request = Request {
            cmd: cmd.clone(),
            from: thread::current(),
        };
        if port.requests.push(request).is_err() {
            return Err(Refusal::new(
                ErrorKind::CallFailed,
                "controller busy: command queue full",
            ));
        }
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
        let t0 = Instant::now();
        loop {
            if let Some(reply) = port.replies.pop() {
                return reply;
            }
            let waited = t0.elapsed();
            if waited >= ANSWER_WITHIN || self.thread.as_ref().is_none_or(JoinHandle::is_finished) {
                return Err(Refusal::new(
                    ErrorKind::CallFailed,
                    "controller cycle did not answer within 1 s",
                ));
            }
            thread::park_timeout((ANSWER_WITHIN - waited).min(Duration::from_millis(1)));
        }
    }
}

impl Drop for CycledRobot {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

/// The cycle thread's own state.
struct Cycler {
    robot: SimRobot,
    cycle: ServoCycle,
    slot: Arc<StatusSlot>,
    inbox: Consumer<Request, RING>,
    outbox: Producer<Reply, RING>,
    overruns: u64,
    /// The world's view of the measured joints (a sequence lock: no waiting).
    tap: Option<Arc<JointsTap>>,
}

impl Cycler {
    fn run(mut self, stop: &AtomicBool) {
        let period = Duration::from_secs_f32(SERVO_TICK_S);
        let mut deadlines = Deadlines::new(Instant::now(), period);
        while !stop.load(Ordering::SeqCst) {
            self.take_commands();
            let due = deadlines.due(Instant::now());
            if due > 1 {
                self.overruns += u64::from(due - 1);
            }
            for _ in 0..due {
                // a stream fault is latched in the robot's status (its errmsg
                // names the late cycles); the status's readers say it
                let _ = self.cycle.run(&mut self.robot);
            }
            if due > 0 {
                self.publish();
            }
            let now = Instant::now();
            if deadlines.next() > now {
                thread::park_timeout(deadlines.next() - now);
            }
        }
    }

    fn publish(&self) {
        if let Some(t) = &self.tap {
            t.publish(&self.robot.joints());
        }
        self.slot.write(&Snapshot::of(
            &self.robot,
            self.cycle.counts(),
            self.cycle.late_limit(),
            self.overruns,
        ));
    }

    fn take_commands(&mut self) {
        while let Some(Request { cmd, from }) = self.inbox.pop() {
            let reply = self.carry_out(&cmd);
            // the sender waits for this reply alone and empties the ring first: never full
            let _ = self.outbox.push(reply);
            self.publish();
            from.unpark();
        }
    }

    fn carry_out(&mut self, cmd: &Command) -> Reply {
        match cmd {
            Command::ServoJ { joints, step_num } => {
                if !self.robot.in_servo_mode() && self.robot.errcode() == STREAM_FAULT_ERRCODE {
                    return Err(Refusal::new(
                        ErrorKind::NotInServoMode,
                        format!("robot is not in servo mode: {}", self.slot.read().status().errmsg),
                    ));
                }
                self.robot.accept_servo_j(joints, *step_num)?;
                self.cycle.receive(ServoTarget {
                    joints: *joints,
                    step_num: *step_num,
                });
                Ok(Map::new())
            }
            _ => {
                let entering = matches!(cmd, Command::ServoMove(true));
                let reply = self.robot.apply(cmd);
                if entering && reply.is_ok() {
                    self.cycle.servo_entered();
                }
                reply
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use twinarm_shared::{JAKA_ZU3, JointVector};

    #[test]
    fn deadlines_on_a_fake_clock_give_one_cycle_per_period_passed() {
        let t0 = Instant::now();
        let p = Duration::from_millis(8);
        let mut d = Deadlines::new(t0, p);
        assert_eq!(d.due(t0 + Duration::from_millis(7)), 0);
        assert_eq!(d.due(t0 + Duration::from_millis(8)), 1);
        assert_eq!(d.due(t0 + Duration::from_millis(9)), 0);
        // a thread woken 30 ms late runs the cycles it missed
        assert_eq!(d.due(t0 + Duration::from_millis(40)), 4);
        assert_eq!(d.next(), t0 + Duration::from_millis(48));
    }

    fn wait_for(robot: &CycledRobot, what: impl Fn(&Snapshot) -> bool) -> Snapshot {
        let t0 = Instant::now();
        loop {
            let s = robot.snapshot();
            if what(&s) || t0.elapsed() > Duration::from_secs(10) {
                return s;
            }
            thread::sleep(Duration::from_millis(2));
        }
    }

    #[test]
    fn a_stream_that_stops_is_held_counted_and_faulted_on_the_controllers_own_clock() {
        let robot = CycledRobot::spawn(SimRobot::new(JAKA_ZU3, JointVector::ZERO), 5, None).unwrap();
        for c in [Command::PowerOn, Command::EnableRobot, Command::ServoMove(true)] {
            robot.apply(&c).unwrap();
        }
        let q = JointVector::from_rad([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]);
        robot.apply(&Command::ServoJ { joints: q, step_num: 1 }).unwrap();
        // no more targets: the cycles go on without them, hold, count, then fault
        let s = wait_for(&robot, |s| !s.servo);
        assert!(!s.servo);
        assert_eq!(s.errcode, STREAM_FAULT_ERRCODE);
        assert_eq!(s.late.max_consecutive_late, 6);
        assert_eq!(s.late.late_cycles, 6);
        // the hold: the setpoint frozen where the joint stood, short of the target
        assert!(s.joint_command[0] > 0.0 && s.joint_command[0] <= 0.01 + 1e-6, "{s:?}");
        assert!((s.joint_command[0] - s.joint_actual[0]).abs() < 1e-6, "{s:?}");
        let e = robot.apply(&Command::ServoJ { joints: q, step_num: 1 }).unwrap_err();
        assert_eq!(e.kind, ErrorKind::NotInServoMode);
        assert!(e.message.contains("6 consecutive late cycles"), "{}", e.message);
        robot.apply(&Command::ClearError).unwrap();
        assert_eq!(wait_for(&robot, |s| s.errcode == 0).errcode, 0);
    }

    #[test]
    fn out_of_servo_mode_the_model_moves_on_the_cycle_clock() {
        let robot = CycledRobot::spawn(SimRobot::new(JAKA_ZU3, JointVector::ZERO), 12, None).unwrap();
        robot.apply(&Command::PowerOn).unwrap();
        robot.apply(&Command::EnableRobot).unwrap();
        let goal = JointVector::from_rad([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]);
        robot
            .apply(&Command::JointMove {
                joints: goal,
                speed_rad_s: 1.0,
                accel_rad_s2: 1.0,
            })
            .unwrap();
        let s = wait_for(&robot, |s| s.inpos && (s.joint_actual[0] - 0.05).abs() < 1e-3);
        assert!((s.joint_actual[0] - 0.05).abs() < 1e-3, "{s:?}");
        assert_eq!(s.late.late_cycles, 0);
    }
}
