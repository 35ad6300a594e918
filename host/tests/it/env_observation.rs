//! The environment's observation is rt-core's: after a reset and after every
//! step, it equals `build_observation` of the env's own state, bit for bit.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::env_common::{env, random_action};
use twinarm_host::env::{Curriculum, StartMode};
use twinarm_rt_core::{OBS_COLLIDED, OBS_HOLDING, build_observation};

#[test]
fn the_env_observation_is_rt_cores_builder_on_the_env_state() {
    for c in Curriculum::ALL {
        for start in [StartMode::Adaptive, StartMode::Rl] {
            let mut e = env(c, start);
            for ep in 0..3u64 {
                let o = e.reset(ep).unwrap();
                let chain = *e.pool().twin(&e.pool().tasks()[e.task_index()]).chain();
                let want = build_observation(&chain, e.joints(), e.gripper_closed(), e.holding(), false, e.snapshot());
                assert_eq!(o.map(f32::to_bits), want.map(f32::to_bits), "{c:?} {start:?} reset");
                assert_eq!(o[OBS_HOLDING], if c == Curriculum::Place { 1.0 } else { 0.0 });
                for k in 0..50 {
                    let s = e.step(&random_action(ep * 1000 + k)).unwrap();
                    let want = build_observation(
                        &chain,
                        e.joints(),
                        e.gripper_closed(),
                        e.holding(),
                        s.info.collided,
                        e.snapshot(),
                    );
                    assert_eq!(
                        s.obs.map(f32::to_bits),
                        want.map(f32::to_bits),
                        "{c:?} {start:?} step {k}"
                    );
                    assert_eq!(s.obs[OBS_COLLIDED] == 1.0, s.info.collided);
                    if s.done {
                        break;
                    }
                }
            }
        }
    }
}

/// The goal joints the env hands the policy are the IK plan's joints at the
/// goal point: their TCP is `goal_m` (the grasp; in place the release).
#[test]
fn the_goal_joints_tcp_is_the_goal() {
    let mut worst_m = 0.0_f32;
    for c in Curriculum::ALL {
        for start in [StartMode::Adaptive, StartMode::Rl] {
            let mut e = env(c, start);
            for ep in 0..5u64 {
                e.reset(ep).unwrap();
                let chain = *e.pool().twin(&e.pool().tasks()[e.task_index()]).chain();
                let s = e.snapshot();
                let tcp = chain.tcp(&twinarm_shared::JointVector::from_rad(s.goal_joints_rad)).t;
                let d = (tcp - nalgebra::Vector3::from(s.goal_m)).norm();
                worst_m = worst_m.max(d);
                assert!(
                    d < 0.005,
                    "{c:?} {start:?} episode {ep}: the goal joints' TCP is {d} m from the goal"
                );
            }
        }
    }
    println!("goal joints' TCP from the goal: at most {:.2} mm", worst_m * 1e3);
}
