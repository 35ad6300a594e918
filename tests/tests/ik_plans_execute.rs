//! The host's IK plans of the standard groups run through the core's
//! Controller (as `twinarm-rt` runs them, against an ideal robot): each is
//! verified against its digest, executed to Done within the limits, and
//! passes through every certified trajectory point exactly.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use twinarm_host::planner::{HOME, IkMethod};
use twinarm_host::scene_gen::standard_group;
use twinarm_rt_core::{Controller, ControllerConfig, State};
use twinarm_shared::{JAKA_ZU3, PAPER_CELL, SceneSnapshot};

fn snapshot() -> SceneSnapshot {
    SceneSnapshot {
        place_m: [0.0, -0.5, 0.03],
        ..SceneSnapshot::EMPTY
    }
}

#[test]
fn the_ik_plans_of_two_groups_execute_to_done_with_their_certified_digest() {
    let method = IkMethod::new(&JAKA_ZU3, &PAPER_CELL).unwrap();
    let mut executed = 0;
    for group in 1..=2 {
        let scene = standard_group(&PAPER_CELL, group).unwrap();
        for cube in scene.cubes.iter() {
            let Ok(task) = method.plan(&scene, cube.id, &HOME) else {
                continue; // unreachable cubes are the planner's business
            };
            let mut c = Controller::new(&JAKA_ZU3, ControllerConfig::default(), [None; 3], HOME).unwrap();
            c.load(&task.plan, &snapshot()).unwrap();
            let mut setpoints = Vec::new();
            let r = c.run_to_end(1_000_000, |o| setpoints.push(o.setpoint));
            assert!(r.is_ok(), "group {group} cube {}: {r:?}", cube.id);
            assert_eq!(c.state(), State::Done);
            // every certified point is commanded exactly, in order
            let mut at = 0;
            for p in &task.trajectory {
                let k = setpoints[at..].iter().position(|q| *q == p.joints);
                assert!(
                    k.is_some(),
                    "group {group} cube {}: a certified point was never commanded",
                    cube.id
                );
                at += k.unwrap();
            }
            executed += 1;
        }
    }
    assert!(executed >= 10, "only {executed} tasks planned");
}
