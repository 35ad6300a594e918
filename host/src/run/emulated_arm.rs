//! The emulated arm ([`ArmDriver`]) in this process: the JAKA controller's
//! state rules, joint and speed limits and servo dynamics
//! ([`SimRobot`](crate::jaka::sim_robot::SimRobot), as the TCP emulator runs
//! them) without a socket. A servo stream silent for longer than the JAKA
//! link's servo watchdog makes it hold and leave servo mode, as the link's
//! watchdog does on a real controller. [`EmulatedArm`] is a handle: the
//! caller keeps a clone to read where the arm stands.

use core::time::Duration;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use twinarm_shared::{JointVector, RobotModel};

use super::arm_driver::ArmDriver;
use super::error::RunError;
use super::jaka_arm::joints_of;
use crate::jaka::protocol::{Command, Refusal};
use crate::jaka::sim_robot::SimRobot;
use crate::jaka::{ClockedRobot, JakaError, RobotStatus, Timeouts};

/// An emulated arm; clones share one robot.
#[derive(Clone, Debug)]
pub struct EmulatedArm {
    robot: Arc<Mutex<ClockedRobot>>,
}

fn lock(m: &Mutex<ClockedRobot>) -> MutexGuard<'_, ClockedRobot> {
    // every update of the robot is one call that leaves it consistent
    m.lock().unwrap_or_else(PoisonError::into_inner)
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
        Self {
            robot: Arc::new(Mutex::new(ClockedRobot::new(SimRobot::new(model, start), watchdog()))),
        }
    }

    /// The joints now.
    pub fn joints(&self) -> JointVector {
        lock(&self.robot).now().joints()
    }

    /// The status message of this moment.
    pub fn status(&self) -> RobotStatus {
        lock(&self.robot).now().status()
    }

    /// True in servo mode.
    pub fn in_servo_mode(&self) -> bool {
        lock(&self.robot).now().in_servo_mode()
    }

    /// Powers on and enables the robot (no motion): the driver the executor holds.
    pub fn connect(&self) -> Result<impl ArmDriver + use<>, RunError> {
        {
            let mut r = lock(&self.robot);
            r.apply(&Command::PowerOn).map_err(refused("power_on"))?;
            r.apply(&Command::EnableRobot).map_err(refused("enable_robot"))?;
        }
        Ok(Driver {
            robot: Arc::clone(&self.robot),
            in_servo: false,
        })
    }
}

/// A connected emulated arm.
#[derive(Debug)]
struct Driver {
    robot: Arc<Mutex<ClockedRobot>>,
    in_servo: bool,
}

impl ArmDriver for Driver {
    fn measured(&mut self) -> Result<JointVector, RunError> {
        joints_of(&lock(&self.robot).now().status())
    }

    fn servo(&mut self, q: &JointVector) -> Result<(), RunError> {
        let mut r = lock(&self.robot);
        if self.in_servo && !r.now().in_servo_mode() {
            self.in_servo = false;
            return Err(RunError::ServoStreamStopped {
                watchdog_ms: watchdog().as_millis() as u64,
            });
        }
        if !self.in_servo {
            r.apply(&Command::ServoMove(true)).map_err(refused("servo_move"))?;
            self.in_servo = true;
        }
        // the robot refuses a target beyond a joint's limits or speed (nothing moves then)
        r.apply(&Command::ServoJ {
            joints: *q,
            step_num: 1,
        })
        .map(drop)
        .map_err(refused("servo_j"))
    }

    fn stop(&mut self) -> Result<(), RunError> {
        self.in_servo = false;
        let mut r = lock(&self.robot);
        r.apply(&Command::ServoMove(false)).map_err(refused("servo_move"))?;
        r.apply(&Command::StopProgram)
            .map(drop)
            .map_err(refused("stop_program"))
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        if self.in_servo {
            let _ = self.stop();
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
    fn dropping_a_driver_in_servo_mode_holds_the_arm() {
        let (arm, mut d) = driver(JointVector::ZERO);
        d.servo(&JointVector::from_rad([0.001, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .unwrap();
        assert!(arm.in_servo_mode());
        drop(d);
        assert!(!arm.in_servo_mode());
    }
}
