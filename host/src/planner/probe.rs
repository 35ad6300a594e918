//! A cheap look at a straight joint move before the twin certifies it: a
//! handful of configurations along the move, each checked on its own (about
//! 1 us a check, against some 100 us or more for a certification). A move
//! the probe finds blocked is not tried; a move it finds clear must still
//! be certified, which alone decides. The repair's rejoin attempts and
//! shortcuts, most of which are blocked, are cut this way.

use twinarm_shared::JointVector;

use crate::twin::{Grasp, Twin, TwinState};

/// Configurations probed along a move (fractions of it, in the order
/// tried). The planner's blocked moves mostly collide in their last fifth,
/// where they close in on the cube beside an obstacle: measured on the
/// standard groups, 2594 of 2606 rejoin moves that passed the quarter
/// points alone then failed certification, at s = 0.8 .. 0.99 (most above 0.96).
const PROBES: [f32; 12] = [
    0.98, 0.9375, 0.99, 0.875, 0.97, 0.8125, 0.5, 0.75, 0.25, 0.625, 0.375, 0.125,
];

/// False when a probed configuration of the straight joint move `a` -> `b`
/// (fingers at `opening_m`, grasp `grasp`) collides or the twin refuses it;
/// true means only "worth certifying".
pub fn move_looks_clear(twin: &Twin, a: &JointVector, b: &JointVector, opening_m: f32, grasp: Grasp) -> bool {
    PROBES.iter().all(|&u| {
        let mut q = *a;
        for (v, (x, y)) in q.rad.iter_mut().zip(a.rad.iter().zip(b.rad.iter())) {
            *v = x + (y - x) * u;
        }
        let state = TwinState::new(q, opening_m).with_grasp(grasp);
        matches!(twin.collides(&state), Ok(None))
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::planner::HOME;
    use crate::twin::TwinConfig;
    use twinarm_shared::{JAKA_ZU3, Obstacle, PAPER_CELL, Scene};

    #[test]
    fn a_move_through_an_obstacle_is_blocked_and_a_free_one_is_not() {
        let empty = Twin::new(&JAKA_ZU3, &PAPER_CELL, &Scene::default(), TwinConfig::default()).unwrap();
        // swing joint 1 by half a turn from home: through the picking area and back
        let mut b = HOME;
        b.rad[0] -= core::f32::consts::PI;
        assert!(move_looks_clear(&empty, &HOME, &b, 0.045, Grasp::Free));
        // the same swing with an obstacle where the gripper passes halfway
        let mid = {
            let mut m = HOME;
            m.rad[0] -= core::f32::consts::FRAC_PI_2;
            let t = empty.chain().tcp(&m).t;
            [t.x, t.y]
        };
        // a column as tall as the arm's reach where the gripper passes halfway
        let mut cell = PAPER_CELL;
        cell.obstacle_size_m[2] = 1.0;
        let mut scene = Scene::default();
        scene.obstacles.push(Obstacle::at(mid, 0.0)).unwrap();
        let blocked = Twin::new(&JAKA_ZU3, &cell, &scene, TwinConfig::default()).unwrap();
        assert!(
            blocked.collides(&TwinState::new(HOME, 0.045)).unwrap().is_none(),
            "home must be free for the test to mean anything"
        );
        assert!(!move_looks_clear(&blocked, &HOME, &b, 0.045, Grasp::Free));
    }
}
