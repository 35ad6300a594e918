//! The last line of defence: every setpoint the controller emits is checked
//! against the joint limits and, relative to the two setpoints before it,
//! against the velocity and acceleration limits. The time parameterisation
//! plans within the limits, so the guard never acts unless something upstream
//! is wrong; when it does, it clamps and reports which joint.

use twinarm_shared::{JOINT_COUNT, JointVector, MotionLimits};

use crate::kinematics::Chain;

/// Relative slack on the velocity and acceleration checks (float rounding of the profile).
const RELATIVE_SLACK: f32 = 1e-3;
/// Absolute slack, radians per step: the f32 rounding of setpoints (an ulp
/// is 4.8e-7 rad at 4-8 rad; a second difference spans three roundings).
const ABSOLUTE_SLACK_RAD: f32 = 2e-6;

/// The guard's memory: the last two setpoints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SetpointGuard {
    last: JointVector,
    velocity_step: [f32; JOINT_COUNT],
}

impl SetpointGuard {
    /// A guard for an arm standing at `q`.
    pub(crate) fn at_rest(q: JointVector) -> Self {
        Self {
            last: q,
            velocity_step: [0.0; JOINT_COUNT],
        }
    }

    /// The last setpoint let through.
    pub(crate) fn last(&self) -> &JointVector {
        &self.last
    }

    /// Checks `next`; returns the setpoint to emit (`next`, or a clamped one)
    /// and the first joint that had to be clamped.
    pub(crate) fn pass(
        &mut self,
        next: &JointVector,
        chain: &Chain,
        limits: &MotionLimits,
        dt_s: f32,
    ) -> (JointVector, Option<u8>) {
        let mut out = *next;
        let mut clamped = None;
        for j in 0..JOINT_COUNT {
            let vmax = limits.velocity_rad_s[j] * dt_s * (1.0 + RELATIVE_SLACK) + ABSOLUTE_SLACK_RAD;
            let amax = limits.acceleration_rad_s2[j] * dt_s * dt_s * (1.0 + RELATIVE_SLACK) + ABSOLUTE_SLACK_RAD;
            let prev = self.last.rad[j];
            let v = if out.rad[j].is_finite() { out.rad[j] - prev } else { 0.0 };
            let lo = self.velocity_step[j] - amax;
            let hi = self.velocity_step[j] + amax;
            let vc = v.clamp(lo.max(-vmax), hi.min(vmax));
            // untouched, the setpoint passes bit for bit: `prev + (next - prev)`
            // can differ from `next` by an ulp in f32
            let mut q = if vc == v && out.rad[j].is_finite() {
                out.rad[j]
            } else {
                clamped.get_or_insert(j as u8);
                prev + vc
            };
            let (lower, upper) = (chain.lower_rad()[j], chain.upper_rad()[j]);
            if !(q >= lower && q <= upper) {
                q = q.clamp(lower, upper);
                clamped.get_or_insert(j as u8);
            }
            self.velocity_step[j] = q - prev;
            out.rad[j] = q;
        }
        self.last = out;
        (out, clamped)
    }

    /// Forgets the motion: the arm stands at `q` (after a stop, or a reset while idle).
    pub(crate) fn reset(&mut self, q: JointVector) {
        *self = Self::at_rest(q);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinarm_shared::{JAKA_ZU3, JAKA_ZU3_MOTION_LIMITS};

    #[test]
    fn a_jump_is_clamped_to_one_acceleration_step_and_reported() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let mut g = SetpointGuard::at_rest(JointVector::ZERO);
        let next = JointVector::from_rad([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let (q, c) = g.pass(&next, &chain, &JAKA_ZU3_MOTION_LIMITS, 0.008);
        assert_eq!(c, Some(0));
        assert!(q.rad[0] > 0.0 && q.rad[0] <= 10.0 * 0.008 * 0.008 * 1.001 + 2e-6);
    }

    #[test]
    fn a_small_move_passes_untouched_and_nan_does_not() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let mut g = SetpointGuard::at_rest(JointVector::ZERO);
        let next = JointVector::from_rad([1e-4, 0.0, 0.0, 0.0, 0.0, -1e-4]);
        assert_eq!(g.pass(&next, &chain, &JAKA_ZU3_MOTION_LIMITS, 0.008), (next, None));
        let mut bad = next;
        bad.rad[3] = f32::NAN;
        let (q, c) = g.pass(&bad, &chain, &JAKA_ZU3_MOTION_LIMITS, 0.008);
        assert_eq!(c, Some(3));
        assert!(q.is_finite());
    }

    #[test]
    fn a_setpoint_within_the_limits_passes_bit_for_bit() {
        // in f32, -0.00020603026 + (-8.303027e-5 - -0.00020603026) != -8.303027e-5
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let prev = JointVector::from_rad([-0.000_206_030_26, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let next = JointVector::from_rad([-8.303_027e-5, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_ne!(prev.rad[0] + (next.rad[0] - prev.rad[0]), next.rad[0]);
        let mut g = SetpointGuard::at_rest(prev);
        assert_eq!(g.pass(&next, &chain, &JAKA_ZU3_MOTION_LIMITS, 0.008), (next, None));
    }
}
