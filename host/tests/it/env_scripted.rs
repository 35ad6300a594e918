//! The approach task is solvable in the step budget: a scripted policy
//! (joint steps from IK towards the grasp, then greedy steps on D_gt and
//! O_gt, on the twin) succeeds from the adaptive start in most episodes.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::env_common::{env, scripted_action, scripted_place_action};
use twinarm_host::env::{Curriculum, Ending, StartMode};

#[test]
fn a_scripted_policy_succeeds_at_approach_from_the_adaptive_start() {
    let mut e = env(Curriculum::Approach, StartMode::Adaptive);
    let episodes = 40;
    let mut endings = Vec::new();
    let mut returns = Vec::new();
    for ep in 0..episodes {
        e.reset(ep).unwrap();
        let mut ret = 0.0;
        loop {
            let s = e.step(&scripted_action(&e, 0)).unwrap();
            ret += s.reward;
            if s.done {
                endings.push(s.info.ending.unwrap());
                if s.info.collided {
                    eprintln!(
                        "episode {ep}: {:?} at step {} d_gt {:.4}",
                        s.info.contact, s.info.steps, s.info.d_gt_m
                    );
                }
                break;
            }
        }
        returns.push(ret);
    }
    let wins = endings.iter().filter(|&&x| x == Ending::Success).count();
    eprintln!("approach scripted: {wins} of {episodes} succeed; endings {endings:?}");
    // measured: 25 of 40; the rest time out in a local minimum beside an
    // obstacle (the palm cannot go down there at that quarter turn)
    assert!(wins * 2 > episodes as usize, "{wins} of {episodes}: {endings:?}");
    // a success earns more than a failure
    let (mut ok, mut fail) = (f32::NEG_INFINITY, f32::INFINITY);
    for (r, x) in returns.iter().zip(&endings) {
        if *x == Ending::Success {
            ok = ok.max(*r);
        } else {
            fail = fail.min(*r);
        }
    }
    assert!(ok > fail || wins == episodes as usize);
}

#[test]
fn a_scripted_policy_places_the_cube_from_the_adaptive_start() {
    let mut e = env(Curriculum::Place, StartMode::Adaptive);
    let episodes = 20;
    let mut endings = Vec::new();
    for ep in 0..episodes {
        e.reset(ep).unwrap();
        loop {
            let s = e.step(&scripted_place_action(&e)).unwrap();
            if s.done {
                endings.push((s.info.ending.unwrap(), s.info.steps, s.info.d_tp_m, s.info.contact));
                break;
            }
        }
    }
    let wins = endings.iter().filter(|x| x.0 == Ending::Success).count();
    eprintln!("place scripted: {wins} of {episodes} succeed; {endings:?}");
    assert!(wins * 2 > episodes as usize, "{wins} of {episodes}: {endings:?}");
}
