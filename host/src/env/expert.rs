//! A scripted teacher for the trainer's behavioural-cloning term (as
//! ML-Agents' `behavioral_cloning` option): of the 729 joint moves, the one
//! that lowers a funnel cost most among those the twin finds collision-free
//! and within limits; stays when none improves. About 150 us a call (729
//! forward kinematics), not optimal: the policy learns from it early and
//! PPO takes over as its weight anneals to zero.
//!
//! Costs (metres): approach and grab lead the TCP to the cube centre
//! through a funnel, `3 h + |z - z_aim| + 0.15 O_gt`, with `h` the
//! horizontal distance and `z_aim` the cube centre over the cube, rising
//! 4 mm per mm away up to where the fingertips clear the obstacles; place
//! leads the TCP to its release point above the place target the same way.
//! Gripper: open in approach, closed once the grab condition holds in grab,
//! closed in place.

use twinarm_shared::{JOINT_COUNT, JOINT_STEP_RAD, JointVector};

use super::curriculum::Curriculum;
use super::env::{ACTION_SLOTS, Env};
use super::reward::{d_gt_m, grab_condition, o_gt_rad};
use crate::twin::{Grasp, TwinState};

/// Height (TCP) where the fingertips clear the obstacles when approaching, metres.
const SAFE_Z_APPROACH_M: f32 = 0.13;
/// Height (TCP) where the held cube clears the obstacles when placing, metres.
const SAFE_Z_PLACE_M: f32 = 0.16;

/// Joint moves: every joint -1, 0 or +1 degree.
const CANDIDATES: u32 = 729;

/// `q` moved by move `code` (base-3 digits, joint 1 first: 0 = -1 degree, 1 = stay, 2 = +1).
fn apply(q: &JointVector, code: u32) -> JointVector {
    let mut p = *q;
    let mut n = code;
    for v in p.rad.iter_mut() {
        *v += ((n % 3) as f32 - 1.0) * JOINT_STEP_RAD;
        n /= 3;
    }
    p
}

/// The teacher's action for the environment's current state.
pub fn expert_action(env: &Env) -> [u8; ACTION_SLOTS] {
    let pool = env.pool();
    let task = &pool.tasks()[env.task_index()];
    let twin = pool.twin(task);
    let chain = twin.chain();
    let s = env.snapshot();
    let c = env.spec().curriculum;
    let q = *env.joints();
    let (aim, safe_z, orient) = match c {
        Curriculum::Approach | Curriculum::Grab => (s.target_m, SAFE_Z_APPROACH_M, 0.15),
        Curriculum::Place => {
            let mut p = s.place_m;
            p[2] += pool.geometry().grasp_z_m - pool.cell().cube_size_m[2] / 2.0;
            (p, SAFE_Z_PLACE_M, 0.0)
        }
    };
    let cost = |q: &JointVector| {
        let t = chain.tcp(q);
        let h = ((t.t.x - aim[0]).powi(2) + (t.t.y - aim[1]).powi(2)).sqrt();
        let z_aim = aim[2] + (4.0 * h).min((safe_z - aim[2]).max(0.0));
        let o = if orient > 0.0 {
            orient * o_gt_rad(&t.r, s.target_yaw_rad)
        } else {
            0.0
        };
        3.0 * h + (t.t.z - z_aim).abs() + o
    };
    let here = cost(&q);
    let tcp_now = chain.tcp(&q);
    let condition = grab_condition(
        &env.spec().config.grab,
        d_gt_m(&tcp_now.t, &s.target_m),
        o_gt_rad(&tcp_now.r, s.target_yaw_rad),
    );
    let mut a = [1u8; ACTION_SLOTS];
    a[JOINT_COUNT] = match c {
        Curriculum::Approach => 0,
        Curriculum::Grab => u8::from(condition || env.holding()),
        Curriculum::Place => 1,
    };
    if c == Curriculum::Grab && condition {
        return a; // close where it is
    }
    let held = if env.holding() {
        match twin.attach_cube(&task.q_grasp(), task.cube.id) {
            Ok(h) => Some(h.with_resting(true)),
            Err(_) => return a,
        }
    } else {
        None
    };
    let opening = match held {
        Some(_) => pool.cell().cube_size_m[0],
        None if env.gripper_closed() => 0.0,
        None => pool.geometry().approach_opening_m,
    };
    // every joint move (3^6), best first; the first collision-free one that improves
    let mut cands: Vec<(f32, u32)> = (0..CANDIDATES)
        .map(|code| (cost(&apply(&q, code)), code))
        .filter(|&(v, _)| v < here - 1e-6)
        .collect();
    cands.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    for (_, code) in cands {
        let p = apply(&q, code);
        if !chain.within_limits(&p) {
            continue;
        }
        let grasp = match held {
            Some(h) => Grasp::Holding(h),
            None => Grasp::AtCube(task.cube.id),
        };
        let state = TwinState::new(p, opening).with_grasp(grasp);
        if matches!(twin.collides(&state), Ok(None)) {
            let mut n = code;
            for v in a.iter_mut().take(JOINT_COUNT) {
                *v = (n % 3) as u8;
                n /= 3;
            }
            break;
        }
    }
    a
}
