//! Cyclic coordinate descent sweeps: the paper's Algorithm 1 (position, then
//! end-joint regulation) and its full-pose variant (position, tool axis and yaw).
//!
//! A sweep visits the joints from the last to the first. Joint `j`'s world
//! axis and origin depend only on joints before it, so one forward pass per
//! sweep is enough: after turning joint `j`, the tracked end-effector points
//! and vectors are turned about joint `j`'s axis, and the next joint down
//! sees them where they now are.

use core::f32::consts::{PI, TAU};

use nalgebra::Vector3;
use twinarm_shared::{JOINT_COUNT, JointVector};

use crate::kinematics::Chain;
use crate::yaw::{tool_yaw_and_tilt_rad, wrap_pi};

/// Products of lever arms below this (m^2) leave a joint alone: its axis
/// passes through the point, so turning it cannot move the point.
const MIN_LEVER_SQ: f32 = 1e-12;

/// The smallest turn equivalent to `theta` (modulo a full turn) that keeps
/// `q + turn` within `[lo, hi]`; if none does, the turn to the nearer limit.
pub(crate) fn limited_turn(q: f32, theta: f32, lo: f32, hi: f32) -> f32 {
    let mut best = f32::INFINITY;
    for cand in [theta, theta - TAU, theta + TAU] {
        let to = q + cand;
        if to >= lo && to <= hi && cand.abs() < best.abs() {
            best = cand;
        }
    }
    if best.is_finite() { best } else { (q + theta).clamp(lo, hi) - q }
}

/// `v` turned about unit axis `a` by the angle with sine `s` and cosine `c`.
fn turn(v: &Vector3<f32>, a: &Vector3<f32>, s: f32, c: f32) -> Vector3<f32> {
    v * c + a.cross(v) * s + a * (a.dot(v) * (1.0 - c))
}

/// The angle about `a` that best turns the weighted vectors `u[k]` onto `v[k]`
/// (closed form: maximises the sum of weighted dot products), or `None` when
/// no pair has a lever about the axis.
fn best_turn(a: &Vector3<f32>, pairs: &[(Vector3<f32>, Vector3<f32>, f32)]) -> Option<f32> {
    let mut num = 0.0;
    let mut den = 0.0;
    let mut lever = 0.0;
    for (u, v, w) in pairs {
        let au = a.dot(u);
        let av = a.dot(v);
        num += w * a.dot(&u.cross(v));
        den += w * (u.dot(v) - au * av);
        lever += w * (u.norm_squared() - au * au) * (v.norm_squared() - av * av);
    }
    if lever < MIN_LEVER_SQ { None } else { Some(libm::atan2f(num, den)) }
}

/// One sweep of Algorithm 1 (lines 3-10): every joint, last to first, turns
/// so that its joint-to-TCP vector points at the target as closely as its
/// axis allows, within its limits.
pub(crate) fn position_sweep(chain: &Chain, q: &mut JointVector, target: &Vector3<f32>) {
    let f = chain.forward(q);
    let mut tcp = f.tcp.t;
    for j in (0..JOINT_COUNT).rev() {
        let a = f.axes[j];
        let o = f.joints[j].t;
        let pair = [(tcp - o, target - o, 1.0)];
        let Some(theta) = best_turn(&a, &pair) else { continue };
        let d = limited_turn(q.rad[j], theta, chain.lower_rad()[j], chain.upper_rad()[j]);
        q.rad[j] += d;
        let (s, c) = libm::sincosf(d);
        tcp = o + turn(&(tcp - o), &a, s, c);
    }
}

/// The end-joint regulation of Algorithm 1 (lines 12-13): turn the last joint
/// so the tool's yaw equals `yaw_rad`. Does nothing when the last joint's
/// axis is too far from vertical for yaw to mean anything (beyond 60 degrees).
pub(crate) fn regulate_end_joint(chain: &Chain, q: &mut JointVector, yaw_rad: f32) {
    let j = JOINT_COUNT - 1;
    let f = chain.forward(q);
    let vertical = f.axes[j].z;
    if vertical.abs() < 0.5 {
        return;
    }
    let (yaw, _) = tool_yaw_and_tilt_rad(&f.tcp.r);
    // turning about an axis pointing down changes the yaw the other way
    let theta = wrap_pi(yaw_rad - yaw) * vertical.signum();
    let d = limited_turn(q.rad[j], theta, chain.lower_rad()[j], chain.upper_rad()[j]);
    q.rad[j] += d;
}

