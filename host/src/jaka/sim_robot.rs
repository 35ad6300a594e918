//! The emulated robot behind `twinarm sim-controller`: the controller's state
//! rules (power, enable, servo mode), joint and speed limits from the robot
//! model, and first-order joint servo dynamics. Pure: time advances only by
//! [`SimRobot::advance`] and by accepted `servo_j` commands, so tests drive it
//! step by step.
//!
//! Dynamics: the controller turns each accepted `servo_j` into a setpoint
//! ramp from the previous target to the new one over the servo period
//! (`stepNum` x 8 ms) and interpolates it: the command itself advances the
//! model by that period, as the real controller's servo cycle runs one period
//! per streamed target. In servo mode the wall clock does not move the
//! model, so a host that streams late or in bursts sees no following error
//! it did not command; a stream that stops is the caller's to detect (the
//! emulator's stream-gap limit, [`SimRobot::stream_gap`]). Each joint
//! follows its setpoint as a first-order lag
//! with time constant [`SERVO_TIME_CONSTANT_S`] (exact discretisation,
//! 1 ms substeps), its speed clamped to the joint's velocity limit. A ramp at
//! speed v is then followed with a steady lag of v x tau. `joint_move` ramps
//! the setpoint at the asked speed (capped per joint by its limit; the
//! acceleration is not modelled).

use serde_json::{Map, Value};
use twinarm_shared::{JOINT_COUNT, JointVector, RobotModel};

use super::protocol::{Command, ErrorKind, Refusal, SERVO_TICK_S, rad_to_deg};
use super::status::RobotStatus;

/// Time constant of every joint's first-order servo response, seconds.
pub const SERVO_TIME_CONSTANT_S: f32 = 0.02;
/// Integration substep, seconds.
const SUBSTEP_S: f32 = 0.001;
/// Relative slack of the servo speed check, for the degree round trip.
const SPEED_SLACK: f32 = 1e-4;
/// Setpoint-to-joint distance below which the robot is in position, radians.
const INPOS_RAD: f32 = 1e-4;
/// The status `errcode` of a servo stream that stopped in servo mode (the
/// emulator's own code; the real controller's code is not documented here).
pub const STREAM_GAP_ERRCODE: i64 = -101;
/// The status `errcode` of a servo stream that missed more consecutive
/// controller cycles than the bound (the emulator's own code, as
/// [`STREAM_GAP_ERRCODE`]).
pub const STREAM_FAULT_ERRCODE: i64 = -102;

/// The status `errmsg` of [`STREAM_FAULT_ERRCODE`].
pub fn stream_fault_message(late_cycles: u32, bound_cycles: u32) -> String {
    format!(
        "servo stream fault: {late_cycles} consecutive late cycles ({} ms) without a servo_j, beyond the bound of {bound_cycles} cycles; the robot holds",
        (late_cycles as f32 * SERVO_TICK_S * 1000.0).round() as u64
    )
}

/// A straight joint-space ramp of the setpoint.
#[derive(Clone, Copy, Debug)]
struct Ramp {
    from: [f32; JOINT_COUNT],
    to: [f32; JOINT_COUNT],
    elapsed_s: f32,
    duration_s: f32,
}

impl Ramp {
    fn at(&self) -> [f32; JOINT_COUNT] {
        let s = if self.duration_s > 0.0 {
            (self.elapsed_s / self.duration_s).min(1.0)
        } else {
            1.0
        };
        core::array::from_fn(|i| self.from[i] + (self.to[i] - self.from[i]) * s)
    }

    fn done(&self) -> bool {
        self.elapsed_s >= self.duration_s
    }
}

/// The emulated robot.
#[derive(Clone, Debug)]
pub struct SimRobot {
    model: RobotModel,
    powered: bool,
    enabled: bool,
    servo: bool,
    /// Servo mode was entered and not left, but the stream stopped: the
    /// robot holds, `servo_j` is refused until servo mode is entered again,
    /// and motion commands stay refused until it is left (`servo_move` 0).
    servo_stopped: bool,
    q: [f32; JOINT_COUNT],
    setpoint: [f32; JOINT_COUNT],
    /// The last accepted servo target (the start of the next ramp).
    servo_target: [f32; JOINT_COUNT],
    ramp: Option<Ramp>,
    /// The ramp is a joint_move (not servo).
    joint_move: bool,
    /// A latched error: the status `errcode` and `errmsg` until `clear_error`.
    error: Option<(i64, String)>,
    /// Servo periods run since servo mode was entered.
    servo_steps: u64,
}

