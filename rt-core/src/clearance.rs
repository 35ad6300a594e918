//! The clearances the observation carries: for fixed points of the
//! gripper and the held cube, the signed distance to the nearest obstacle
//! block or other cube, computed from the TCP frame and the scene snapshot
//! alone.
//!
//! The gripper is the paper's cell's ([`PAPER_CELL`]: palm and finger boxes,
//! cube size). Each block is of its own size (the snapshot's), upright at
//! its centre, turned by its yaw; the other cubes are of the cell's cube
//! size, turned by theirs (at yaw 0 the turn leaves the distance bit for
//! bit as an axis-aligned box's). The points sit on
//! the gripper's centre planes (finger centre lines, palm and held-cube
//! bottom corners), so a clearance is that of the point, not of the box
//! around it: the measure a policy needs to tell "closing in" from "clear",
//! not a collision check (the twin certifies every path).

use nalgebra::Vector3;
use twinarm_shared::{CLEARANCE_CAP_M, CLEARANCE_FLOOR_M, CellSpec, OBS_CLEARANCES, PAPER_CELL, SceneSnapshot};

use crate::kinematics::Iso;

/// The finger gap the observation assumes: the cube's width while holding,
/// shut when closed on nothing, the approach opening when open, metres.
pub fn observed_opening_m(cell: &CellSpec, gripper_closed: bool, holding: bool) -> f32 {
    match (holding, gripper_closed) {
        (true, _) => cell.cube_size_m[0],
        (false, true) => 0.0,
        (false, false) => cell.approach_opening_m(),
    }
}

/// The clearance points in the TCP frame (`tool`: the TCP in the flange
/// frame), in the layout's order: left finger tip and root, right finger
/// tip and root, the palm's four bottom corners, the held cube's four
/// bottom corners (its centre at the TCP, upright in the tool frame).
pub fn clearance_points_tcp(cell: &CellSpec, tool: &Iso, opening_m: f32) -> [Vector3<f32>; OBS_CLEARANCES] {
    let g = &cell.gripper;
    let finger_x = opening_m / 2.0 + g.finger_size_m[0] / 2.0;
    let (root_z, tip_z) = (g.palm_size_m[2], g.fingertip_length_m());
    let (px, py) = (g.palm_size_m[0] / 2.0, g.palm_size_m[1] / 2.0);
    let flange = [
        [-finger_x, 0.0, tip_z],
        [-finger_x, 0.0, root_z],
        [finger_x, 0.0, tip_z],
        [finger_x, 0.0, root_z],
        [-px, -py, root_z],
        [px, -py, root_z],
        [-px, py, root_z],
        [px, py, root_z],
    ];
    let [cx, cy, cz] = cell.cube_size_m.map(|v| v / 2.0);
    let mut out = [Vector3::zeros(); OBS_CLEARANCES];
    for (dst, f) in out.iter_mut().zip(flange.iter()) {
        // the flange point in the TCP frame: tool^-1 * f
        *dst = tool.r.transpose() * (Vector3::from(*f) - tool.t);
    }
    let cube = [[-cx, -cy, cz], [cx, -cy, cz], [-cx, cy, cz], [cx, cy, cz]];
    for (dst, c) in out[flange.len()..].iter_mut().zip(cube.iter()) {
        *dst = Vector3::from(*c);
    }
    out
}

/// Signed distance from `p` to the axis-aligned box at `centre` with
/// half-extents `half`: positive outside, negative inside, metres.
pub fn box_signed_distance_m(p: &Vector3<f32>, centre: &[f32; 3], half: &[f32; 3]) -> f32 {
    let d = [
        (p.x - centre[0]).abs() - half[0],
        (p.y - centre[1]).abs() - half[1],
        (p.z - centre[2]).abs() - half[2],
    ];
    let outside = libm::sqrtf(d.iter().map(|v| v.max(0.0) * v.max(0.0)).sum::<f32>());
    let inside = d[0].max(d[1]).max(d[2]).min(0.0);
    outside + inside
}

/// Signed distance from `p` to the upright box at `centre` turned by
/// `yaw_rad` about the vertical, half-extents `half` in its own frame, metres.
pub fn turned_box_signed_distance_m(p: &Vector3<f32>, centre: &[f32; 3], yaw_rad: f32, half: &[f32; 3]) -> f32 {
    turned_box_distance_sc_m(p, centre, libm::sincosf(yaw_rad), half)
}

/// As [`turned_box_signed_distance_m`] with the yaw's sine and cosine given.
pub(crate) fn turned_box_distance_sc_m(
    p: &Vector3<f32>,
    centre: &[f32; 3],
    (s, c): (f32, f32),
    half: &[f32; 3],
) -> f32 {
    let (dx, dy) = (p.x - centre[0], p.y - centre[1]);
    // the offset in the box's frame: rotated by -yaw
    let local = Vector3::new(c * dx + s * dy, -s * dx + c * dy, p.z - centre[2]);
    box_signed_distance_m(&local, &[0.0; 3], half)
}