/// Orientation goal of the full-pose variant.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ToolDownGoal {
    /// TCP position, metres.
    pub position: Vector3<f32>,
    /// Tool yaw, radians.
    pub yaw_rad: f32,
    /// Largest accepted angle between the tool axis and straight down, radians.
    pub max_tilt_rad: f32,
    /// Weight of the orientation terms, as the square of a lever length (m^2).
    pub orientation_weight_m2: f32,
}

/// The target tool z and x axes for the current tool z axis: straight down
/// when no tilt is allowed, else the current axis pulled into the cone; x is
/// the goal yaw carried by the same swing.
pub(crate) fn goal_axes(z_now: &Vector3<f32>, goal: &ToolDownGoal) -> (Vector3<f32>, Vector3<f32>) {
    let down = Vector3::new(0.0, 0.0, -1.0);
    let (sy, cy) = libm::sincosf(goal.yaw_rad);
    let x_flat = Vector3::new(cy, sy, 0.0);
    if goal.max_tilt_rad <= 0.0 {
        return (down, x_flat);
    }
    let axis = down.cross(z_now);
    let s = axis.norm();
    let tilt = libm::atan2f(s, down.dot(z_now).clamp(-1.0, 1.0));
    if s < 1e-7 {
        return (down, x_flat);
    }
    let k = axis / s;
    let tilt = tilt.min(goal.max_tilt_rad).min(PI);
    let (st, ct) = libm::sincosf(tilt);
    (turn(&down, &k, st, ct), turn(&x_flat, &k, st, ct))
}

/// One sweep of the full-pose variant: every joint, last to first, takes the
/// turn that best brings the TCP to the goal and the tool axes to the goal
/// axes at once (weighted least squares over the three, closed form per joint).
pub(crate) fn pose_sweep(chain: &Chain, q: &mut JointVector, goal: &ToolDownGoal) {
    let f = chain.forward(q);
    let mut tcp = f.tcp.t;
    let mut z = f.tcp.z_axis();
    let mut x = f.tcp.x_axis();
    let (z_goal, x_goal) = goal_axes(&z, goal);
    let w = goal.orientation_weight_m2;
    for j in (0..JOINT_COUNT).rev() {
        let a = f.axes[j];
        let o = f.joints[j].t;
        let pairs = [(tcp - o, goal.position - o, 1.0), (z, z_goal, w), (x, x_goal, w)];
        let Some(theta) = best_turn(&a, &pairs) else { continue };
        let d = limited_turn(q.rad[j], theta, chain.lower_rad()[j], chain.upper_rad()[j]);
        q.rad[j] += d;
        let (s, c) = libm::sincosf(d);
        tcp = o + turn(&(tcp - o), &a, s, c);
        z = turn(&z, &a, s, c);
        x = turn(&x, &a, s, c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limited_turn_takes_the_short_way_within_limits() {
        assert!((limited_turn(0.0, 0.5, -1.0, 1.0) - 0.5).abs() < 1e-7);
        // going +3 would leave [-1, 3.5]... from 3.0, +1 is outside, -2pi+1 too: clamp
        assert!((limited_turn(3.0, 1.0, -1.0, 3.5) - 0.5).abs() < 1e-6);
        // the wrapped equivalent is used when the direct turn leaves the range
        let d = limited_turn(6.0, 0.5, -6.28, 6.28);
        assert!((d - (0.5 - TAU)).abs() < 1e-5, "{d}");
    }

    #[test]
    fn best_turn_aligns_a_single_pair_exactly() {
        let a = Vector3::z();
        let u = Vector3::new(1.0, 0.0, 0.3);
        let v = Vector3::new(0.0, 2.0, -0.1);
        let t = best_turn(&a, &[(u, v, 1.0)]).unwrap();
        assert!((t - core::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert!(best_turn(&a, &[(Vector3::z(), v, 1.0)]).is_none());
    }
}
