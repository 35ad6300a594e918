//! Shared helpers of the environment tests: a small task pool, specs, and a
//! scripted policy (joint steps from IK towards the grasp, then a greedy
//! local search on D_gt and O_gt).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::{Arc, OnceLock};

use twinarm_host::env::config::ScenesConfig;
use twinarm_host::env::reward::o_gt_rad;
use twinarm_host::env::{ACTION_SLOTS, Curriculum, Env, EnvConfig, EnvSpec, StartMode, TaskPool};
use twinarm_host::twin::{Grasp, TwinState};
use twinarm_shared::{JAKA_ZU3, JOINT_COUNT, JOINT_STEP_RAD, JointVector, PAPER_CELL};

/// Four paper-mode scenes (seeds 1000..1003), built once per test binary.
pub(crate) fn pool() -> Arc<TaskPool> {
    static POOL: OnceLock<Arc<TaskPool>> = OnceLock::new();
    Arc::clone(POOL.get_or_init(|| {
        let scenes = ScenesConfig {
            count: 4,
            first_seed: 1000,
            cluttered: 0,
        };
        Arc::new(TaskPool::generate(&JAKA_ZU3, &PAPER_CELL, &scenes).unwrap())
    }))
}

pub(crate) fn spec(curriculum: Curriculum, start: StartMode) -> EnvSpec {
    EnvSpec {
        curriculum,
        start,
        config: EnvConfig::default(),
    }
}

pub(crate) fn env(curriculum: Curriculum, start: StartMode) -> Env {
    Env::new(pool(), spec(curriculum, start))
}

/// A deterministic pseudo-random action from `k`.
pub(crate) fn random_action(k: u64) -> [u8; ACTION_SLOTS] {
    let mut x = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xABCD;
    let mut a = [0u8; ACTION_SLOTS];
    for (i, v) in a.iter_mut().enumerate() {
        x ^= x >> 29;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        *v = (x % if i < JOINT_COUNT { 3 } else { 2 }) as u8;
    }
    a
}

/// TCP height above which the fingertips clear the obstacles, metres.
const SAFE_Z_M: f32 = 0.13;

/// The scripted approach policy, a greedy planner on the twin: of the 729
/// joint moves, the one without a collision that lowers most a funnel cost:
/// 3 x the TCP's horizontal distance to the cube, plus its height error
/// against an aim that is the cube centre when over the cube and rises 4 mm
/// per mm away (up to where the fingertips clear the obstacles), plus
/// 0.15 m per radian of O_gt. Stays when no move improves. Gripper: `gripper` (0 open, 1 close).
pub(crate) fn scripted_action(env: &Env, gripper: u8) -> [u8; ACTION_SLOTS] {
    let pool = env.pool();
    let task = &pool.tasks()[env.task_index()];
    let twin = pool.twin(task);
    let chain = twin.chain();
    let s = env.snapshot();
    let q = *env.joints();
    let c = s.target_m;
    // a funnel: the TCP may be low only when it is over the cube
    let cost = |q: &JointVector| {
        let t = chain.tcp(q);
        let horizontal = ((t.t.x - c[0]).powi(2) + (t.t.y - c[1]).powi(2)).sqrt();
        let z_aim = c[2] + (4.0 * horizontal).min(SAFE_Z_M - c[2]);
        3.0 * horizontal + (t.t.z - z_aim).abs() + 0.15 * o_gt_rad(&t.r, s.target_yaw_rad)
    };
    let mut cands: Vec<(f32, [u8; JOINT_COUNT], JointVector)> = (0..729u32)
        .map(|code| {
            let mut m = [1u8; JOINT_COUNT];
            let mut n = code;
            let mut p = q;
            for (mi, pi) in m.iter_mut().zip(p.rad.iter_mut()) {
                *mi = (n % 3) as u8;
                n /= 3;
                *pi += (f32::from(*mi) - 1.0) * JOINT_STEP_RAD;
            }
            (cost(&p), m, p)
        })
        .collect();
    cands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let here = cost(&q);
    let opening = if env.gripper_closed() {
        0.0
    } else {
        pool.geometry().approach_opening_m
    };
    let mut a = [1u8; ACTION_SLOTS];
    a[JOINT_COUNT] = gripper;
    for (v, m, p) in cands {
        if v >= here - 1e-6 {
            break;
        }
        if !chain.within_limits(&p) {
            continue;
        }
        let state = TwinState::new(p, opening).with_grasp(Grasp::AtCube(task.cube.id));
        if twin.collides(&state).unwrap().is_none() {
            a[..JOINT_COUNT].copy_from_slice(&m);
            break;
        }
    }
    a
}

/// The scripted place policy, greedy on the twin like [`scripted_action`]
/// with the gripper kept closed: the funnel leads the TCP (where the held
/// cube rides) to its release point, up to a transfer height where the held
/// cube clears the obstacles while it is away horizontally.
pub(crate) fn scripted_place_action(env: &Env) -> [u8; ACTION_SLOTS] {
    let pool = env.pool();
    let task = &pool.tasks()[env.task_index()];
    let twin = pool.twin(task);
    let chain = twin.chain();
    let q = *env.joints();
    let mut p = env.snapshot().place_m;
    p[2] += pool.geometry().grasp_z_m - PAPER_CELL.cube_size_m[2] / 2.0;
    let held = twin.attach_cube(&task.q_grasp(), task.cube.id).unwrap();
    let cost = |q: &JointVector| {
        let t = chain.tcp(q).t;
        let horizontal = ((t.x - p[0]).powi(2) + (t.y - p[1]).powi(2)).sqrt();
        let z_aim = p[2] + (4.0 * horizontal).min(0.16 - p[2]);
        3.0 * horizontal + (t.z - z_aim).abs()
    };
    let mut cands: Vec<(f32, [u8; JOINT_COUNT], JointVector)> = (0..729u32)
        .map(|code| {
            let mut m = [1u8; JOINT_COUNT];
            let mut n = code;
            let mut p = q;
            for (mi, pi) in m.iter_mut().zip(p.rad.iter_mut()) {
                *mi = (n % 3) as u8;
                n /= 3;
                *pi += (f32::from(*mi) - 1.0) * JOINT_STEP_RAD;
            }
            (cost(&p), m, p)
        })
        .collect();
    cands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let here = cost(&q);
    let mut a = [1u8; ACTION_SLOTS];
    for (v, m, p) in cands {
        if v >= here - 1e-6 {
            break;
        }
        if !chain.within_limits(&p) {
            continue;
        }
        let state = TwinState::new(p, PAPER_CELL.cube_size_m[0]).with_grasp(Grasp::Holding(held.with_resting(true)));
        if twin.collides(&state).unwrap().is_none() {
            a[..JOINT_COUNT].copy_from_slice(&m);
            break;
        }
    }
    a
}
