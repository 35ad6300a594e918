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
    if best.is_finite() {
        best
    } else {
        (q + theta).clamp(lo, hi) - q
    }
}

/// Turns joint `j` of `q` by `theta` (or its equivalent, see [`limited_turn`]),
/// keeping it within its limits exactly; returns the turn actually made.
pub(crate) fn turn_joint(chain: &Chain, q: &mut JointVector, j: usize, theta: f32) -> f32 {
    let (lo, hi) = (chain.lower_rad()[j], chain.upper_rad()[j]);
    let old = q.rad[j];
    let new = (old + limited_turn(old, theta, lo, hi)).clamp(lo, hi);
    q.rad[j] = new;
    new - old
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
    if lever < MIN_LEVER_SQ {
        None
    } else {
        Some(libm::atan2f(num, den))
    }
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
        let d = turn_joint(chain, q, j, theta);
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
    turn_joint(chain, q, j, theta);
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
    if s < 1e-7 {
        return (down, x_flat);
    }
    let tilt = libm::atan2f(s, down.dot(z_now).clamp(-1.0, 1.0));
    let k = axis / s;
    let tilt = tilt.min(goal.max_tilt_rad).min(PI);
    let (st, ct) = libm::sincosf(tilt);
    (turn(&down, &k, st, ct), turn(&x_flat, &k, st, ct))
}

/// Index of the first wrist joint (joint 4): joints 4 and 5 hold the tool
/// axis, joint 6 the yaw; joints 1 to 3 place the TCP.
const WRIST: usize = 3;

/// Turns `q`'s wrist so the tool axes match the goal: joints 4 and 5 bring
/// the tool z axis onto the goal axis (two rotations carrying one direction
/// onto another: Paden-Kahan subproblem 2, the solution with the smaller
/// turns), then joint 6 brings the tool x axis onto the goal yaw (the end-joint
/// regulation of Algorithm 1).
pub(crate) fn regulate_wrist(chain: &Chain, q: &mut JointVector, goal: &ToolDownGoal) {
    let f = chain.forward(q);
    let (z_goal, _) = goal_axes(&f.tcp.z_axis(), goal);
    let w1 = f.axes[WRIST];
    let w2 = f.axes[WRIST + 1];
    let p = f.tcp.z_axis();
    if let Some((t1, t2)) = two_axis_turn(&w1, &w2, &p, &z_goal, q, chain) {
        turn_joint(chain, q, WRIST, t1);
        turn_joint(chain, q, WRIST + 1, t2);
    }
    let f = chain.forward(q);
    let (_, x_goal) = goal_axes(&f.tcp.z_axis(), goal);
    let j = WRIST + 2;
    let a = f.axes[j];
    if let Some(theta) = best_turn(&a, &[(f.tcp.x_axis(), x_goal, 1.0)]) {
        turn_joint(chain, q, j, theta);
    }
}

/// Turns `(t1, t2)` about `w1` then (first) `w2` carrying direction `p` onto
/// `target`, within the limits of the two wrist joints; the candidate with
/// the smaller total turn wins. `None` when the axes are parallel.
fn two_axis_turn(
    w1: &Vector3<f32>,
    w2: &Vector3<f32>,
    p: &Vector3<f32>,
    target: &Vector3<f32>,
    q: &JointVector,
    chain: &Chain,
) -> Option<(f32, f32)> {
    let d = w1.dot(w2);
    let denom = d * d - 1.0;
    let cross = w1.cross(w2);
    let cn2 = cross.norm_squared();
    if denom.abs() < 1e-6 || cn2 < 1e-6 {
        return None;
    }
    let alpha = (d * w2.dot(p) - w1.dot(target)) / denom;
    let beta = (d * w1.dot(target) - w2.dot(p)) / denom;
    let g2 = (p.norm_squared() - alpha * alpha - beta * beta - 2.0 * alpha * beta * d) / cn2;
    let g = if g2 > 0.0 { libm::sqrtf(g2) } else { 0.0 };
    let (lo1, hi1) = (chain.lower_rad()[WRIST], chain.upper_rad()[WRIST]);
    let (lo2, hi2) = (chain.lower_rad()[WRIST + 1], chain.upper_rad()[WRIST + 1]);
    let mut best: Option<(f32, f32)> = None;
    for sign in [1.0, -1.0] {
        let c = w1 * alpha + w2 * beta + cross * (sign * g);
        let (Some(t2), Some(t1)) = (best_turn(w2, &[(*p, c, 1.0)]), best_turn(w1, &[(c, *target, 1.0)])) else {
            continue;
        };
        let t1 = limited_turn(q.rad[WRIST], t1, lo1, hi1);
        let t2 = limited_turn(q.rad[WRIST + 1], t2, lo2, hi2);
        if best.is_none_or(|(b1, b2)| t1.abs() + t2.abs() < b1.abs() + b2.abs()) {
            best = Some((t1, t2));
        }
    }
    best
}

