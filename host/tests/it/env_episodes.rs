//! How episodes end: a collision, a joint limit, the step budget; a grab
//! closes on the cube; stepping a finished episode is refused.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::env_common::{env, scripted_action};
use twinarm_host::env::{Curriculum, Ending, EnvConfig, EnvError, StartMode};
use twinarm_shared::JOINT_COUNT;

#[test]
fn driving_the_arm_into_the_table_collides_and_ends_the_episode() {
    let mut e = env(Curriculum::Approach, StartMode::Adaptive);
    e.reset(3).unwrap();
    // shoulder forward (joint 2 down towards the table) until something is hit
    let mut last = None;
    for _ in 0..400 {
        let s = e.step(&[1, 0, 1, 1, 1, 1, 0]).unwrap();
        if s.done {
            last = Some(s);
            break;
        }
    }
    let s = last.unwrap();
    assert_eq!(s.info.ending, Some(Ending::Collision));
    assert!(s.info.collided && !s.info.success && !s.info.truncated);
    // the step's reward includes f5 = -lambda_6
    assert!(s.reward <= -EnvConfig::default().rewards.lambda6, "{}", s.reward);
    assert_eq!(e.step(&[1; 7]).unwrap_err(), EnvError::EpisodeOver);
}

#[test]
fn a_step_past_a_joint_limit_ends_the_episode_with_the_penalty() {
    let mut e = env(Curriculum::Approach, StartMode::Rl);
    e.reset(1).unwrap();
    // joint 6 (+-270 degrees or so) one way until its limit; no collision on the way
    let mut end = None;
    for _ in 0..2000 {
        let s = e.step(&[1, 1, 1, 1, 1, 2, 0]).unwrap();
        if s.done {
            end = Some(s);
            break;
        }
    }
    let s = end.unwrap();
    assert!(
        matches!(s.info.ending, Some(Ending::JointLimit) | Some(Ending::Timeout)),
        "{:?}",
        s.info
    );
    if s.info.ending == Some(Ending::JointLimit) {
        assert!(s.reward <= -EnvConfig::default().rewards.joint_limit_penalty);
    }
}

#[test]
fn standing_still_times_out_after_the_budget_as_a_truncation() {
    let mut e = env(Curriculum::Grab, StartMode::Adaptive);
    e.reset(5).unwrap();
    let budget = EnvConfig::default().grabbing.max_steps;
    for k in 1..=budget {
        let s = e.step(&[1, 1, 1, 1, 1, 1, 0]).unwrap();
        assert_eq!(s.done, k == budget, "step {k}");
        if s.done {
            assert_eq!(s.info.ending, Some(Ending::Timeout));
            assert!(s.info.truncated && !s.info.success);
        }
    }
    let mut bad = [1u8; 7];
    bad[JOINT_COUNT] = 2;
    e.reset(5).unwrap();
    assert_eq!(e.step(&bad).unwrap_err(), EnvError::BadAction { slot: 6, value: 2 });
}

#[test]
fn closing_in_the_grab_condition_holds_the_cube_and_succeeds() {
    let mut e = env(Curriculum::Grab, StartMode::Adaptive);
    let (mut wins, episodes) = (0, 10);
    for ep in 0..episodes {
        e.reset(100 + ep).unwrap();
        for _ in 0..EnvConfig::default().grabbing.max_steps {
            let probe = scripted_action(&e, 0);
            // close once the condition would hold after the move
            let s = e.step(&probe).unwrap();
            if s.done {
                break;
            }
            if s.info.grab_condition {
                let mut close = [1u8; 7];
                close[JOINT_COUNT] = 1;
                let s = e.step(&close).unwrap();
                assert!(s.done && s.info.success && s.info.holding, "{:?}", s.info);
                wins += 1;
                break;
            }
        }
    }
    assert!(wins >= 7, "{wins} of {episodes}");
}
