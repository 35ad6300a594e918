//! A scripted teacher for the trainer's behavioural-cloning term (as
//! ML-Agents' `behavioral_cloning` option). It is privileged: it follows
//! the task's joint-space route (the IK plan's joints, [`super::route`]),
//! stepping every joint one degree towards the next route point, a move
//! the environment would accept ([`Env::clear_at`]: within limits,
//! collision-free, the held cube not pushed into the table) and that keeps
//! [`TEACHER_BUFFER_M`] of clearance (or, within it, comes no nearer);
//! when no route move keeps it, any the environment accepts. Each check is
//! one forward kinematics and one clearance query. Only when that move is
//! blocked or there is nothing left to follow does it fall back to the
//! funnel search: of the 729 joint moves, the one that lowers a funnel
//! cost most among those the environment accepts (about 150 us); it stays
//! when none improves. `twinarm policy eval --teacher` measures it on the
//! held-out scenes: the ceiling of what cloning it can give.
//!
//! Funnel costs (metres): approach and grab lead the TCP to the cube centre
//! through a funnel, `3 h + |z - z_aim| + 0.15 O_gt`, with `h` the
//! horizontal distance and `z_aim` the cube centre over the cube, rising
//! 4 mm per mm away up to where the fingertips clear the obstacles; place
//! leads the held cube's centre (not the TCP: a tilted tool carries it
//! aside) to [`PLACE_AIM_ABOVE_M`] above its release point the same way,
//! keeping the tool upright. `h` is measured around the robot's base
//! (radial and arc length at the mean radius), so a long transfer swings
//! around the base instead of cutting across it; near the aim it is the
//! horizontal distance.
//! Gripper: open in approach; in grab, closed in the very step whose move
//! meets the grab condition (or at once when it already holds), so the
//! close label sits on the state before the grasp pose as well; closed in
//! place.

use twinarm_rt_core::{tool_yaw_and_tilt_rad, wrap_pi};
use twinarm_shared::{JOINT_COUNT, JOINT_STEP_RAD, JointVector};

use super::curriculum::Curriculum;
use super::env::{ACTION_SLOTS, Env};
use super::reward::{d_gt_m, grab_condition, o_gt_rad};
use super::route::sign_step;

/// Height (TCP) where the fingertips clear the obstacles when approaching, metres.
const SAFE_Z_APPROACH_M: f32 = 0.13;
/// Height of the held cube's centre where it clears the obstacles when placing, metres.
const SAFE_Z_PLACE_M: f32 = 0.155;
/// The place aim: this far above the release point (success allows up to
/// `place.success_height_m` above it; below it, under 2 mm of slack, the
/// cube is pushed into the table), metres.
pub const PLACE_AIM_ABOVE_M: f32 = 0.008;
/// Weight of the tool's tilt in the place cost, metres per radian.
const PLACE_TILT_M_PER_RAD: f32 = 0.15;

/// The clearance the teacher keeps while it follows the route, when a move
/// that keeps it exists (within it: a move that comes no nearer), metres.
/// Held-out teacher success (200 episodes each, approach starts with 10 mm
/// of clearance): approach / grab 100 / 100 % at 0, 5 and 8 mm, place 100 %;
/// with the funnel search held to it too, 5 mm gave 98.5 / 99.5 % (it
/// stalls). Students (adaptive approach, 0.6 M steps, normalised inputs,
/// float greedy): 81.0 % at 0 mm, 84.5 % at 5 mm with the funnel held to it;
/// with the 10 mm starts and the tool-frame obstacles, 88.5 % at 5 mm on
/// the route moves only, 81.5 % at 8 mm.
pub const TEACHER_BUFFER_M: f32 = 0.005;

/// Route points the teacher aims beyond the next one ([`super::route::Route::aim`]).
/// Held-out teacher success (approach / grab / place, 200 episodes each):
/// 0: 98 / 100 / 100 %, 2: 100 / 100 / 100 %, 4 and 8: 99 / 100 / 100 %;
/// a steadier heading also makes labels a policy can fit better (a
/// 0.6 M-step approach run: cloning loss 3.1 against 4.2 at 0).
pub const ROUTE_LOOKAHEAD: usize = 2;