fn ok() -> Result<Map<String, Value>, Refusal> {
    Ok(Map::new())
}

impl SimRobot {
    /// A robot of `model` at rest at `q0`, powered off.
    pub fn new(model: RobotModel, q0: JointVector) -> Self {
        Self {
            model,
            powered: false,
            enabled: false,
            servo: false,
            servo_stopped: false,
            q: q0.rad,
            setpoint: q0.rad,
            servo_target: q0.rad,
            ramp: None,
            joint_move: false,
            error: None,
            servo_steps: 0,
        }
    }

    /// Servo periods the accepted `servo_j` commands have run since servo
    /// mode was last entered.
    pub fn servo_steps(&self) -> u64 {
        self.servo_steps
    }

    /// The servo stream stopped for `silent_ms` milliseconds in servo mode
    /// (the caller's wall-clock limit passed): the robot holds, the stream
    /// ends (`servo_j` is refused until servo mode is entered again), servo
    /// mode itself is not left (motion commands other than `servo_j` stay
    /// refused until `servo_move` 0), and its status reports
    /// [`STREAM_GAP_ERRCODE`] until `clear_error`.
    pub fn stream_gap(&mut self, silent_ms: u64) {
        if !self.servo {
            return;
        }
        self.hold();
        self.servo_stopped = true;
        self.error = Some((
            STREAM_GAP_ERRCODE,
            format!("servo stream stopped: no servo_j for {silent_ms} ms in servo mode; the robot holds"),
        ));
    }

    /// The measured joints.
    pub fn joints(&self) -> JointVector {
        JointVector::from_rad(self.q)
    }

    /// The setpoint the joints follow.
    pub fn setpoint(&self) -> JointVector {
        JointVector::from_rad(self.setpoint)
    }

    /// True in servo mode.
    pub fn in_servo_mode(&self) -> bool {
        self.servo
    }

    /// The status message of this moment.
    pub fn status(&self) -> RobotStatus {
        let settled = self.in_position();
        let (errcode, errmsg) = self.error.clone().unwrap_or((0, String::new()));
        RobotStatus {
            errcode,
            errmsg,
            joint_actual: self.joints(),
            joint_command: self.setpoint(),
            powered_on: self.powered,
            enabled: self.enabled,
            inpos: settled,
            emergency_stop: false,
            protective_stop: false,
            on_soft_limit: false,
            servo_timing: None,
        }
    }

    /// Controlled stop: the setpoint freezes where the joints are (a
    /// first-order joint then has zero speed: it stops within one substep),
    /// any ramp is dropped and servo mode is left.
    pub fn hold(&mut self) {
        self.ramp = None;
        self.joint_move = false;
        self.setpoint = self.q;
        self.servo_target = self.q;
        self.servo = false;
        self.servo_stopped = false;
    }

    fn check_limits(&self, q: &JointVector) -> Result<(), Refusal> {
        for (i, (v, j)) in q.rad.iter().zip(self.model.joints.iter()).enumerate() {
            if !(j.lower_rad..=j.upper_rad).contains(v) {
                return Err(Refusal::new(
                    ErrorKind::InvalidParameter,
                    format!(
                        "joint {} target {:.3} deg is beyond its limits [{:.3}, {:.3}] deg",
                        i + 1,
                        v.to_degrees(),
                        j.lower_rad.to_degrees(),
                        j.upper_rad.to_degrees()
                    ),
                ));
            }
        }
        Ok(())
    }

    fn require_enabled(&self) -> Result<(), Refusal> {
        if !self.powered {
            return Err(Refusal::new(ErrorKind::NotPowered, "robot is not powered on"));
        }
        if !self.enabled {
            return Err(Refusal::new(ErrorKind::NotEnabled, "robot is not enabled"));
        }
        Ok(())
    }

