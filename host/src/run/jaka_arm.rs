//! The real arm driver ([`ArmDriver`]): the JAKA command client (power,
//! enable, servo mode, `servo_j`, controlled stop) and the status stream
//! (measured joints, errors and stops), behind one type. The status stream is read by the
//! caller's own thread at each measurement ([`StatusPoller`]): the status the
//! controller sent before it answered the last `servo_j` is the one used, so
//! a busy machine delaying some other thread cannot make the measurement old.

use core::net::SocketAddr;
use core::time::Duration;

use twinarm_shared::{JointVector, RobotModel};

use super::arm_driver::ArmDriver;
use super::error::RunError;
use crate::jaka::{JakaClient, RobotStatus, ServoTiming, StatusPoller, Timeouts};

/// A status message older than this is a silent stream.
pub const STATUS_STALE: Duration = Duration::from_millis(200);

/// The controller's addresses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RobotAddrs {
    /// Command port (JSON commands and replies).
    pub command: SocketAddr,
    /// Status stream port.
    pub status: SocketAddr,
}

/// A connected JAKA controller.
#[derive(Debug)]
pub struct JakaArm {
    client: JakaClient,
    monitor: StatusPoller,
    in_servo: bool,
}

fn robot(what: &'static str) -> impl FnOnce(crate::jaka::JakaError) -> RunError {
    move |source| RunError::Robot { what, source }
}

impl JakaArm {
    /// Connects to both ports, powers on and enables the robot (no motion).
    pub fn connect(addrs: RobotAddrs, model: &RobotModel) -> Result<Self, RunError> {
        let client = JakaClient::connect(addrs.command, Timeouts::default(), *model).map_err(robot("connecting"))?;
        let monitor = StatusPoller::connect(addrs.status, Duration::from_secs(1)).map_err(robot("status stream"))?;
        client.power_on().map_err(robot("power_on"))?;
        client.enable().map_err(robot("enable_robot"))?;
        Ok(Self {
            client,
            monitor,
            in_servo: false,
        })
    }
}

/// The joints of a status message; an error when it reports an error or a stop.
pub(super) fn joints_of(s: &RobotStatus) -> Result<JointVector, RunError> {
    if s.errcode != 0 {
        return Err(RunError::RobotStopped(format!("error {}: {}", s.errcode, s.errmsg)));
    }
    if s.emergency_stop || s.protective_stop {
        return Err(RunError::RobotStopped(
            if s.emergency_stop {
                "an emergency stop"
            } else {
                "a protective stop"
            }
            .into(),
        ));
    }
    Ok(s.joint_actual)
}

impl JakaArm {
    /// The error the controller's latest status reports, if any.
    fn controller_error(&mut self) -> Option<RunError> {
        self.monitor.poll();
        self.monitor.latest().and_then(|(s, _)| joints_of(s).err())
    }
}

impl ArmDriver for JakaArm {
    /// The measured joints from the latest status message; an error when the
    /// stream ended, went silent, or reports an error or a stop.
    fn measured(&mut self) -> Result<JointVector, RunError> {
        self.monitor.poll();
        if let Some(why) = self.monitor.ended() {
            return Err(RunError::StatusStream(why.to_string()));
        }
        let (s, at) = self
            .monitor
            .latest()
            .ok_or_else(|| RunError::StatusStream("no status message yet".into()))?;
        if at.elapsed() > STATUS_STALE {
            return Err(RunError::StatusStream(format!(
                "no status message for {} ms",
                at.elapsed().as_millis()
            )));
        }
        joints_of(s)
    }

    /// Waits (at most `within`) for the first status message, then [`measured`](Self::measured).
    fn first_measurement(&mut self, within: Duration) -> Result<JointVector, RunError> {
        let t0 = std::time::Instant::now();
        loop {
            self.monitor.poll();
            if self.monitor.latest().is_some() || self.monitor.ended().is_some() || t0.elapsed() >= within {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        self.measured()
    }

    fn servo(&mut self, q: &JointVector) -> Result<(), RunError> {
        if self.in_servo && !self.client.in_servo_mode() {
            self.in_servo = false;
            // the controller's own word on the stream (its stream fault names the late cycles) first
            return Err(self.controller_error().unwrap_or(RunError::ServoStreamStopped {
                watchdog_ms: Timeouts::default().servo_watchdog.as_millis() as u64,
            }));
        }
        if !self.in_servo {
            self.client.enter_servo().map_err(robot("servo_move"))?;
            self.in_servo = true;
        }
        match self.client.servo_j(q) {
            Ok(()) => Ok(()),
            Err(crate::jaka::JakaError::WatchdogStopping { .. }) => {
                self.in_servo = false;
                Err(self.controller_error().unwrap_or(RunError::ServoStreamStopped {
                    watchdog_ms: Timeouts::default().servo_watchdog.as_millis() as u64,
                }))
            }
            Err(e) => Err(self.controller_error().unwrap_or_else(|| robot("servo_j")(e))),
        }
    }

    fn servo_timing(&mut self) -> Option<ServoTiming> {
        self.monitor.poll();
        self.monitor.latest().and_then(|(s, _)| s.servo_timing)
    }

    /// Leaves servo mode, `stop_program`.
    fn stop(&mut self) -> Result<(), RunError> {
        self.in_servo = false;
        self.client.stop().map_err(robot("controlled stop"))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::jaka::{SimController, SimControllerConfig};
    use twinarm_shared::JAKA_ZU3;

    #[test]
    fn a_stream_the_watchdog_stopped_is_its_own_error_not_a_refused_servo_j() {
        // the controller's own stream-fault bound (12 cycles, 96 ms) is below
        // the link's watchdog (100 ms): lifted here, so the watchdog acts first
        let sim = SimController::spawn(SimControllerConfig {
            late_limit_cycles: 100,
            ..SimControllerConfig::loopback(0, 0)
        })
        .unwrap();
        let addrs = RobotAddrs {
            command: sim.command_addr(),
            status: sim.status_addr(),
        };
        let mut link = JakaArm::connect(addrs, &JAKA_ZU3).unwrap();
        let q = JointVector::from_rad([0.001, 0.0, 0.0, 0.0, 0.0, 0.0]);
        link.servo(&q).unwrap();
        // the first status message may be a status period away
        let t0 = std::time::Instant::now();
        while link.measured().is_err() && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(link.measured().is_ok(), "{:?}", link.measured());
        // the host stalls: no servo_j until the link's watchdog has left servo mode
        let t0 = std::time::Instant::now();
        while sim.in_servo_mode() && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(!sim.in_servo_mode());
        let e = link.servo(&q).unwrap_err();
        assert!(matches!(e, RunError::ServoStreamStopped { .. }), "{e}");
        assert!(e.to_string().contains("no servo_j for more than 100 ms"), "{e}");
    }
}