/// As [`ROUTE_LOOKAHEAD`] on the place route (long: about 140 steps). With
/// 2, a joint that moves slowly along it is labelled "move" one step in
/// several, a pattern the policy cannot see; aiming further moves it
/// steadily. Teacher: 100 % at 2, 8 and 16. Adaptive place from the grab
/// weights (1 M steps, held-out greedy float / int8): 2: 72.5 / 69.0 %
/// (cloning loss 4.1, 17 timeouts); 8: 80.5 / 81.5 % (2.8, none); 16: 81.0 / 77.5 %.
pub const PLACE_ROUTE_LOOKAHEAD: usize = 8;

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

/// The horizontal distance from `p` to `aim` measured around the robot's
/// base (at the origin): radial difference and arc at the mean radius, metres.
fn around_base_m(p: [f32; 2], aim: [f32; 2]) -> f32 {
    let (r, ra) = (p[0].hypot(p[1]), aim[0].hypot(aim[1]));
    let dth = wrap_pi(p[1].atan2(p[0]) - aim[1].atan2(aim[0]));
    let arc = 0.5 * (r + ra) * dth;
    ((r - ra).powi(2) + arc * arc).sqrt()
}

/// `q` moved by the joint choices `a` (0 = -1 degree, 1 = stay, 2 = +1).
fn apply_choices(q: &JointVector, a: &[u8; JOINT_COUNT]) -> JointVector {
    let mut p = *q;
    for (v, &c) in p.rad.iter_mut().zip(a.iter()) {
        *v += (f32::from(c) - 1.0) * JOINT_STEP_RAD;
    }
    p
}

/// The teacher's action for the environment's current state.
pub fn expert_action(env: &Env) -> [u8; ACTION_SLOTS] {
    let pool = env.pool();
    let task = &pool.tasks()[env.task_index()];
    let chain = pool.twin(task).chain();
    let s = env.snapshot();
    let c = env.spec().curriculum;
    let q = *env.joints();
    let grab = &env.spec().config.grab;
    let condition_at = |q: &JointVector| {
        let t = chain.tcp(q);
        grab_condition(grab, d_gt_m(&t.t, &s.target_m), o_gt_rad(&t.r, s.target_yaw_rad))
    };
    let mut a = [1u8; ACTION_SLOTS];
    a[JOINT_COUNT] = match c {
        Curriculum::Approach => 0,
        Curriculum::Grab => u8::from(env.holding()),
        Curriculum::Place => 1,
    };
    let grabbing = c == Curriculum::Grab && !env.gripper_closed();
    if c == Curriculum::Grab && !env.holding() && condition_at(&q) {
        // close where it is (open first if it closed on nothing)
        a[JOINT_COUNT] = u8::from(grabbing);
        return a;
    }
    let route = match c {
        Curriculum::Approach | Curriculum::Grab => env.grasp_route(),
        Curriculum::Place => &task.place_route,
    };
    let lookahead = match c {
        Curriculum::Place => PLACE_ROUTE_LOOKAHEAD,
        // the long way from another task's release: steady headings, as on the place route
        Curriculum::Approach | Curriculum::Grab if env.started_after_release() => PLACE_ROUTE_LOOKAHEAD,
        Curriculum::Approach | Curriculum::Grab => ROUTE_LOOKAHEAD,
    };
    let aim = route.aim(&q, lookahead).map(|(aim, _)| aim);
    // first a route move that keeps TEACHER_BUFFER_M of clearance (or,
    // within it, comes no nearer), then any clear move, the funnel last
    let here = env.clearance_at(&q, TEACHER_BUFFER_M).unwrap_or(0.0);
    let keeps = |p: &JointVector| {
        env.clearance_at(p, TEACHER_BUFFER_M)
            .is_some_and(|c| c >= here.min(TEACHER_BUFFER_M))
    };
    let clear = |p: &JointVector| env.clear_at(p);
    let follow = |accept: &dyn Fn(&JointVector) -> bool| {
        aim.map(|aim| sign_step(&q, &aim))
            .filter(|step| step.iter().any(|&v| v != 1) && accept(&apply_choices(&q, step)))
            .or_else(|| aim.and_then(|aim| towards_move(env, &aim, accept)))
    };
    let moved = follow(&keeps)
        .or_else(|| follow(&clear))
        .or_else(|| funnel_move(env, &clear));
    if let Some(step) = moved {
        a[..JOINT_COUNT].copy_from_slice(&step);
        if grabbing && condition_at(&apply_choices(&q, &step)) {
            a[JOINT_COUNT] = 1; // the move meets the condition: close with it
        }
    }
    a
}

