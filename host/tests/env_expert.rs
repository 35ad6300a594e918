//! The trainer's scripted teacher (`env::expert_action`) solves a good share
//! of each curriculum from the adaptive start on its own, so cloning it is a
//! useful start for PPO (it need not be perfect: PPO takes over).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod env_common;

use env_common::env;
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
// measured (seeds 500..530): approach 27, grab 28, place 25 of 30 (before the teacher screened
// moves as the env does and aimed the held cube: 26, 29, 20)
fn the_teacher_solves_a_share_of_every_curriculum() {
    for (c, min) in [
        (Curriculum::Approach, 20),
        (Curriculum::Grab, 20),
        (Curriculum::Place, 15),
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
