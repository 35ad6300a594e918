//! The arm as the executor drives it: a servo stream of joint targets, the
//! measured joints, and a controlled stop. The trait knows nothing of its
//! implementations (the JAKA controller through its TCP client, `jaka_arm`;
//! the emulated arm in this process, `emulated_arm`); [`super::arm_link`],
//! above them all, names them and connects one. The executor holds a
//! `Box<dyn ArmDriver>` and does not know which it drives.

use core::time::Duration;
use std::time::Instant;

use twinarm_shared::JointVector;

use super::error::RunError;
use crate::jaka::ServoTiming;

/// A connected, powered and enabled arm.
pub trait ArmDriver: Send {
    /// The measured joints now; an error when the arm reports an error or a
    /// stop, or its measurements stopped coming.
    fn measured(&mut self) -> Result<JointVector, RunError>;

    /// One servo target `q` for the next servo period (entering servo mode
    /// first if needed). [`RunError::ServoStreamStopped`], and no command,
    /// when the arm left servo mode because the stream stopped since the
    /// last target.
    fn servo(&mut self, q: &JointVector) -> Result<(), RunError>;

    /// Controlled stop: the arm holds where it is and leaves servo mode.
    fn stop(&mut self) -> Result<(), RunError>;

    /// The servo stream's timing as the controller last reported it (its
    /// late cycles); `None` when the controller does not report it.
    fn servo_timing(&mut self) -> Option<ServoTiming> {
        None
    }

    /// The first measurement, waiting at most `within` for one to come.
    fn first_measurement(&mut self, within: Duration) -> Result<JointVector, RunError> {
        let t0 = Instant::now();
        loop {
            match self.measured() {
                Ok(q) => return Ok(q),
                Err(e) if t0.elapsed() >= within => return Err(e),
                Err(RunError::StatusStream(_)) => std::thread::sleep(Duration::from_millis(2)),
                Err(e) => return Err(e),
            }
        }
    }
}
