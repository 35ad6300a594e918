//! Time parameterisation of one straight joint-space line, rest to rest: a
//! synchronised trapezoid (or triangle) in the path parameter `s` in [0, 1],
//! stretched to a whole number of servo periods, so every joint stays within
//! its velocity and acceleration limits and the line lands on its end exactly.
//!
//! Sampled at the servo period, the bounds hold for the setpoints too: a step
//! moves joint j by at most `d_j * V * dt <= v_j * dt`, and the second
//! difference of a C1 profile whose second derivative is bounded by `A` is
//! at most `A * dt^2` (also across the rest before and after the line).

use twinarm_shared::{JOINT_COUNT, JointVector, MotionLimits};

/// A line from `from` to `to` and its timing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct LineProfile {
    from: JointVector,
    to: JointVector,
    /// Steps to the end (0: the line has no length).
    steps: u32,
    /// Steps taken.
    k: u32,
    /// Acceleration of `s` (1/s^2), after stretching.
    accel: f64,
    /// Peak speed of `s` (1/s), after stretching.
    peak: f64,
    /// End of the acceleration phase, seconds.
    t1_s: f64,
    /// Duration, seconds (`steps * dt`).
    total_s: f64,
    /// The servo period, seconds.
    dt_s: f64,
    /// Largest `s` acceleration the limits allow (1/s^2): the fault stop uses it.
    accel_limit: f64,
    /// The current `s` and its last increment (f64: a setpoint is rounded to
    /// f32 once, so its second differences stay within the acceleration bound
    /// up to that rounding).
    s: f64,
    ds: f64,
}

impl LineProfile {
    /// A line standing still at `q`.
    pub(crate) fn at_rest(q: JointVector) -> Self {
        Self {
            from: q,
            to: q,
            steps: 0,
            k: 0,
            accel: 0.0,
            peak: 0.0,
            t1_s: 0.0,
            total_s: 0.0,
            dt_s: 0.0,
            accel_limit: 0.0,
            s: 1.0,
            ds: 0.0,
        }
    }

    /// The fastest rest-to-rest profile from `from` to `to` within `limits`,
    /// stretched to whole periods of `dt_s`. Inputs must be finite and `dt_s > 0`.
    pub(crate) fn new(from: JointVector, to: JointVector, limits: &MotionLimits, dt_s: f32) -> Self {
        // s' <= V = min v_j / d_j, s'' <= A = min a_j / d_j
        let mut v = f64::INFINITY;
        let mut a = f64::INFINITY;
        for j in 0..JOINT_COUNT {
            let d = (f64::from(to.rad[j]) - f64::from(from.rad[j])).abs();
            if d > 0.0 {
                v = v.min(f64::from(limits.velocity_rad_s[j]) / d);
                a = a.min(f64::from(limits.acceleration_rad_s2[j]) / d);
            }
        }
        let dt_s = f64::from(dt_s);
        if !(v.is_finite() && a.is_finite() && dt_s > 0.0) {
            let mut p = Self::at_rest(to);
            p.from = from;
            return p;
        }
        // fastest: triangle when the peak speed is not reached
        let (t1, total) = if v * v / a >= 1.0 {
            let t1 = libm::sqrt(1.0 / a);
            (t1, 2.0 * t1)
        } else {
            let t1 = v / a;
            (t1, t1 + 1.0 / v)
        };
        let steps_f = libm::ceil(total / dt_s).max(1.0);
        let steps = if steps_f >= f64::from(u32::MAX) {
            u32::MAX
        } else {
            steps_f as u32
        };
        // stretch the time axis by total / stretched (<= 1): speeds and accelerations only shrink
        let stretched = f64::from(steps) * dt_s;
        let sigma = total / stretched;
        let t1_s = t1 / sigma;
        let accel = a * sigma * sigma;
        let peak = accel * t1_s;
        Self {
            from,
            to,
            steps,
            k: 0,
            accel,
            peak,
            t1_s,
            total_s: stretched,
            dt_s,
            accel_limit: a,
            s: 0.0,
            ds: 0.0,
        }
    }

    /// Steps this line takes in all.
    #[cfg(test)]
    pub(crate) fn steps(&self) -> u32 {
        self.steps
    }

    /// True when the line has been run to its end (or has no length).
    pub(crate) fn finished(&self) -> bool {
        self.k >= self.steps
    }

    /// True when `s` is not moving.
    pub(crate) fn at_rest_now(&self) -> bool {
        self.finished() || self.ds == 0.0
    }

    fn s_at(&self, t: f64) -> f64 {
        if t <= self.t1_s {
            0.5 * self.accel * t * t
        } else if t <= self.total_s - self.t1_s {
            0.5 * self.accel * self.t1_s * self.t1_s + self.peak * (t - self.t1_s)
        } else {
            let r = self.total_s - t;
            1.0 - 0.5 * self.accel * r * r
        }
    }

