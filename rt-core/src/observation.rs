//! The policy's observation (paper eq. 5, plus what generalisation needs),
//! built from the joint state and the scene snapshot alone, so the host's
//! training environment and the real-time core build the very same vector.
//!
//! The layout is [`twinarm_shared::OBS_DIM`]'s doc comment; the `OBS_*`
//! constants here name where each field starts.
//!
//! While a cube is held, its centre is taken to ride at the gripper catch
//! centre (the TCP): the target position fields are the TCP's, the target
//! rotation fields are the gripper's own yaw and the yaw error is 0. (The
//! true held cube sits a few millimetres from the TCP, fixed by the grasp;
//! the snapshot does not carry that offset.)

use core::f32::consts::PI;

use twinarm_shared::{
    JointVector, OBS_CLEARANCES, OBS_CUBES, OBS_DIM, OBS_OBSTACLE_FIELDS, OBS_OBSTACLES, OBS_REL_CAP_M, PAPER_CELL,
    SNAPSHOT_CUBES, SNAPSHOT_OBSTACLES, SceneSnapshot,
};

use crate::clearance::{clearances_m, turned_box_distance_sc_m};
use crate::kinematics::{Chain, Iso};
use crate::yaw::{cube_yaw_nearest_rad, tool_yaw_and_tilt_rad};

/// Joint angles / pi, 6 values.
pub const OBS_JOINTS: usize = 0;
/// TCP position, metres, 3 values.
pub const OBS_TCP: usize = 6;
/// Gripper rotation: sin yaw, cos yaw, tilt (radians).
pub const OBS_GRIPPER_ROT: usize = 9;
/// Target cube centre, metres, 3 values.
pub const OBS_TARGET: usize = 12;
/// Target rotation: sin 4 yaw, cos 4 yaw, gripper-to-cube yaw error (radians, +-pi/4).
pub const OBS_TARGET_ROT: usize = 15;
/// Place position, metres, 3 values.
pub const OBS_PLACE: usize = 18;
/// Collision flag, 0 or 1.
pub const OBS_COLLIDED: usize = 21;
/// Gripper closed, 0 or 1.
pub const OBS_GRIPPER_CLOSED: usize = 22;
/// Cube held, 0 or 1.
pub const OBS_HOLDING: usize = 23;
/// The nearest obstacle blocks, nearest first, [`OBS_OBSTACLE_FIELDS`]
/// values each: the centre relative to the TCP in the tool frame (its x,
/// y, z axes: the fingers close along one of x and y; metres, clamped to
/// +-[`OBS_REL_CAP_M`]), the size x, y, z (metres), sin and cos of
/// 2 (block yaw - gripper yaw); all zeros for no block.
pub const OBS_OBSTACLES_REL: usize = 24;
/// The nearest other cubes, nearest first: centre relative to the TCP in
/// the tool frame (metres, clamped likewise), 3 values each; all zeros for
/// no cube.
pub const OBS_CUBES_REL: usize = OBS_OBSTACLES_REL + OBS_OBSTACLES * OBS_OBSTACLE_FIELDS;
/// Segment goal relative to the TCP, metres, 3 values.
pub const OBS_GOAL_REL: usize = OBS_CUBES_REL + 3 * OBS_CUBES;
/// Segment goal joints relative to the joints, `(q_goal - q) / pi`, 6 values.
pub const OBS_GOAL_JOINTS: usize = OBS_GOAL_REL + 3;
/// Clearances of the gripper's and the held cube's points to the nearest
/// obstacle or other cube (metres, clamped; [`crate::clearances_m`]), 12 values.
pub const OBS_CLEARANCE: usize = OBS_GOAL_JOINTS + 6;

/// The indices of the `N` smallest of `keys` (`N <= M`), smallest first,
/// ties to the lower index; NaN keys come after every number. Bounded:
/// `N x M` comparisons, no allocation.
fn nearest<const N: usize, const M: usize>(keys: &[f32; M]) -> [usize; N] {
    let mut out = [0usize; N];
    let mut taken = [false; M];
    for dst in out.iter_mut() {
        let mut best: Option<usize> = None;
        for (i, k) in keys.iter().enumerate() {
            if taken[i] {
                continue;
            }
            match best {
                None => best = Some(i),
                Some(b) if *k < keys[b] || (keys[b].is_nan() && !k.is_nan()) => best = Some(i),
                _ => {}
            }
        }
        if let Some(b) = best {
            taken[b] = true;
            *dst = b;
        }
    }
    out
}

