//! The trainer's scripted teacher (`env::expert_action`, following each
//! task's IK route) solves nearly every episode of each curriculum from the
//! adaptive start on its own, never collides, and closes the gripper only
//! when it grasps.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use crate::env_common::env;
use twinarm_host::env::{Curriculum, StartMode, expert_action};

fn success(c: Curriculum, episodes: u64) -> (u64, Vec<String>) {
    let mut e = env(c, StartMode::Adaptive);
    let mut wins = 0;
    let mut endings = Vec::new();
    for k in 0..episodes {
        e.reset(500 + k).unwrap();
        loop {
            let s = e.step(&expert_action(&e)).unwrap();
            if s.done {
                wins += u64::from(s.info.success);
                endings.push(format!(
                    "{:?} {:.3} {:.1}",
                    s.info.ending,
                    s.info.d_gt_m,
                    s.info.o_gt_rad.to_degrees()
                ));
                break;
            }
        }
    }
    (wins, endings)
}

#[test]
// measured (seeds 500..530): approach 30, grab 30, place 30 of 30 with the route teacher
// (29, 30, 30 without its look-ahead)
// (the funnel-only teacher: 27, 28, 25)
fn the_teacher_solves_nearly_every_episode_of_every_curriculum() {
    for (c, min) in [
        (Curriculum::Approach, 28),
        (Curriculum::Grab, 29),
        (Curriculum::Place, 28),
    ] {
        let (wins, endings) = success(c, 30);
        eprintln!("{c:?}: teacher succeeds in {wins} of 30; {endings:?}");
        assert!(wins >= min, "{c:?}: {wins} of 30");
    }
}

#[test]
// measured before the teacher screened moves as the environment does: 6 of
// 200 held-out place episodes ended with the held cube pushed into the table
fn the_place_teacher_never_pushes_the_cube_into_the_table_and_ends_near_the_place() {
    let mut e = env(Curriculum::Place, StartMode::Adaptive);
    let (mut near, n) = (0, 20);
    for k in 0..n {
        e.reset(900 + k).unwrap();
        loop {
            let s = e.step(&expert_action(&e)).unwrap();
            if s.done {
                assert!(!s.info.collided, "episode {k}: {:?}", s.info.contact);
                assert!(s.info.holding, "episode {k}: dropped");
                near += u32::from(s.info.d_tp_m < 0.05);
                break;
            }
        }
    }
    assert!(near >= 15, "{near} of {n} within 5 cm");
}

#[test]
fn the_grab_teacher_closes_only_in_the_step_that_grasps_often_with_the_move() {
    let mut e = env(Curriculum::Grab, StartMode::Adaptive);
    let (n, mut with_move) = (20u64, 0u64);
    for k in 0..n {
        e.reset(700 + k).unwrap();
        loop {
            let a = expert_action(&e);
            let s = e.step(&a).unwrap();
            if a[6] == 1 {
                // a close grasps at once: the episode ends in success there
                assert!(s.info.success, "episode {k}: closed on nothing: {:?}", s.info);
                with_move += u64::from(a[..6].iter().any(|&v| v != 1));
            }
            if s.done {
                assert!(s.info.success, "episode {k}: {:?}", s.info.ending);
                break;
            }
        }
    }
    eprintln!("closed with the move that met the condition in {with_move} of {n}");
    assert!(with_move >= n / 2, "{with_move} of {n}");
}
