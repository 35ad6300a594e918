//! The bounds a run is held to: on the emulated link, how far the emulator's
//! first-order servo lags behind what it is told, at the fastest speed the
//! controller plans with; on a controller at `tcp://`, the robot model's own
//! bound (`servo.following_error_rad` of the robot file), never the
//! emulator's constant.

use twinarm_shared::RobotModel;

use crate::jaka::sim_robot::SERVO_TIME_CONSTANT_S;

/// The fastest joint speed the controller plans with, rad/s.
fn fastest_planned_rad_s(model: &RobotModel) -> f32 {
    let scale = twinarm_rt_core::ControllerConfig::default().velocity_scale;
    model.joints.iter().map(|j| j.velocity_rad_s).fold(0.0, f32::max) * scale
}

/// Largest distance the emulator's servo lags behind a path it follows,
/// radians: the fastest planned joint speed times its time constant plus one
/// servo period.
pub fn tracking_bound_rad(model: &RobotModel, period_ms: u32) -> f32 {
    fastest_planned_rad_s(model) * (SERVO_TIME_CONSTANT_S + period_ms as f32 * 1e-3)
}

/// The core's following-error bound on this link, radians: measured joints
/// lag the setpoint by the servo's lag at the fastest planned speed plus
/// [`TRANSPORT_PERIODS`] servo periods.
pub fn following_error_bound_rad(model: &RobotModel, period_ms: u32) -> f32 {
    fastest_planned_rad_s(model) * (SERVO_TIME_CONSTANT_S + TRANSPORT_PERIODS * period_ms as f32 * 1e-3)
}

/// Servo periods between a setpoint and its measurement on the emulator:
/// the controller's jitter buffer (one cycle, `jaka::servo_cycle`), the
/// status stream's period, the relay and the core's step.
pub const TRANSPORT_PERIODS: f32 = 4.0;

/// The core's following-error bound for a run and where it comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct FollowingErrorBound {
    /// The bound, radians.
    pub rad: f32,
    /// Where it comes from, for the report.
    pub source: String,
}

impl FollowingErrorBound {
    /// The bound on the emulator this process started: from its servo model
    /// ([`following_error_bound_rad`]).
    pub fn emulator(model: &RobotModel, period_ms: u32) -> Self {
        Self {
            rad: following_error_bound_rad(model, period_ms),
            source: format!(
                "the emulator's servo model: its {:.0} ms lag plus {TRANSPORT_PERIODS} periods at the fastest planned speed",
                SERVO_TIME_CONSTANT_S * 1000.0
            ),
        }
    }

    /// The bound on a controller at `tcp://`: the robot model's.
    pub fn controller(model: &RobotModel) -> Self {
        Self {
            rad: model.servo.following_error_rad,
            source: "the robot model's servo.following_error_rad (assets/robot/jaka_zu3.toml: chosen, not measured)"
                .into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bounds_are_the_lag_at_the_fastest_planned_speed() {
        let m = twinarm_shared::JAKA_ZU3;
        // 3.84 rad/s x 0.5 x (20 + 8) ms, and x (20 + 32) ms
        assert!((tracking_bound_rad(&m, 8) - 3.84 * 0.5 * 0.028).abs() < 1e-4);
        assert!((following_error_bound_rad(&m, 8) - 3.84 * 0.5 * 0.052).abs() < 1e-4);
        assert!(following_error_bound_rad(&m, 8) > tracking_bound_rad(&m, 8));
    }

    #[test]
    fn a_controller_at_tcp_gets_the_robot_models_bound_not_the_emulators() {
        let m = twinarm_shared::JAKA_ZU3;
        let b = FollowingErrorBound::controller(&m);
        assert_eq!(b.rad, m.servo.following_error_rad);
        assert!(b.source.contains("servo.following_error_rad"), "{}", b.source);
        assert_ne!(b.rad, FollowingErrorBound::emulator(&m, 8).rad);
    }
}