/// When the sign step is blocked: of the 729 joint moves, the one nearest
/// `aim` in joint space (sum of squared differences) among those nearer
/// than staying that the environment accepts; `None` when none is.
fn towards_move(env: &Env, aim: &JointVector, accept: &dyn Fn(&JointVector) -> bool) -> Option<[u8; JOINT_COUNT]> {
    let q = *env.joints();
    let dist = |p: &JointVector| -> f32 { p.rad.iter().zip(aim.rad.iter()).map(|(x, y)| (x - y) * (x - y)).sum() };
    best_clear_move(&q, dist, 1e-9, accept)
}

/// Of the 729 joint moves from `q`, the one with the least `cost` among
/// those that lower it by more than `eps` and that the environment accepts
/// (ties: the lower move code); `None` when none is.
fn best_clear_move(
    q: &JointVector,
    cost: impl Fn(&JointVector) -> f32,
    eps: f32,
    accept: &dyn Fn(&JointVector) -> bool,
) -> Option<[u8; JOINT_COUNT]> {
    let here = cost(q);
    let mut cands: Vec<(f32, u32)> = (0..CANDIDATES)
        .map(|code| (cost(&apply(q, code)), code))
        .filter(|&(v, _)| v < here - eps)
        .collect();
    cands.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    cands
        .into_iter()
        .find(|&(_, code)| accept(&apply(q, code)))
        .map(|(_, code)| choices(code))
}

/// The joint choices of move `code` (base-3 digits, joint 1 first).
fn choices(code: u32) -> [u8; JOINT_COUNT] {
    let mut a = [1u8; JOINT_COUNT];
    let mut n = code;
    for v in a.iter_mut() {
        *v = (n % 3) as u8;
        n /= 3;
    }
    a
}

/// The funnel search's move: of the 729 joint moves, the one that lowers
/// the funnel cost most among those the environment accepts; `None` when
/// none improves.
fn funnel_move(env: &Env, accept: &dyn Fn(&JointVector) -> bool) -> Option<[u8; JOINT_COUNT]> {
    let pool = env.pool();
    let task = &pool.tasks()[env.task_index()];
    let twin = pool.twin(task);
    let chain = twin.chain();
    let s = env.snapshot();
    let c = env.spec().curriculum;
    let q = *env.joints();
    let (aim, safe_z) = match c {
        Curriculum::Approach | Curriculum::Grab => (s.target_m, SAFE_Z_APPROACH_M),
        Curriculum::Place => {
            let mut p = s.place_m;
            p[2] += PLACE_AIM_ABOVE_M;
            (p, SAFE_Z_PLACE_M)
        }
    };
    let held = env.held().copied();
    let cost = |q: &JointVector| {
        let t = chain.tcp(q);
        let (o, at) = match (c, held) {
            (Curriculum::Place, Some(h)) => {
                let (_, tilt) = tool_yaw_and_tilt_rad(&t.r);
                (PLACE_TILT_M_PER_RAD * tilt, t.compose(&h.tcp_to_cube).t)
            }
            (Curriculum::Place, None) => (0.0, t.t),
            _ => (0.15 * o_gt_rad(&t.r, s.target_yaw_rad), t.t),
        };
        let h = around_base_m([at.x, at.y], [aim[0], aim[1]]);
        let z_aim = aim[2] + (4.0 * h).min((safe_z - aim[2]).max(0.0));
        3.0 * h + (at.z - z_aim).abs() + o
    };
    // every joint move (3^6), best first; the first collision-free one that improves
    best_clear_move(&q, cost, 1e-6, accept)
}
