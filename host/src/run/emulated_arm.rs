//! The emulated arm ([`ArmDriver`]) in this process: the JAKA controller's
//! state rules, joint and speed limits and servo dynamics
//! ([`SimRobot`](crate::jaka::sim_robot::SimRobot), as the TCP emulator runs
//! them) without a socket. A servo stream silent for longer than the JAKA
//! link's servo watchdog makes it hold and leave servo mode, as the link's
//! watchdog does on a real controller. [`EmulatedArm`] is a handle: the
//! caller keeps a clone to read where the arm stands.
//!
//! Sharing: the driver (on the relay's real-time thread) takes the robot out
//! of the handle's slot when it connects and owns it until it is dropped, so
//! no step takes a lock; after each call it publishes the joints (a
//! [`JointsTap`] seqlock) and the servo mode (an atomic), which the handle
//! reads while a driver holds the robot. Without a driver the handle takes the
//! robot from its slot (a mutex only normal threads and a driver's connect
//! and drop take).

use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use twinarm_shared::{JointVector, RobotModel};

use super::arm_driver::ArmDriver;
use super::error::RunError;
use super::jaka_arm::joints_of;
use crate::jaka::protocol::{Command, Refusal};
use crate::jaka::sim_robot::SimRobot;
use crate::jaka::{ClockedRobot, JakaError, JointsTap, Timeouts};

/// An emulated arm; clones share one robot.
#[derive(Clone, Debug)]
pub struct EmulatedArm {
    shared: Arc<Shared>,
}

#[derive(Debug)]
struct Shared {
    /// The robot, none while a driver holds it.
    robot: Mutex<Option<ClockedRobot>>,
    /// The joints of the last look at the robot.
    joints: Arc<JointsTap>,
    /// In servo mode, as of the last look at the robot.
    servo: AtomicBool,
}

impl Shared {
    fn slot(&self) -> MutexGuard<'_, Option<ClockedRobot>> {
        // every update of the robot is one call that leaves it consistent
        self.robot.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Looks at the robot now (the slot's, or as a driver last published it).
    fn look<T>(&self, now: impl FnOnce(&mut SimRobot) -> T, published: impl FnOnce(&Self) -> T) -> T {
        let mut slot = self.slot();
        match slot.as_mut() {
            Some(r) => {
                let robot = r.now();
                self.servo.store(robot.in_servo_mode(), Ordering::Release);
                now(robot)
            }
            None => {
                drop(slot);
                published(self)
            }
        }
    }
}

/// The servo watchdog of the JAKA link, which the emulated arm keeps too.
fn watchdog() -> Duration {
    Timeouts::default().servo_watchdog
}

fn refused(cmd: &'static str) -> impl FnOnce(Refusal) -> RunError {
    move |r| RunError::Robot {
        what: cmd,
        source: JakaError::Refused {
            cmd,
            code: r.kind.code().to_string(),
            kind: r.kind,
            message: r.message,
        },
    }
}

impl EmulatedArm {
    /// A robot of `model` at rest at `start`, powered off.
    pub fn new(model: RobotModel, start: JointVector) -> Self {
        let joints = Arc::new(JointsTap::new(start));
        let robot = ClockedRobot::new(SimRobot::new(model, start), watchdog()).with_tap(Some(Arc::clone(&joints)));
        Self {
            shared: Arc::new(Shared {
                robot: Mutex::new(Some(robot)),
                joints,
                servo: AtomicBool::new(false),
            }),
        }
    }

    /// Where the arm's joints are published after every look at the robot
    /// and every driver call (a seqlock: a world reads it without a lock).
    pub fn joints_tap(&self) -> Arc<JointsTap> {
        Arc::clone(&self.shared.joints)
    }

    /// The joints now (while a driver holds the robot: as of its last call).
    pub fn joints(&self) -> JointVector {
        self.shared.look(|r| r.joints(), |s| s.joints.read())
    }

    /// True in servo mode (while a driver holds the robot: as of its last call).
    pub fn in_servo_mode(&self) -> bool {
        self.shared
            .look(|r| r.in_servo_mode(), |s| s.servo.load(Ordering::Acquire))
    }

    /// Powers on and enables the robot (no motion): the driver the executor
    /// holds, which owns the robot until it is dropped.
    pub fn connect(&self) -> Result<impl ArmDriver + use<>, RunError> {
        let mut robot = self.shared.slot().take().ok_or_else(|| RunError::Robot {
            what: "connecting",
            source: JakaError::Refused {
                cmd: "power_on",
                code: "2".into(),
                kind: crate::jaka::protocol::ErrorKind::CallFailed,
                message: "the emulated arm is already driven by another executor".into(),
            },
        })?;
        let on = robot
            .apply(&Command::PowerOn)
            .map_err(refused("power_on"))
            .and_then(|_| robot.apply(&Command::EnableRobot).map_err(refused("enable_robot")));
        let driver = Driver {
            robot: Some(robot),
            shared: Arc::clone(&self.shared),
            in_servo: false,
        };
        on.map(|_| driver)
    }
}

/// A connected emulated arm: it owns the robot (none only while it is dropped).
#[derive(Debug)]
struct Driver {
    robot: Option<ClockedRobot>,
    shared: Arc<Shared>,
    in_servo: bool,
}

impl Driver {
    /// The robot, and the servo mode published after `f`.
    fn with<T>(&mut self, f: impl FnOnce(&mut ClockedRobot, &mut bool) -> T) -> T {
        let Some(r) = self.robot.as_mut() else {
            unreachable!("a driver holds its robot until it is dropped")
        };
        let out = f(r, &mut self.in_servo);
        self.shared.servo.store(r.now().in_servo_mode(), Ordering::Release);
        out
    }
}

impl ArmDriver for Driver {
    fn measured(&mut self) -> Result<JointVector, RunError> {
        self.with(|r, _| joints_of(&r.now().status()))
    }