    /// Carries out `cmd`: the reply's own fields, or the refusal (nothing changes then).
    pub fn apply(&mut self, cmd: &Command) -> Result<Map<String, Value>, Refusal> {
        match cmd {
            Command::PowerOn => {
                self.powered = true;
                ok()
            }
            Command::PowerOff => {
                self.hold();
                self.powered = false;
                self.enabled = false;
                ok()
            }
            Command::EnableRobot => {
                if !self.powered {
                    return Err(Refusal::new(ErrorKind::NotPowered, "robot is not powered on"));
                }
                self.enabled = true;
                ok()
            }
            Command::DisableRobot => {
                self.hold();
                self.enabled = false;
                ok()
            }
            Command::ClearError => {
                self.error = None;
                ok()
            }
            Command::GetRobotState => {
                let mut m = Map::new();
                m.insert(
                    "power".into(),
                    Value::from(if self.powered { "powered_on" } else { "powered_off" }),
                );
                m.insert(
                    "enable".into(),
                    Value::from(if self.enabled {
                        "robot_enabled"
                    } else {
                        "robot_disabled"
                    }),
                );
                Ok(m)
            }
            Command::GetJointPos => {
                let mut m = Map::new();
                m.insert("joint_pos".into(), Value::from(rad_to_deg(&self.joints()).to_vec()));
                Ok(m)
            }
            Command::StopProgram => {
                let (servo, stopped) = (self.servo, self.servo_stopped);
                self.hold();
                self.servo = servo;
                self.servo_stopped = stopped;
                ok()
            }
            Command::ServoMove(true) => {
                self.require_enabled()?;
                if self.joint_move {
                    return Err(Refusal::new(ErrorKind::CallFailed, "a joint_move is in progress"));
                }
                self.hold();
                self.servo = true;
                self.servo_steps = 0;
                ok()
            }
            Command::ServoMove(false) => {
                self.hold();
                ok()
            }
            Command::ServoJ { joints, step_num } => {
                self.accept_servo_j(joints, *step_num)?;
                // the controller interpolates the target over its period
                self.start_servo_ramp(joints, *step_num);
                self.advance(SERVO_TICK_S * *step_num as f32);
                self.servo_steps += u64::from(*step_num);
                ok()
            }
            Command::JointMove {
                joints, speed_rad_s, ..
            } => {
                self.require_enabled()?;
                if self.servo || self.servo_stopped {
                    return Err(Refusal::new(
                        ErrorKind::CallFailed,
                        "joint_move is refused in servo mode (only servo_j moves the robot there): leave it first (servo_move 0)",
                    ));
                }
                self.check_limits(joints)?;
                if !(speed_rad_s.is_finite() && *speed_rad_s > 0.0) {
                    return Err(Refusal::new(ErrorKind::InvalidParameter, "speed must be positive"));
                }
                let mut duration_s = 0.0_f32;
                for (i, j) in self.model.joints.iter().enumerate() {
                    let v = speed_rad_s.min(j.velocity_rad_s);
                    duration_s = duration_s.max((joints.rad[i] - self.setpoint[i]).abs() / v);
                }
                self.ramp = Some(Ramp {
                    from: self.setpoint,
                    to: joints.rad,
                    elapsed_s: 0.0,
                    duration_s,
                });
                self.joint_move = true;
                ok()
            }
        }
    }

