//! Joint velocity and acceleration limits: what the controller's time
//! parameterisation plans within and what its guard enforces on every setpoint.

use crate::joints::JOINT_COUNT;
use crate::robot_model::RobotModel;

/// Per-joint velocity and acceleration limits.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct MotionLimits {
    /// Largest joint speed, radians per second.
    pub velocity_rad_s: [f32; JOINT_COUNT],
    /// Largest joint acceleration (and deceleration), radians per second squared.
    pub acceleration_rad_s2: [f32; JOINT_COUNT],
}

/// The JAKA Zu3's limits. Velocities: the URDF's (3.14 rad/s for joints 1-3,
/// 3.84 for 4-6), equal to libjaka's joint speed bounds (180 and 220 deg/s;
/// docs/cell-facts.md, "Motion limits"). Accelerations: no public source
/// gives them, so these are chosen, conservatively (a full-speed stop of joint 1
/// takes 0.31 s): measure them on the cell and replace.
// the URDF writes 3.14 where pi is meant; the limits keep its digits
#[allow(clippy::approx_constant)]
pub const JAKA_ZU3_MOTION_LIMITS: MotionLimits = MotionLimits {
    velocity_rad_s: [3.14, 3.14, 3.14, 3.84, 3.84, 3.84],
    acceleration_rad_s2: [10.0, 10.0, 10.0, 15.0, 15.0, 15.0],
};

/// Why a set of limits was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum MotionLimitsError {
    /// A velocity limit is not a positive finite number (joint index, 0-based).
    Velocity(u8),
    /// An acceleration limit is not a positive finite number (joint index, 0-based).
    Acceleration(u8),
}

impl core::fmt::Display for MotionLimitsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::Velocity(j) => write!(f, "joint {} velocity limit must be positive and finite", j + 1),
            Self::Acceleration(j) => write!(f, "joint {} acceleration limit must be positive and finite", j + 1),
        }
    }
}

impl core::error::Error for MotionLimitsError {}

impl MotionLimits {
    /// The model's velocity limits with the given accelerations.
    pub fn from_model(model: &RobotModel, acceleration_rad_s2: [f32; JOINT_COUNT]) -> Self {
        let mut velocity_rad_s = [0.0; JOINT_COUNT];
        for (v, j) in velocity_rad_s.iter_mut().zip(model.joints.iter()) {
            *v = j.velocity_rad_s;
        }
        Self {
            velocity_rad_s,
            acceleration_rad_s2,
        }
    }

    /// Checks every limit is positive and finite.
    pub fn validate(&self) -> Result<(), MotionLimitsError> {
        for j in 0..JOINT_COUNT {
            let v = self.velocity_rad_s[j];
            if !(v.is_finite() && v > 0.0) {
                return Err(MotionLimitsError::Velocity(j as u8));
            }
            let a = self.acceleration_rad_s2[j];
            if !(a.is_finite() && a > 0.0) {
                return Err(MotionLimitsError::Acceleration(j as u8));
            }
        }
        Ok(())
    }

    /// These limits scaled: velocities by `velocity_scale`, accelerations by
    /// `acceleration_scale` (each clamped into (0, 1]; a non-finite scale counts as 1).
    pub fn scaled(&self, velocity_scale: f32, acceleration_scale: f32) -> Self {
        let clamp = |s: f32| if s.is_finite() && s > 0.0 { s.min(1.0) } else { 1.0 };
        let (sv, sa) = (clamp(velocity_scale), clamp(acceleration_scale));
        let mut out = *self;
        for j in 0..JOINT_COUNT {
            out.velocity_rad_s[j] *= sv;
            out.acceleration_rad_s2[j] *= sa;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::JAKA_ZU3;

    #[test]
    fn the_jaka_limits_are_valid_and_match_the_model_velocities() {
        assert_eq!(JAKA_ZU3_MOTION_LIMITS.validate(), Ok(()));
        let m = MotionLimits::from_model(&JAKA_ZU3, JAKA_ZU3_MOTION_LIMITS.acceleration_rad_s2);
        assert_eq!(m, JAKA_ZU3_MOTION_LIMITS);
    }

    #[test]
    fn zero_nan_and_negative_limits_are_refused_naming_the_joint() {
        let mut m = JAKA_ZU3_MOTION_LIMITS;
        m.velocity_rad_s[2] = 0.0;
        assert_eq!(m.validate(), Err(MotionLimitsError::Velocity(2)));
        let mut m = JAKA_ZU3_MOTION_LIMITS;
        m.acceleration_rad_s2[5] = f32::NAN;
        assert_eq!(m.validate(), Err(MotionLimitsError::Acceleration(5)));
    }

    #[test]
    fn scaling_never_raises_a_limit() {
        let m = JAKA_ZU3_MOTION_LIMITS.scaled(2.0, f32::NAN);
        assert_eq!(m, JAKA_ZU3_MOTION_LIMITS);
        let h = JAKA_ZU3_MOTION_LIMITS.scaled(0.5, 0.25);
        assert_eq!(h.velocity_rad_s[0], 1.57);
        assert_eq!(h.acceleration_rad_s2[3], 3.75);
    }
}