    fn servo(&mut self, q: &JointVector) -> Result<(), RunError> {
        self.with(|r, in_servo| {
            if *in_servo && !r.now().in_servo_mode() {
                *in_servo = false;
                return Err(RunError::ServoStreamStopped {
                    watchdog_ms: watchdog().as_millis() as u64,
                });
            }
            if !*in_servo {
                r.apply(&Command::ServoMove(true)).map_err(refused("servo_move"))?;
                *in_servo = true;
            }
            // the robot refuses a target beyond a joint's limits or speed (nothing moves then)
            r.apply(&Command::ServoJ {
                joints: *q,
                step_num: 1,
            })
            .map(drop)
            .map_err(refused("servo_j"))
        })
    }

    fn stop(&mut self) -> Result<(), RunError> {
        self.with(|r, in_servo| {
            *in_servo = false;
            r.apply(&Command::ServoMove(false)).map_err(refused("servo_move"))?;
            r.apply(&Command::StopProgram)
                .map(drop)
                .map_err(refused("stop_program"))
        })
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        if self.in_servo {
            let _ = self.stop();
        }
        // the robot goes back to the handle
        if let Some(r) = self.robot.take() {
            *self.shared.slot() = Some(r);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use twinarm_shared::JAKA_ZU3;

    fn driver(start: JointVector) -> (EmulatedArm, impl ArmDriver) {
        let arm = EmulatedArm::new(JAKA_ZU3, start);
        let d = arm.connect().unwrap();
        (arm, d)
    }

    #[test]
    fn a_servo_stream_moves_the_arm_and_the_handle_sees_it() {
        let (arm, mut d) = driver(JointVector::ZERO);
        assert_eq!(
            d.first_measurement(Duration::from_millis(10)).unwrap(),
            JointVector::ZERO
        );
        let target = JointVector::from_rad([0.004, 0.0, 0.0, 0.0, 0.0, 0.0]);
        for _ in 0..50 {
            d.servo(&target).unwrap();
        }
        let q = d.measured().unwrap();
        assert!((q.rad[0] - 0.004).abs() < 1e-5, "{q:?}");
        assert_eq!(arm.joints(), q);
        assert!(arm.in_servo_mode());
        d.stop().unwrap();
        assert!(!arm.in_servo_mode());
    }

    #[test]
    fn targets_beyond_a_limit_or_too_fast_are_refused_and_nothing_moves() {
        let (arm, mut d) = driver(JointVector::ZERO);
        let upper = JAKA_ZU3.joints[0].upper_rad;
        let e = d
            .servo(&JointVector::from_rad([upper + 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .unwrap_err();
        assert!(e.to_string().contains("beyond its limits"), "{e}");
        // a whole radian in one 8 ms servo period is far beyond every joint's speed
        let e = d
            .servo(&JointVector::from_rad([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .unwrap_err();
        assert!(e.to_string().contains("deg/s"), "{e}");
        let e = d
            .servo(&JointVector::from_rad([f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .unwrap_err();
        assert!(matches!(e, RunError::Robot { what: "servo_j", .. }), "{e}");
        assert_eq!(arm.joints(), JointVector::ZERO);
    }

    #[test]
    fn a_stalled_stream_is_its_own_error_and_the_arm_holds() {
        let (arm, mut d) = driver(JointVector::ZERO);
        let q = JointVector::from_rad([0.001, 0.0, 0.0, 0.0, 0.0, 0.0]);
        d.servo(&q).unwrap();
        let held = arm.joints();
        std::thread::sleep(watchdog() + Duration::from_millis(30));
        let e = d.servo(&q).unwrap_err();
        assert!(matches!(e, RunError::ServoStreamStopped { watchdog_ms: 100 }), "{e}");
        assert!(!arm.in_servo_mode());
        // the hold leaves the arm where the stream left it; its status reports the gap
        assert!(arm.joints().max_abs_diff_rad(&held) < 1e-4);
        let e = d.measured().unwrap_err();
        assert!(matches!(e, RunError::RobotStopped(_)), "{e}");
    }

    #[test]
    fn while_driven_the_handle_reads_what_the_driver_published_and_a_second_driver_is_refused() {
        let (arm, mut d) = driver(JointVector::ZERO);
        assert!(arm.connect().is_err(), "two drivers on one robot");
        let q = JointVector::from_rad([0.003, 0.0, 0.0, 0.0, 0.0, 0.0]);
        for _ in 0..40 {
            d.servo(&q).unwrap();
        }
        let measured = d.measured().unwrap();
        assert_eq!(arm.joints(), measured);
        assert!(arm.in_servo_mode());
        drop(d);
        // the robot is the handle's again, and another driver may take it
        assert!(!arm.in_servo_mode());
        let mut again = arm.connect().unwrap();
        assert!(again.measured().unwrap().max_abs_diff_rad(&measured) < 1e-5);
    }

    #[test]
    fn dropping_a_driver_in_servo_mode_holds_the_arm() {
        let (arm, mut d) = driver(JointVector::ZERO);
        d.servo(&JointVector::from_rad([0.001, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .unwrap();
        assert!(arm.in_servo_mode());
        drop(d);
        assert!(!arm.in_servo_mode());
    }
}