    /// Checks a streamed `servo_j` as the controller does on receipt (powered,
    /// enabled, servo mode, joint limits, the speed from the last accepted
    /// target over `step_num` ticks) and takes it as the last accepted target;
    /// nothing moves. [`start_servo_ramp`](Self::start_servo_ramp) runs it.
    pub fn accept_servo_j(&mut self, joints: &JointVector, step_num: u32) -> Result<(), Refusal> {
        self.require_enabled()?;
        if self.servo_stopped {
            return Err(Refusal::new(
                ErrorKind::NotInServoMode,
                "the servo stream stopped and the robot holds: enter servo mode again (servo_move 1) to stream",
            ));
        }
        if !self.servo {
            return Err(Refusal::new(ErrorKind::NotInServoMode, "robot is not in servo mode"));
        }
        self.check_limits(joints)?;
        let period_s = SERVO_TICK_S * step_num as f32;
        for (i, j) in self.model.joints.iter().enumerate() {
            let need = (joints.rad[i] - self.servo_target[i]).abs() / period_s;
            if need > j.velocity_rad_s * (1.0 + SPEED_SLACK) {
                return Err(Refusal::new(
                    ErrorKind::InvalidParameter,
                    format!(
                        "joint {} would need {:.3} deg/s over the {:.0} ms servo period, its limit is {:.3} deg/s",
                        i + 1,
                        need.to_degrees(),
                        period_s * 1000.0,
                        j.velocity_rad_s.to_degrees()
                    ),
                ));
            }
        }
        self.servo_target = joints.rad;
        Ok(())
    }

    /// Starts the setpoint ramp to an accepted servo target: from where the
    /// setpoint is to `joints` over `step_num` ticks; time then moves it
    /// ([`advance`](Self::advance)). No motion out of servo mode.
    pub fn start_servo_ramp(&mut self, joints: &JointVector, step_num: u32) {
        if !self.servo {
            return;
        }
        self.ramp = Some(Ramp {
            from: self.setpoint,
            to: joints.rad,
            elapsed_s: 0.0,
            duration_s: SERVO_TICK_S * step_num.max(1) as f32,
        });
    }

    /// A servo stream that missed `late_cycles` consecutive controller
    /// cycles, beyond the controller's bound of `bound_cycles`: the robot
    /// holds, leaves servo mode, and its status reports
    /// [`STREAM_FAULT_ERRCODE`] until `clear_error`.
    pub fn stream_fault(&mut self, late_cycles: u32, bound_cycles: u32) {
        if !self.servo {
            return;
        }
        self.hold();
        // the stream ends, servo mode does not: joint_move stays refused until servo_move 0
        self.servo_stopped = true;
        self.error = Some((STREAM_FAULT_ERRCODE, stream_fault_message(late_cycles, bound_cycles)));
    }

    /// The latched error code (0: none).
    pub fn errcode(&self) -> i64 {
        self.error.as_ref().map_or(0, |e| e.0)
    }

    /// Powered on.
    pub fn powered(&self) -> bool {
        self.powered
    }

    /// Enabled.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// No ramp left and the joints at the setpoint (the status `inpos`).
    pub fn in_position(&self) -> bool {
        self.ramp.is_none() && JointVector::from_rad(self.q).max_abs_diff_rad(&self.setpoint()) < INPOS_RAD
    }