/// The observation's clearances at TCP frame `tcp` (`tool`: the TCP in the
/// flange frame): each point's signed distance to the nearest snapshot
/// obstacle (its own size and yaw) or other cube (the cell's cube size),
/// clamped to `[CLEARANCE_FLOOR_M, CLEARANCE_CAP_M]`. Bounded work
/// (`OBS_CLEARANCES x (SNAPSHOT_OBSTACLES + SNAPSHOT_CUBES)` box
/// distances), no allocation; non-finite inputs give non-finite (or
/// clamped) entries.
pub fn clearances_m(
    tcp: &Iso,
    tool: &Iso,
    gripper_closed: bool,
    holding: bool,
    snapshot: &SceneSnapshot,
) -> [f32; OBS_CLEARANCES] {
    let cell = &PAPER_CELL;
    let cube_half = cell.cube_size_m.map(|v| v / 2.0);
    let halves = snapshot.obstacle_size_m.map(|s| s.map(|v| v / 2.0));
    let points = clearance_points_tcp(cell, tool, observed_opening_m(cell, gripper_closed, holding));
    // each box's turn once, not once per point
    let turns = snapshot.obstacle_yaw_rad.map(libm::sincosf);
    let cube_turns = snapshot.cube_yaw_rad.map(libm::sincosf);
    let mut out = [CLEARANCE_CAP_M; OBS_CLEARANCES];
    for (dst, p) in out.iter_mut().zip(points.iter()) {
        let w = tcp.r * p + tcp.t;
        let mut near = CLEARANCE_CAP_M;
        for ((ob, sc), half) in snapshot.obstacles_m.iter().zip(turns.iter()).zip(halves.iter()) {
            near = near.min(turned_box_distance_sc_m(&w, ob, *sc, half));
        }
        for (c, sc) in snapshot.cubes_m.iter().zip(cube_turns.iter()) {
            near = near.min(turned_box_distance_sc_m(&w, c, *sc, &cube_half));
        }
        *dst = near.max(CLEARANCE_FLOOR_M);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Chain;
    use twinarm_shared::{JAKA_ZU3, JointVector};

    #[test]
    fn box_distance_matches_hand_computed_values() {
        let c = [0.0, 0.0, 0.0];
        let h = [0.03, 0.03, 0.045];
        // straight out from a face
        let d = box_signed_distance_m(&Vector3::new(0.05, 0.0, 0.0), &c, &h);
        assert!((d - 0.02).abs() < 1e-6, "{d}");
        // off a corner: sqrt(0.01^2 + 0.02^2 + 0.005^2)
        let d = box_signed_distance_m(&Vector3::new(0.04, -0.05, 0.05), &c, &h);
        assert!((d - 0.000_525f32.sqrt()).abs() < 1e-6, "{d}");
        // inside: the nearest face is 5 mm away
        let d = box_signed_distance_m(&Vector3::new(0.025, 0.0, 0.0), &c, &h);
        assert!((d + 0.005).abs() < 1e-6, "{d}");
    }

    #[test]
    fn a_turned_box_is_the_axis_aligned_one_seen_from_its_frame() {
        let (c, h) = ([0.1, 0.45, 0.045], [0.03, 0.03, 0.045]);
        let p = Vector3::new(0.16, 0.47, 0.02);
        // yaw 0: the same bits as the axis-aligned box
        assert_eq!(
            turned_box_signed_distance_m(&p, &c, 0.0, &h),
            box_signed_distance_m(&p, &c, &h)
        );
        // turned 45 degrees, a point on the box's +x diagonal axis 50 mm out from
        // the centre is 50 - 30 = 20 mm from the face
        let a = core::f32::consts::FRAC_PI_4;
        let q = Vector3::new(c[0] + 0.05 * a.cos(), c[1] + 0.05 * a.sin(), c[2]);
        let d = turned_box_signed_distance_m(&q, &c, a, &h);
        assert!((d - 0.02).abs() < 1e-6, "{d}");
        // the unturned box's corner is nearer: sqrt(2) (50 / sqrt(2) - 30) = 7.6 mm
        let ax = box_signed_distance_m(&q, &c, &h);
        let want = 2f32.sqrt() * (0.05 / 2f32.sqrt() - 0.03);
        assert!((ax - want).abs() < 1e-6, "{ax}");
        // a quarter turn of a square block changes nothing (to rounding)
        let quarter = turned_box_signed_distance_m(&p, &c, core::f32::consts::FRAC_PI_2, &h);
        assert!((quarter - box_signed_distance_m(&p, &c, &h)).abs() < 1e-6);
    }

    #[test]
    fn opening_follows_the_gripper_state() {
        let cell = &PAPER_CELL;
        assert!((observed_opening_m(cell, true, true) - 0.03).abs() < 1e-6);
        assert_eq!(observed_opening_m(cell, true, false), 0.0);
        assert!((observed_opening_m(cell, false, false) - 0.045).abs() < 1e-6);
    }

    #[test]
    fn points_sit_where_the_gripper_is() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let pts = clearance_points_tcp(&PAPER_CELL, chain.tool(), 0.045);
        // the TCP is 145 mm out along the flange's z; fingertips at 160 mm
        let tip = pts[0];
        assert!((tip - Vector3::new(-0.0275, 0.0, 0.015)).norm() < 1e-6, "{tip}");
        assert!((pts[3] - Vector3::new(0.0275, 0.0, -0.04)).norm() < 1e-6);
        assert!((pts[7] - Vector3::new(0.045, 0.025, -0.04)).norm() < 1e-6);
        assert!((pts[8] - Vector3::new(-0.015, -0.015, 0.03)).norm() < 1e-6);
    }

    #[test]
    fn a_fingertip_beside_an_obstacle_reads_its_gap() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let q = JointVector::from_rad([1.6, 1.5, -1.6, 1.7, 1.57, 0.2]);
        let tcp = chain.tcp(&q);
        let pts = clearance_points_tcp(&PAPER_CELL, chain.tool(), 0.045);
        let tip = tcp.r * pts[0] + tcp.t;
        // an obstacle whose +x face is 12 mm from the left fingertip, level with it
        let ob = [tip.x - 0.012 - 0.03, tip.y, tip.z];
        let s = SceneSnapshot::EMPTY.with_obstacle(ob, 0.0, [0.06, 0.06, 0.09]);
        let c = clearances_m(&tcp, chain.tool(), false, false, &s);
        assert!((c[0] - 0.012).abs() < 1e-5, "{c:?}");
        assert!(c.iter().all(|v| (CLEARANCE_FLOOR_M..=CLEARANCE_CAP_M).contains(v)));
        // every point is at least as far as the brute-force distance says
        for (k, p) in pts.iter().enumerate() {
            let w = tcp.r * p + tcp.t;
            let want = box_signed_distance_m(&w, &ob, &[0.03, 0.03, 0.045]).clamp(CLEARANCE_FLOOR_M, CLEARANCE_CAP_M);
            assert_eq!(c[k], want);
        }
        // nothing near: every entry is the cap
        assert!(
            clearances_m(&tcp, chain.tool(), false, false, &SceneSnapshot::EMPTY)
                .iter()
                .all(|v| *v == CLEARANCE_CAP_M)
        );
    }

    #[test]
    fn a_block_counts_at_its_own_turned_size_and_another_cube_counts_too() {
        let chain = Chain::new(&JAKA_ZU3).unwrap();
        let q = JointVector::from_rad([1.6, 1.5, -1.6, 1.7, 1.57, 0.2]);
        let tcp = chain.tcp(&q);
        let pts = clearance_points_tcp(&PAPER_CELL, chain.tool(), 0.045);
        let world: [Vector3<f32>; OBS_CLEARANCES] = pts.map(|p| tcp.r * p + tcp.t);
        let tip = world[0];
        // a long, turned block some 34 mm beside the left fingertip, level with it
        let (centre, yaw, size) = ([tip.x - 0.06, tip.y + 0.02, tip.z], 0.7, [0.12, 0.04, 0.1]);
        let half = size.map(|v| v / 2.0);
        let s = SceneSnapshot::EMPTY.with_obstacle(centre, yaw, size);
        let c = clearances_m(&tcp, chain.tool(), false, false, &s);
        for (k, w) in world.iter().enumerate() {
            let want = turned_box_signed_distance_m(w, &centre, yaw, &half).clamp(CLEARANCE_FLOOR_M, CLEARANCE_CAP_M);
            assert_eq!(c[k], want, "{k}");
        }
        // not the cell's block: at the cell's size the tip would read otherwise
        let cell_half = PAPER_CELL.obstacle_size_m.map(|v| v / 2.0);
        let at_cell =
            turned_box_signed_distance_m(&tip, &centre, yaw, &cell_half).clamp(CLEARANCE_FLOOR_M, CLEARANCE_CAP_M);
        assert!((c[0] - at_cell).abs() > 1e-3, "{} {at_cell}", c[0]);
        // another cube nearer than the block: the clearance is the cube's
        let cube_half = PAPER_CELL.cube_size_m.map(|v| v / 2.0);
        let cube = [tip.x + 0.008 + cube_half[0], tip.y, tip.z];
        let with_cube = s.with_cube(cube, 0.0);
        let c = clearances_m(&tcp, chain.tool(), false, false, &with_cube);
        assert!((c[0] - 0.008).abs() < 1e-5, "{c:?}");
    }
}
