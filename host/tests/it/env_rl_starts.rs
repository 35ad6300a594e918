//! The rl start's hand-over: approach episodes start at HOME or where the
//! pure-RL chain stands after placing another cube of the scene (with room
//! to move), the teacher's route from there lifts first and ends at the
//! grasp, and the rl grab starts on the IK descent above the cube.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::env_common::{env, pool};
use twinarm_host::env::route::max_abs_diff_rad;
use twinarm_host::env::{Curriculum, EnvConfig, StartMode, expert_action};
use twinarm_host::planner::HOME;
use twinarm_shared::JointVector;

/// Largest start noise of the approach, radians, and a little slack.
fn noise_rad() -> f32 {
    EnvConfig::default().approach.start_noise_deg.to_radians() + 1e-5
}

#[test]
fn rl_approach_starts_at_home_or_at_another_tasks_release_with_room_to_move() {
    let pool = pool();
    let config = EnvConfig::default();
    let mut e = env(Curriculum::Approach, StartMode::Rl);
    let (mut home, episodes) = (0u32, 200u64);
    for ep in 0..episodes {
        e.reset(7_000 + ep).unwrap();
        let q = *e.joints();
        let task = &pool.tasks()[e.task_index()];
        if !e.started_after_release() {
            assert!(
                max_abs_diff_rad(&q, &HOME) <= noise_rad(),
                "episode {ep}: not near HOME"
            );
            home += 1;
            continue;
        }
        // near a point of another task's place descent of the same scene
        let near = task.after_release.iter().any(|r| {
            let u = &pool.tasks()[r.released];
            u.scene == task.scene
                && r.released != e.task_index()
                && u.place_descent.iter().any(|p| max_abs_diff_rad(&q, p) <= noise_rad())
        });
        assert!(
            near,
            "episode {ep}: a release start away from every release of the scene"
        );
        assert!(
            e.clearance_at(&q, 0.05).unwrap() >= config.rl.release_min_clearance_m,
            "episode {ep}: a release start without room to move"
        );
        // the teacher's route starts up that release's descent and ends at the grasp
        let route = e.grasp_route().points();
        assert_eq!(*route.last().unwrap(), task.q_grasp());
        assert!(
            max_abs_diff_rad(&route[0], &q) <= 0.2,
            "episode {ep}: the route starts far away"
        );
    }
    // about approach_home_fraction (0.25) of the episodes start at HOME
    let share = f64::from(home) / episodes as f64;
    assert!((0.15..=0.35).contains(&share), "{share}");
}

#[test]
fn the_rl_approach_budget_is_its_own() {
    let config = EnvConfig::default();
    assert_eq!(
        Curriculum::Approach.max_steps(StartMode::Rl, &config),
        config.rl.approach_max_steps
    );
    assert_eq!(
        Curriculum::Approach.max_steps(StartMode::Adaptive, &config),
        config.approach.max_steps
    );
    assert_eq!(
        Curriculum::Grab.max_steps(StartMode::Rl, &config),
        config.grabbing.max_steps
    );
}

#[test]
fn the_teacher_reaches_the_grab_condition_from_a_release_start() {
    let mut e = env(Curriculum::Approach, StartMode::Rl);
    let (mut tried, mut wins) = (0, 0);
    for ep in 0..40u64 {
        e.reset(9_100 + ep).unwrap();
        if !e.started_after_release() {
            continue;
        }
        tried += 1;
        loop {
            let s = e.step(&expert_action(&e)).unwrap();
            if s.done {
                assert!(!s.info.collided, "episode {ep}: the teacher collided");
                wins += u32::from(s.info.success);
                break;
            }
        }
        if tried == 6 {
            break;
        }
    }
    assert_eq!(tried, 6);
    // held-out (release build, 400 episodes): 99.75 %
    assert!(wins >= 5, "{wins} of {tried}");
}

#[test]
fn rl_grab_starts_on_the_descent_above_the_cube() {
    let pool = pool();
    let mut e = env(Curriculum::Grab, StartMode::Rl);
    let noise = EnvConfig::default().grabbing.start_noise_deg.to_radians() + 1e-5;
    for ep in 0..50u64 {
        e.reset(300 + ep).unwrap();
        let task = &pool.tasks()[e.task_index()];
        let q: JointVector = *e.joints();
        let on: Vec<JointVector> = core::iter::once(task.q_pre)
            .chain(task.descent[..task.descent.len() - 1].iter().copied())
            .collect();
        assert!(
            on.iter().any(|p| max_abs_diff_rad(&q, p) <= noise),
            "episode {ep}: not on the descent"
        );
        assert!(!e.gripper_closed() && !e.holding());
    }
}