/// Over-relaxation of the arm joints' CCD turns in the full-pose sweep: each
/// turn is this multiple of the greedy one. Plain CCD (1.0) creeps towards
/// the solution along the elbow's valley; 1.6 cut the median arm sweeps from
/// 144 to 24 on the bench workspace with the same success (measured with
/// `rt-core/examples/ik_stats.rs`, 2000 targets, 1.0 to 1.8 tried).
const ARM_RELAXATION: f32 = 1.6;

/// Arm sweeps run inside one full-pose sweep, at most.
pub(crate) const ARM_SWEEPS: u32 = 24;

/// One sweep of the full-pose variant: up to [`ARM_SWEEPS`] CCD sweeps of the
/// arm joints (3, 2, 1) for the position, then one regulation of the wrist
/// back to the goal orientation. Returns the arm sweeps used.
///
/// A turn of an arm joint whose axis is parallel to joint 4's is undone in
/// orientation by the regulation, which leaves the wrist-to-TCP offset as it
/// was: such a joint therefore aims joint 4's origin at (its place + the TCP
/// error), so that after the regulation the TCP lands where the turn meant it
/// to. Other arm joints turn the TCP with them. When a tilt is allowed the
/// whole tool turns with every arm joint, so the tilt can lend reach.
///
/// The arm sweeps need no forward pass: turning joint `j` turns the origins
/// and axes of the joints after it, the wrist origin and the TCP, and those
/// are tracked directly.
pub(crate) fn pose_sweep(chain: &Chain, q: &mut JointVector, goal: &ToolDownGoal, tolerance_m: f32) -> u32 {
    let f = chain.forward(q);
    let mut tcp = f.tcp.t;
    let mut wrist = f.joints[WRIST].t;
    let mut axes = [f.axes[0], f.axes[1], f.axes[2]];
    let mut origins = [f.joints[0].t, f.joints[1].t, f.joints[2].t];
    let a_wrist = f.axes[WRIST];
    let offset_kept = goal.max_tilt_rad <= 0.0;
    let mut parallel = [false; WRIST];
    for (p, a) in parallel.iter_mut().zip(axes.iter()) {
        *p = offset_kept && a.cross(&a_wrist).norm_squared() < 1e-8;
    }
    let mut used = 0;
    let goal_tol_sq = (0.25 * tolerance_m) * (0.25 * tolerance_m);
    let mut best_sq = f32::INFINITY;
    let mut idle = 0;
    loop {
        let err_sq = (goal.position - tcp).norm_squared();
        if err_sq <= goal_tol_sq || used >= ARM_SWEEPS {
            break;
        }
        // a stretched arm or a limit: the arm sweeps stop gaining, leave it to the caller
        if err_sq < 0.94 * best_sq {
            best_sq = err_sq;
            idle = 0;
        } else {
            idle += 1;
            if idle >= 3 {
                break;
            }
        }
        used += 1;
        for j in (0..WRIST).rev() {
            let a = axes[j];
            let o = origins[j];
            let err = goal.position - tcp;
            let pair = if parallel[j] {
                (wrist - o, wrist + err - o, 1.0)
            } else {
                (tcp - o, goal.position - o, 1.0)
            };
            let Some(theta) = best_turn(&a, &[pair]) else { continue };
            let d = turn_joint(chain, q, j, theta * ARM_RELAXATION);
            if d == 0.0 {
                continue;
            }
            let (s, c) = libm::sincosf(d);
            let wrist_new = o + turn(&(wrist - o), &a, s, c);
            tcp = if parallel[j] {
                tcp + (wrist_new - wrist)
            } else {
                o + turn(&(tcp - o), &a, s, c)
            };
            wrist = wrist_new;
            for k in j + 1..WRIST {
                origins[k] = o + turn(&(origins[k] - o), &a, s, c);
                axes[k] = turn(&axes[k], &a, s, c);
            }
        }
    }
    regulate_wrist(chain, q, goal);
    used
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
