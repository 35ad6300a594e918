//! Same seed, same episode; the vector env gives the same results on one
//! thread and on two.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use crate::env_common::{env, pool, random_action, spec};
use twinarm_host::env::{ACTION_SLOTS, Curriculum, StartMode, VecEnv};

fn trajectory(c: Curriculum, seed: u64) -> Vec<(Vec<u32>, u32, bool)> {
    let mut e = env(c, StartMode::Adaptive);
    let o = e.reset(seed).unwrap();
    let mut out = vec![(o.map(f32::to_bits).to_vec(), 0, false)];
    for k in 0..120 {
        let s = e.step(&random_action(k)).unwrap();
        out.push((s.obs.map(f32::to_bits).to_vec(), s.reward.to_bits(), s.done));
        if s.done {
            break;
        }
    }
    out
}

#[test]
fn the_same_seed_gives_the_same_trajectory_and_another_seed_another() {
    for c in Curriculum::ALL {
        assert_eq!(trajectory(c, 7), trajectory(c, 7), "{c:?}");
        assert_ne!(trajectory(c, 7)[0], trajectory(c, 8)[0], "{c:?}");
    }
}

fn run(threads: usize) -> (Vec<u32>, Vec<u32>, Vec<bool>, usize) {
    let n = 37; // not a multiple of the thread count
    let mut v = VecEnv::new(pool(), spec(Curriculum::Approach, StartMode::Adaptive), n, threads, 99);
    v.reset().unwrap();
    let (mut obs, mut rewards, mut dones) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..150u64 {
        let actions: Vec<u8> = (0..n as u64).flat_map(|i| random_action(k * 1000 + i)).collect();
        assert_eq!(actions.len(), n * ACTION_SLOTS);
        v.step(&actions).unwrap();
        obs.extend(v.obs().iter().map(|x| x.to_bits()));
        obs.extend(v.final_obs().iter().map(|x| x.to_bits()));
        rewards.extend(v.rewards().iter().map(|x| x.to_bits()));
        dones.extend_from_slice(v.dones());
    }
    (obs, rewards, dones, v.threads())
}

#[test]
fn the_vector_env_gives_the_same_results_on_one_and_two_threads() {
    let one = run(1);
    let two = run(2);
    assert_eq!((one.3, two.3), (1, 2));
    assert!(one.2.iter().any(|&d| d), "some episodes end and auto-reset");
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
    assert_eq!(one.2, two.2);
}

#[test]
fn a_wrong_action_length_or_value_is_refused_naming_it() {
    let mut v = VecEnv::new(pool(), spec(Curriculum::Grab, StartMode::Rl), 3, 2, 1);
    v.reset().unwrap();
    let e = v.step(&[1; 20]).unwrap_err();
    assert!(e.to_string().contains("20 values given, 21 expected"), "{e}");
    let mut a = vec![1u8; 21];
    a[2 * ACTION_SLOTS + 6] = 2;
    let e = v.step(&a).unwrap_err();
    assert!(e.to_string().contains("slot 20"), "{e}");
}