    /// Advances time by `dt_s` seconds.
    pub fn advance(&mut self, dt_s: f32) {
        let mut left = dt_s.max(0.0);
        while left > 0.0 {
            let h = left.min(SUBSTEP_S);
            left -= h;
            if let Some(r) = &mut self.ramp {
                r.elapsed_s += h;
                self.setpoint = r.at();
                if r.done() {
                    self.ramp = None;
                    self.joint_move = false;
                }
            }
            let alpha = 1.0 - (-h / SERVO_TIME_CONSTANT_S).exp();
            for (i, j) in self.model.joints.iter().enumerate() {
                let max_step = j.velocity_rad_s * h;
                let step = ((self.setpoint[i] - self.q[i]) * alpha).clamp(-max_step, max_step);
                self.q[i] += step;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use twinarm_shared::JAKA_ZU3;

    fn ready() -> SimRobot {
        let mut r = SimRobot::new(JAKA_ZU3, JointVector::ZERO);
        for c in [Command::PowerOn, Command::EnableRobot, Command::ServoMove(true)] {
            r.apply(&c).unwrap();
        }
        r
    }

    fn servo(q: [f32; 6]) -> Command {
        Command::ServoJ {
            joints: JointVector::from_rad(q),
            step_num: 1,
        }
    }

    #[test]
    fn servo_j_needs_power_enable_and_servo_mode_in_that_order() {
        let mut r = SimRobot::new(JAKA_ZU3, JointVector::ZERO);
        let c = servo([0.001, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(r.apply(&c).unwrap_err().kind, ErrorKind::NotPowered);
        r.apply(&Command::PowerOn).unwrap();
        assert_eq!(r.apply(&c).unwrap_err().kind, ErrorKind::NotEnabled);
        r.apply(&Command::EnableRobot).unwrap();
        assert_eq!(r.apply(&c).unwrap_err().kind, ErrorKind::NotInServoMode);
        r.apply(&Command::ServoMove(true)).unwrap();
        assert!(r.apply(&c).is_ok());
    }

    #[test]
    fn joint_move_is_refused_in_servo_mode() {
        let mut r = ready();
        let c = Command::JointMove {
            joints: JointVector::ZERO,
            speed_rad_s: 0.5,
            accel_rad_s2: 1.0,
        };
        assert_eq!(r.apply(&c).unwrap_err().kind, ErrorKind::CallFailed);
    }

    #[test]
    fn after_a_stream_gap_joint_move_stays_refused_until_servo_mode_is_left() {
        let mut r = ready();
        r.stream_gap(300);
        assert!(!r.in_servo_mode());
        let c = Command::JointMove {
            joints: JointVector::ZERO,
            speed_rad_s: 0.5,
            accel_rad_s2: 1.0,
        };
        let e = r.apply(&c).unwrap_err();
        assert_eq!(e.kind, ErrorKind::CallFailed);
        assert!(e.message.contains("servo mode"), "{}", e.message);
        let e = r.apply(&servo([0.001, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap_err();
        assert_eq!(e.kind, ErrorKind::NotInServoMode);
        assert!(e.message.contains("stream stopped"), "{}", e.message);
        r.apply(&Command::ServoMove(false)).unwrap();
        assert!(r.apply(&c).is_ok());
    }

    #[test]
    fn targets_beyond_a_limit_or_too_fast_are_refused_and_nothing_moves() {
        let mut r = ready();
        let e = r.apply(&servo([0.0, 0.0, 3.1, 0.0, 0.0, 0.0])).unwrap_err();
        assert_eq!(e.kind, ErrorKind::InvalidParameter);
        assert!(e.message.contains("joint 3"), "{}", e.message);
        // joint 1 limit 3.14 rad/s: 0.03 rad in 8 ms is 3.75 rad/s
        let e = r.apply(&servo([0.03, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap_err();
        assert!(e.message.contains("joint 1 would need"), "{}", e.message);
        r.advance(0.1);
        assert_eq!(r.joints(), JointVector::ZERO);
        // 0.025 rad in 8 ms is 3.125 rad/s: accepted; two ticks give twice that
        assert!(r.apply(&servo([0.025, 0.0, 0.0, 0.0, 0.0, 0.0])).is_ok());
        let two = Command::ServoJ {
            joints: JointVector::from_rad([0.07, 0.0, 0.0, 0.0, 0.0, 0.0]),
            step_num: 2,
        };
        assert!(r.apply(&two).is_ok());
    }

    #[test]
    fn a_step_is_followed_as_a_first_order_lag() {
        let mut r = ready();
        r.apply(&servo([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
        r.advance(SERVO_TICK_S + 5.0 * SERVO_TIME_CONSTANT_S);
        let q = r.joints().rad[0];
        // within e^-5 (0.7 %) of the target after the ramp and five time constants
        assert!((q - 0.02).abs() < 0.02 * 0.01, "{q}");
        assert!(r.status().inpos || (q - 0.02).abs() > INPOS_RAD);
    }

    #[test]
    fn hold_stops_the_joints_where_they_are_and_leaves_servo_mode() {
        let mut r = ready();
        let mut q = [0.0; 6];
        for _ in 0..10 {
            q[0] += 0.02;
            r.apply(&servo(q)).unwrap();
            r.advance(SERVO_TICK_S);
        }
        r.hold();
        let at = r.joints();
        r.advance(1.0);
        assert!(r.joints().max_abs_diff_rad(&at) < 1e-6);
        assert!(!r.in_servo_mode());
        assert_eq!(r.apply(&servo(q)).unwrap_err().kind, ErrorKind::NotInServoMode);
    }

    #[test]
    fn joint_move_reaches_its_goal_at_the_asked_speed() {
        let mut r = SimRobot::new(JAKA_ZU3, JointVector::ZERO);
        r.apply(&Command::PowerOn).unwrap();
        r.apply(&Command::EnableRobot).unwrap();
        let goal = JointVector::from_rad([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
        r.apply(&Command::JointMove {
            joints: goal,
            speed_rad_s: 1.0,
            accel_rad_s2: 1.0,
        })
        .unwrap();
        r.advance(0.25);
        assert!((r.setpoint().rad[0] - 0.25).abs() < 1e-3);
        r.advance(1.0);
        assert!(r.joints().max_abs_diff_rad(&goal) < 1e-3);
        assert!(r.status().inpos);
    }

    #[test]
    fn each_servo_j_runs_one_servo_period_whenever_it_comes() {
        // a stream with no wall time between its commands (a burst after a
        // stall) ends where the same stream at its period would
        let mut burst = ready();
        let mut paced = ready();
        let mut q = [0.0; 6];
        for _ in 0..40 {
            q[0] += 0.015;
            burst.apply(&servo(q)).unwrap();
            paced.apply(&servo(q)).unwrap();
        }
        assert_eq!(burst.servo_steps(), 40);
        assert!(burst.joints().max_abs_diff_rad(&paced.joints()) < 1e-7);
        // following 1.875 rad/s: behind by about the lag v x tau, not by the 40 commands
        let lag = q[0] - burst.joints().rad[0];
        let v = 0.015 / SERVO_TICK_S;
        assert!(
            lag > 0.5 * v * SERVO_TIME_CONSTANT_S && lag < v * (SERVO_TIME_CONSTANT_S + SERVO_TICK_S),
            "{lag}"
        );
    }

    #[test]
    fn a_stream_gap_holds_leaves_servo_mode_and_reports_until_cleared() {
        let mut r = ready();
        r.apply(&servo([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
        r.stream_gap(250);
        assert!(!r.in_servo_mode());
        let s = r.status();
        assert_eq!(s.errcode, STREAM_GAP_ERRCODE);
        assert!(s.errmsg.contains("250 ms"), "{}", s.errmsg);
        assert_eq!(
            r.apply(&servo([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap_err().kind,
            ErrorKind::NotInServoMode
        );
        r.apply(&Command::ClearError).unwrap();
        assert_eq!(r.status().errcode, 0);
        // out of servo mode a gap is nothing
        r.stream_gap(1000);
        assert_eq!(r.status().errcode, 0);
    }

    proptest::proptest! {
        #[test]
        fn any_servo_stream_keeps_joints_within_limits_and_speeds(
            deltas in proptest::collection::vec(proptest::array::uniform6(-0.04f32..0.04), 1..60),
            dts in proptest::collection::vec(0.0f32..0.02, 60),
        ) {
            let mut r = ready();
            let mut target = [0.0f32; 6];
            for (d, dt) in deltas.iter().zip(dts.iter()) {
                let mut next = target;
                for i in 0..6 {
                    next[i] += d[i];
                }
                let before = r.clone();
                let accepted = r.apply(&servo(next)).is_ok();
                // the simple reference: accepted iff within limits and within the speed over 8 ms
                let ok = JAKA_ZU3.joints.iter().enumerate().all(|(i, j)| {
                    (j.lower_rad..=j.upper_rad).contains(&next[i])
                        && (next[i] - target[i]).abs() / SERVO_TICK_S <= j.velocity_rad_s * (1.0 + SPEED_SLACK)
                });
                proptest::prop_assert_eq!(accepted, ok);
                if accepted {
                    target = next;
                } else {
                    proptest::prop_assert_eq!(r.setpoint(), before.setpoint());
                }
                let q0 = r.joints();
                r.advance(*dt);
                for (i, j) in JAKA_ZU3.joints.iter().enumerate() {
                    let q = r.joints().rad[i];
                    proptest::prop_assert!((j.lower_rad..=j.upper_rad).contains(&q));
                    proptest::prop_assert!((q - q0.rad[i]).abs() <= j.velocity_rad_s * dt + 1e-6);
                }
            }
        }
    }
}
