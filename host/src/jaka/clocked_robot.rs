//! The emulated robot on the wall clock, as the in-process emulated arm of
//! the executor runs it (the TCP emulator, [`SimController`](super::SimController),
//! runs the controller's own cycle instead, [`CycledRobot`](super::cycle_thread::CycledRobot)):
//! out of servo mode the
//! model advances by the wall clock; in servo mode only accepted `servo_j`
//! commands move it, and a stream silent for longer than the stream gap
//! makes it hold and ends the stream (servo mode lasts until `servo_move` 0).

use core::time::Duration;
use std::sync::Arc;
use std::time::Instant;

use serde_json::{Map, Value};

use super::joints_tap::JointsTap;
use super::protocol::{Command, Refusal};
use super::sim_robot::SimRobot;

/// The robot, the time it was last looked at, and when the servo stream last
/// moved it.
#[derive(Clone, Debug)]
pub struct ClockedRobot {
    robot: SimRobot,
    at: Instant,
    /// The last `servo_j` accepted, or servo mode entered.
    last_servo: Instant,
    stream_gap: Duration,
    /// Where every look at the robot publishes its joints (none: nowhere).
    tap: Option<Arc<JointsTap>>,
}

impl ClockedRobot {
    /// `robot` from now on, a silent servo stream failing after `stream_gap`.
    pub fn new(robot: SimRobot, stream_gap: Duration) -> Self {
        let now = Instant::now();
        Self {
            robot,
            at: now,
            last_servo: now,
            stream_gap,
            tap: None,
        }
    }

    /// The same robot, publishing its joints to `tap` whenever it is looked at or commanded.
    pub fn with_tap(mut self, tap: Option<Arc<JointsTap>>) -> Self {
        self.tap = tap;
        self.publish();
        self
    }

    fn publish(&self) {
        if let Some(tap) = &self.tap {
            tap.publish(&self.robot.joints());
        }
    }

    /// The robot at `now`: out of servo mode advanced by the wall clock; in
    /// servo mode as the stream left it, unless the stream stopped.
    pub fn at(&mut self, now: Instant) -> &mut SimRobot {
        if self.robot.in_servo_mode() {
            let silent = now.saturating_duration_since(self.last_servo);
            if silent > self.stream_gap {
                self.robot.stream_gap(silent.as_millis() as u64);
                eprintln!(
                    "jaka emulation: no servo_j for {} ms in servo mode (stream gap limit {} ms): robot holds",
                    silent.as_millis(),
                    self.stream_gap.as_millis()
                );
            }
        } else {
            self.robot.advance(now.saturating_duration_since(self.at).as_secs_f32());
        }
        self.at = now;
        self.publish();
        &mut self.robot
    }

    /// The robot now.
    pub fn now(&mut self) -> &mut SimRobot {
        self.at(Instant::now())
    }

    /// Carries out `cmd` now; an accepted `servo_j` or servo-mode entry restarts the stream-gap clock.
    pub fn apply(&mut self, cmd: &Command) -> Result<Map<String, Value>, Refusal> {
        let now = Instant::now();
        let result = self.at(now).apply(cmd);
        if result.is_ok() && matches!(cmd, Command::ServoJ { .. } | Command::ServoMove(true)) {
            self.last_servo = now;
        }
        self.publish();
        result
    }
}