/// `d` (world frame) in the tool frame of `r` (`R^T d`: each tool axis, a
/// column of `r`, dotted with `d`), each axis clamped to +-[`OBS_REL_CAP_M`].
fn in_tool_frame(r: &nalgebra::Matrix3<f32>, d: [f32; 3]) -> [f32; 3] {
    core::array::from_fn(|i| {
        (r[(0, i)] * d[0] + r[(1, i)] * d[1] + r[(2, i)] * d[2]).clamp(-OBS_REL_CAP_M, OBS_REL_CAP_M)
    })
}

fn flag(b: bool) -> f32 {
    if b { 1.0 } else { 0.0 }
}

/// The observation at joints `joints` (forward kinematics of `chain` once).
/// No allocation, no panics; non-finite inputs give non-finite entries.
pub fn build_observation(
    chain: &Chain,
    joints: &JointVector,
    gripper_closed: bool,
    holding: bool,
    collided: bool,
    snapshot: &SceneSnapshot,
) -> [f32; OBS_DIM] {
    let tcp = chain.tcp(joints);
    build_observation_at(chain, &tcp, joints, gripper_closed, holding, collided, snapshot)
}

/// As [`build_observation`] with the TCP frame at `joints` already computed
/// (`tcp` must be `chain.tcp(joints)`): a caller that needs the TCP anyway
/// pays for one forward kinematics per step, not two.
pub fn build_observation_at(
    chain: &Chain,
    tcp: &Iso,
    joints: &JointVector,
    gripper_closed: bool,
    holding: bool,
    collided: bool,
    snapshot: &SceneSnapshot,
) -> [f32; OBS_DIM] {
    let mut o = [0.0f32; OBS_DIM];
    for (dst, q) in o[OBS_JOINTS..OBS_JOINTS + 6].iter_mut().zip(joints.rad.iter()) {
        *dst = q / PI;
    }
    let p = [tcp.t.x, tcp.t.y, tcp.t.z];
    o[OBS_TCP..OBS_TCP + 3].copy_from_slice(&p);
    let (yaw, tilt) = tool_yaw_and_tilt_rad(&tcp.r);
    let (s, c) = libm::sincosf(yaw);
    o[OBS_GRIPPER_ROT..OBS_GRIPPER_ROT + 3].copy_from_slice(&[s, c, tilt]);
    let (target, target_yaw, yaw_error) = if holding {
        (p, yaw, 0.0)
    } else {
        let near = cube_yaw_nearest_rad(snapshot.target_yaw_rad, yaw);
        (
            snapshot.target_m,
            snapshot.target_yaw_rad,
            crate::yaw::wrap_pi(near - yaw),
        )
    };
    o[OBS_TARGET..OBS_TARGET + 3].copy_from_slice(&target);
    let (s4, c4) = libm::sincosf(4.0 * target_yaw);
    o[OBS_TARGET_ROT..OBS_TARGET_ROT + 3].copy_from_slice(&[s4, c4, yaw_error]);
    o[OBS_PLACE..OBS_PLACE + 3].copy_from_slice(&snapshot.place_m);
    o[OBS_COLLIDED] = flag(collided);
    o[OBS_GRIPPER_CLOSED] = flag(gripper_closed);
    o[OBS_HOLDING] = flag(holding);
    // the blocks by the TCP's distance to each (of its size, turned); no block: last
    let block_keys: [f32; SNAPSHOT_OBSTACLES] = core::array::from_fn(|k| {
        if snapshot.has_obstacle(k) {
            let half = snapshot.obstacle_size_m[k].map(|v| v / 2.0);
            let sc = libm::sincosf(snapshot.obstacle_yaw_rad[k]);
            turned_box_distance_sc_m(&tcp.t, &snapshot.obstacles_m[k], sc, &half)
        } else {
            f32::INFINITY
        }
    });
    for (slot, k) in nearest::<OBS_OBSTACLES, SNAPSHOT_OBSTACLES>(&block_keys)
        .into_iter()
        .enumerate()
    {
        if !snapshot.has_obstacle(k) {
            continue; // zeros
        }
        let at = OBS_OBSTACLES_REL + OBS_OBSTACLE_FIELDS * slot;
        let ob = &snapshot.obstacles_m[k];
        o[at..at + 3].copy_from_slice(&in_tool_frame(&tcp.r, [ob[0] - p[0], ob[1] - p[1], ob[2] - p[2]]));
        o[at + 3..at + 6].copy_from_slice(&snapshot.obstacle_size_m[k]);
        let (s2, c2) = libm::sincosf(2.0 * (snapshot.obstacle_yaw_rad[k] - yaw));
        o[at + 6..at + 8].copy_from_slice(&[s2, c2]);
    }
    let cube_half = PAPER_CELL.cube_size_m.map(|v| v / 2.0);
    let cube_keys: [f32; SNAPSHOT_CUBES] = core::array::from_fn(|k| {
        if snapshot.has_cube(k) {
            let sc = libm::sincosf(snapshot.cube_yaw_rad[k]);
            turned_box_distance_sc_m(&tcp.t, &snapshot.cubes_m[k], sc, &cube_half)
        } else {
            f32::INFINITY
        }
    });
    for (slot, k) in nearest::<OBS_CUBES, SNAPSHOT_CUBES>(&cube_keys).into_iter().enumerate() {
        if !snapshot.has_cube(k) {
            continue; // zeros
        }
        let at = OBS_CUBES_REL + 3 * slot;
        let c = &snapshot.cubes_m[k];
        o[at..at + 3].copy_from_slice(&in_tool_frame(&tcp.r, [c[0] - p[0], c[1] - p[1], c[2] - p[2]]));
    }
    let g = &snapshot.goal_m;
    o[OBS_GOAL_REL..OBS_GOAL_REL + 3].copy_from_slice(&[g[0] - p[0], g[1] - p[1], g[2] - p[2]]);
    let goal_q = &snapshot.goal_joints_rad;
    for ((dst, g), q) in o[OBS_GOAL_JOINTS..OBS_GOAL_JOINTS + 6]
        .iter_mut()
        .zip(goal_q.iter())
        .zip(joints.rad.iter())
    {
        *dst = (g - q) / PI;
    }
    let c = clearances_m(tcp, chain.tool(), gripper_closed, holding, snapshot);
    o[OBS_CLEARANCE..OBS_CLEARANCE + OBS_CLEARANCES].copy_from_slice(&c);
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use twinarm_shared::JAKA_ZU3;

    fn snapshot() -> SceneSnapshot {
        SceneSnapshot {
            target_m: [0.1, 0.45, 0.03],
            target_yaw_rad: 0.3,
            place_m: [0.0, -0.5, 0.0315],
            goal_m: [0.1, 0.45, 0.035],
            goal_joints_rad: [1.5, 1.4, -1.5, 1.6, 1.57, 0.1],
            ..SceneSnapshot::EMPTY
        }
        .with_obstacle([-0.1, 0.45, 0.045], 0.0, [0.06, 0.06, 0.09])
    }

    /// The arm over the picking area, flange down, joint 6 turned by 0.2 rad.
    fn q() -> JointVector {
        JointVector::from_rad([1.6, 1.5, -1.6, 1.7, 1.57, 0.2])
    }

    #[test]
    fn every_field_matches_an_independent_computation() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let s = snapshot();
        let o = build_observation(&chain, &q(), false, false, true, &s);
        let f = chain.forward(&q());
        // joints / pi
        for (v, q) in o[..6].iter().zip(q().rad) {
            assert!((v * PI - q).abs() < 1e-6);
        }
        // TCP = flange + 0.145 m along the flange z axis (the tool)
        let tcp = f.flange.t + f.flange.z_axis() * 0.145;
        for k in 0..3 {
            assert!((o[OBS_TCP + k] - tcp[k]).abs() < 1e-4, "tcp {k}");
        }
        // nearly straight down: the tilt is the angle of the z axis from -z
        let z = f.tcp.z_axis();
        let tilt = (-z.z).clamp(-1.0, 1.0).acos();
        assert!((o[OBS_GRIPPER_ROT + 2] - tilt).abs() < 1e-3);
        // for a near-vertical tool the yaw is the heading of its x axis
        let x = f.tcp.x_axis();
        let yaw = x.y.atan2(x.x);
        assert!((o[OBS_GRIPPER_ROT] - yaw.sin()).abs() < 2e-2);
        assert!((o[OBS_GRIPPER_ROT + 1] - yaw.cos()).abs() < 2e-2);
        assert!((o[OBS_GRIPPER_ROT].powi(2) + o[OBS_GRIPPER_ROT + 1].powi(2) - 1.0).abs() < 1e-5);
        // the target as in the snapshot; its yaw at 4x
        assert_eq!(o[OBS_TARGET..OBS_TARGET + 3], s.target_m);
        assert!((o[OBS_TARGET_ROT] - (1.2f32).sin()).abs() < 1e-6);
        assert!((o[OBS_TARGET_ROT + 1] - (1.2f32).cos()).abs() < 1e-6);
        // the yaw error: the quarter turn of 0.3 closest to the gripper's yaw, minus it
        let e = o[OBS_TARGET_ROT + 2];
        assert!(e.abs() <= PI / 4.0 + 1e-6);
        let k = ((yaw + e - 0.3) / (PI / 2.0)).round();
        assert!((yaw + e - 0.3 - k * PI / 2.0).abs() < 2e-2, "{e}");
        assert_eq!(o[OBS_PLACE..OBS_PLACE + 3], s.place_m);
        assert_eq!(
            [o[OBS_COLLIDED], o[OBS_GRIPPER_CLOSED], o[OBS_HOLDING]],
            [1.0, 0.0, 0.0]
        );
        // obstacles in the tool frame: the offset dotted with each tool axis
        let axes = [f.tcp.x_axis(), z.cross(&f.tcp.x_axis()), z];
        let rel = Vector3::new(-0.1, 0.45, 0.045) - tcp;
        for k in 0..3 {
            assert!((o[OBS_OBSTACLES_REL + k] - axes[k].dot(&rel)).abs() < 1e-4);
        }
        // its size, and its yaw against the gripper's at twice the angle
        assert_eq!(o[OBS_OBSTACLES_REL + 3..OBS_OBSTACLES_REL + 6], [0.06, 0.06, 0.09]);
        assert!((o[OBS_OBSTACLES_REL + 6] - (-2.0 * yaw).sin()).abs() < 4e-2);
        assert!((o[OBS_OBSTACLES_REL + 7] - (-2.0 * yaw).cos()).abs() < 4e-2);
        // the empty slots and cube slots read zeros
        assert!(
            o[OBS_OBSTACLES_REL + OBS_OBSTACLE_FIELDS..OBS_GOAL_REL]
                .iter()
                .all(|v| *v == 0.0)
        );
        // the same distance as in the world frame
        let n = Vector3::new(o[OBS_OBSTACLES_REL], o[OBS_OBSTACLES_REL + 1], o[OBS_OBSTACLES_REL + 2]).norm();
        assert!((n - rel.norm()).abs() < 1e-4);
        let rel = Vector3::new(0.1, 0.45, 0.035) - tcp;
        for k in 0..3 {
            assert!((o[OBS_GOAL_REL + k] - rel[k]).abs() < 1e-4);
        }
        // the goal joints minus the joints, / pi: by hand for joint 1 (1.5 - 1.6) and joint 6 (0.1 - 0.2)
        assert!((o[OBS_GOAL_JOINTS] - (-0.1 / PI)).abs() < 1e-6);
        assert!((o[OBS_GOAL_JOINTS + 5] - (-0.1 / PI)).abs() < 1e-6);
        for (k, (g, q)) in s.goal_joints_rad.iter().zip(q().rad).enumerate() {
            assert!((o[OBS_GOAL_JOINTS + k] * PI - (g - q)).abs() < 1e-6, "goal joint {k}");
        }
        // clearances: each point's distance to the one present obstacle, by the box formula
        let pts = crate::clearance::clearance_points_tcp(&twinarm_shared::PAPER_CELL, chain.tool(), 0.045);
        for (k, p) in pts.iter().enumerate() {
            let w = f.tcp.r * p + f.tcp.t;
            let d = crate::clearance::box_signed_distance_m(&w, &[-0.1, 0.45, 0.045], &[0.03, 0.03, 0.045]);
            let want = d.clamp(twinarm_shared::CLEARANCE_FLOOR_M, twinarm_shared::CLEARANCE_CAP_M);
            assert!((o[OBS_CLEARANCE + k] - want).abs() < 1e-6, "clearance {k}");
        }
        assert_eq!(OBS_GOAL_JOINTS + 6, OBS_CLEARANCE);
        assert_eq!(OBS_CLEARANCE + OBS_CLEARANCES, OBS_DIM);
    }

    #[test]
    fn the_nearest_blocks_and_cubes_come_first_at_their_sizes() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let tcp = chain.tcp(&q());
        let at = |dx: f32, dy: f32| [tcp.t.x + dx, tcp.t.y + dy, tcp.t.z];
        // five blocks, the big one nearest the TCP by its surface though its centre is the farthest
        let s = SceneSnapshot::EMPTY
            .with_obstacle(at(0.3, 0.0), 0.0, [0.06, 0.06, 0.09])
            .with_obstacle(at(0.0, 0.12), 0.4, [0.05, 0.07, 0.09])
            .with_obstacle(at(-0.35, 0.0), 0.0, [0.6, 0.06, 0.3])
            .with_obstacle(at(0.0, -0.2), 0.0, [0.06, 0.06, 0.09])
            .with_cube(at(0.25, 0.0), 0.0)
            .with_cube(at(0.0, 0.05), 0.0)
            .with_cube(at(-0.15, 0.0), 0.0);
        let o = build_observation(&chain, &q(), false, false, false, &s);
        // slot sizes: the long block, the turned one, then the -0.2 one
        let size = |slot: usize| {
            let b = OBS_OBSTACLES_REL + OBS_OBSTACLE_FIELDS * slot + 3;
            [o[b], o[b + 1], o[b + 2]]
        };
        assert_eq!(size(0), [0.6, 0.06, 0.3]);
        assert_eq!(size(1), [0.05, 0.07, 0.09]);
        assert_eq!(size(2), [0.06, 0.06, 0.09]);
        let d2 = |b: usize| o[b] * o[b] + o[b + 1] * o[b + 1] + o[b + 2] * o[b + 2];
        // the third slot is the block 0.2 m off, not the one 0.3 m off
        assert!((d2(OBS_OBSTACLES_REL + 2 * OBS_OBSTACLE_FIELDS).sqrt() - 0.2).abs() < 1e-3);
        // cubes: 0.05 m, then 0.15 m
        assert!((d2(OBS_CUBES_REL).sqrt() - 0.05).abs() < 1e-3);
        assert!((d2(OBS_CUBES_REL + 3).sqrt() - 0.15).abs() < 1e-3);
        // the listing order of the snapshot does not matter
        let mut r = s;
        r.obstacles_m.swap(0, 3);
        r.obstacle_yaw_rad.swap(0, 3);
        r.obstacle_size_m.swap(0, 3);
        r.cubes_m.swap(0, 2);
        let p = build_observation(&chain, &q(), false, false, false, &r);
        assert_eq!(o.map(f32::to_bits), p.map(f32::to_bits));
    }

    #[test]
    fn relative_entries_are_clamped() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let s = SceneSnapshot::EMPTY.with_obstacle([5.0, -5.0, 0.045], 0.0, [0.06, 0.06, 0.09]);
        let o = build_observation(&chain, &q(), false, false, false, &s);
        assert!(
            o[OBS_OBSTACLES_REL..OBS_OBSTACLES_REL + 3]
                .iter()
                .all(|v| v.abs() <= OBS_REL_CAP_M)
        );
        assert!(
            o[OBS_OBSTACLES_REL..OBS_OBSTACLES_REL + 3]
                .iter()
                .any(|v| v.abs() == OBS_REL_CAP_M)
        );
    }

    #[test]
    fn a_held_cube_rides_at_the_tcp_with_no_yaw_error() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let o = build_observation(&chain, &q(), true, true, false, &snapshot());
        assert_eq!(o[OBS_TARGET..OBS_TARGET + 3], o[OBS_TCP..OBS_TCP + 3]);
        assert_eq!(o[OBS_TARGET_ROT + 2], 0.0);
        assert_eq!(
            [o[OBS_COLLIDED], o[OBS_GRIPPER_CLOSED], o[OBS_HOLDING]],
            [0.0, 1.0, 1.0]
        );
    }

    #[test]
    fn the_precomputed_tcp_form_gives_the_same_bits() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let a = build_observation(&chain, &q(), false, false, false, &snapshot());
        let b = build_observation_at(&chain, &chain.tcp(&q()), &q(), false, false, false, &snapshot());
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
    }
}