    fn point(&self, s: f64) -> JointVector {
        if s >= 1.0 {
            return self.to;
        }
        let mut q = self.from;
        for j in 0..JOINT_COUNT {
            let (a, b) = (f64::from(self.from.rad[j]), f64::from(self.to.rad[j]));
            q.rad[j] = (a + (b - a) * s) as f32;
        }
        q
    }

    /// The next setpoint on the nominal profile.
    pub(crate) fn advance(&mut self) -> JointVector {
        if self.finished() {
            return self.to;
        }
        self.k += 1;
        let s = if self.k >= self.steps {
            1.0
        } else {
            self.s_at(f64::from(self.k) * self.dt_s).clamp(0.0, 1.0)
        };
        self.ds = s - self.s;
        self.s = s;
        self.point(s)
    }

    /// The next setpoint of a stop along the line: `s` decelerates at the
    /// limit until it stands (never past the end).
    pub(crate) fn brake(&mut self) -> JointVector {
        if self.finished() {
            self.ds = 0.0;
            return self.point(self.s);
        }
        let dec = self.accel_limit * self.dt_s * self.dt_s;
        let ds = (self.ds - dec).max(0.0);
        self.ds = ds;
        self.s = (self.s + ds).min(1.0);
        let q = self.point(self.s);
        if ds == 0.0 {
            // stopped here: the line is over, and ends where it stands
            self.steps = self.k;
            self.to = q;
            self.s = 1.0;
        }
        q
    }
}

/// Most steps a fault stop along any line takes at these limits: the stop
/// from the peak speed `V` at deceleration `A` takes `V / (A dt)` steps, and
/// `V / A <= max_j v_j / a_j` whatever the line.
pub fn stop_bound_steps(limits: &MotionLimits, dt_s: f32) -> u32 {
    let mut worst = 0.0_f32;
    for j in 0..JOINT_COUNT {
        worst = worst.max(limits.velocity_rad_s[j] / limits.acceleration_rad_s2[j]);
    }
    let n = libm::ceilf(worst / dt_s) + 2.0;
    if n.is_finite() && n < u32::MAX as f32 {
        n as u32
    } else {
        u32::MAX
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinarm_shared::JAKA_ZU3_MOTION_LIMITS;

    #[test]
    fn a_line_lands_exactly_on_its_end_within_the_limits() {
        let a = JointVector::ZERO;
        let b = JointVector::from_rad([1.0, -0.5, 0.2, 0.0, 0.0, 2.0]);
        let dt = 0.008;
        let mut p = LineProfile::new(a, b, &JAKA_ZU3_MOTION_LIMITS, dt);
        let mut prev = a;
        let mut prev_v = [0.0_f32; JOINT_COUNT];
        let mut n = 0;
        while !p.finished() {
            let q = p.advance();
            for j in 0..JOINT_COUNT {
                let v = q.rad[j] - prev.rad[j];
                assert!(v.abs() <= JAKA_ZU3_MOTION_LIMITS.velocity_rad_s[j] * dt * (1.0 + 1e-4) + 1e-6);
                let acc = v - prev_v[j];
                assert!(acc.abs() <= JAKA_ZU3_MOTION_LIMITS.acceleration_rad_s2[j] * dt * dt * (1.0 + 1e-3) + 1e-6);
                prev_v[j] = v;
            }
            prev = q;
            n += 1;
        }
        assert_eq!(prev, b);
        assert_eq!(n, p.steps());
        // joint 6 moves 2 rad: at 3.84 rad/s and 15 rad/s^2 it needs 2/3.84 + 3.84/15 = 0.777 s
        assert_eq!(n, libm::ceilf((2.0 / 3.84 + 3.84 / 15.0) / dt) as u32);
    }

    #[test]
    fn braking_stops_within_the_bound_on_the_line() {
        let a = JointVector::ZERO;
        let b = JointVector::from_rad([3.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let dt = 0.008;
        let mut p = LineProfile::new(a, b, &JAKA_ZU3_MOTION_LIMITS, dt);
        for _ in 0..60 {
            p.advance();
        }
        let bound = stop_bound_steps(&JAKA_ZU3_MOTION_LIMITS, dt);
        let mut n = 0;
        while !p.at_rest_now() {
            let q = p.brake();
            assert!(q.rad[0] <= 3.0 && q.rad[1] == 0.0);
            n += 1;
            assert!(n <= bound);
        }
        assert!(n > 1);
    }

    #[test]
    fn a_line_of_no_length_takes_no_steps() {
        let q = JointVector::from_rad([0.1; JOINT_COUNT]);
        let p = LineProfile::new(q, q, &JAKA_ZU3_MOTION_LIMITS, 0.008);
        assert!(p.finished());
        assert_eq!(p.steps(), 0);
    }
}
