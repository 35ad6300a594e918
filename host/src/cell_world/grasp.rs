//! The grasp rule: what closing the fingers does to a cube, from where the
//! cube lies in the tool frame (the TCP, x the direction the fingers close,
//! z the approach direction) and the gap the fingers close from.
//!
//! The fingers are the twin's (`crate::twin`'s gripper bodies): two pads of
//! the gripper's finger size hanging from the palm's bottom face to the
//! fingertips, their inner faces half the gap either side of the TCP. A
//! cube is gripped when it lies between them: its extent along the closing
//! axis inside the gap, at least [`MIN_PAD_HEIGHT_M`] of the pads' height
//! and at least half the pads' width on it. Closing then centres it between
//! the pads and squares it to them (a parallel gripper's jaws push a free
//! cube so), and the fingers stop at the cube's width.
//!
//! Contact (reported, the cube not moved: the simple model): a pad that
//! overlaps the cube's footprint across the closing axis (the finger came
//! down on the cube), or pads on less than half their width of it (they
//! close on its edge and it slips out). Anything else is nothing between the
//! fingers: they close fully.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use twinarm_rt_core::Iso;
use twinarm_shared::GripperSpec;

use super::body::inverse;

/// The least height of the pads a gripped cube must span, metres (chosen:
/// less and the pads only brush its top edge).
pub const MIN_PAD_HEIGHT_M: f32 = 0.005;

/// What closing the fingers does to one cube.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GraspOutcome {
    /// The cube is gripped: held at `tcp_to_cube` (centred and squared),
    /// the fingers stopping at `width_m`.
    Gripped {
        /// The held cube's centre frame in the TCP frame.
        tcp_to_cube: Iso,
        /// The fingers' gap on it, metres.
        width_m: f32,
    },
    /// The fingers touch the cube but do not hold it.
    Contact(ContactKind),
    /// The cube is not between the fingers.
    Clear,
}

/// How the fingers touch a cube they do not hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactKind {
    /// A finger stands on the cube's footprint (it came down on it).
    FingerOnCube,
    /// The pads close on the cube's edge, less than half their width on it.
    PadsOnEdge,
}

impl ContactKind {
    /// In words.
    pub fn describe(self) -> &'static str {
        match self {
            Self::FingerOnCube => "a finger came down on the cube",
            Self::PadsOnEdge => "the pads closed on the cube's edge and it slipped out",
        }
    }
}

/// A signed permutation near `r`: each column's largest component kept as
/// +-1 (the cube's edges made parallel to the tool's axes).
fn squared(r: &Matrix3<f32>) -> Matrix3<f32> {
    let mut out = Matrix3::zeros();
    let mut used = [false; 3];
    for c in 0..3 {
        let col = r.column(c);
        let mut best = None;
        for k in 0..3 {
            if used[k] {
                continue;
            }
            if best.is_none_or(|b: usize| col[k].abs() > col[b].abs()) {
                best = Some(k);
            }
        }
        let k = best.unwrap_or(c);
        used[k] = true;
        out[(k, c)] = if col[k] < 0.0 { -1.0 } else { 1.0 };
    }
    out
}

/// What closing the fingers from `opening_m` at `tcp` does to the cube
/// whose centre frame is `cube` (half sizes of `cube_size_m`); `tcp_z_m`:
/// the TCP's distance from the flange face along the approach axis.
pub fn grasp_outcome(
    gripper: &GripperSpec,
    tcp_z_m: f32,
    tcp: &Iso,
    cube: &Iso,
    cube_size_m: &[f32; 3],
    opening_m: f32,
) -> GraspOutcome {
    let rel = inverse(tcp).compose(cube);
    let half = Vector3::new(cube_size_m[0], cube_size_m[1], cube_size_m[2]) / 2.0;
    // the cube's half extent along each tool axis
    let ext = rel.r.abs() * half;
    let p = rel.t;
    let [fx, fy, _] = gripper.finger_size_m;
    let pad_top_z = gripper.palm_size_m[2] - tcp_z_m;
    let pad_tip_z = gripper.fingertip_length_m() - tcp_z_m;
    let overlap_z = (p.z + ext.z).min(pad_tip_z) - (p.z - ext.z).max(pad_top_z);
    let overlap_y = (p.y + ext.y).min(fy / 2.0) - (p.y - ext.y).max(-fy / 2.0);
    if overlap_z < MIN_PAD_HEIGHT_M || overlap_y <= 0.0 {
        return GraspOutcome::Clear;
    }
    let inner = opening_m / 2.0;
    let near = p.x.abs() - ext.x;
    let far = p.x.abs() + ext.x;
    if near >= inner + fx {
        return GraspOutcome::Clear;
    }
    if far > inner {
        return GraspOutcome::Contact(ContactKind::FingerOnCube);
    }
    if overlap_y < fy / 2.0 {
        return GraspOutcome::Contact(ContactKind::PadsOnEdge);
    }
    let r = squared(&rel.r);
    let width_m = (r.abs() * half).x * 2.0;
    GraspOutcome::Gripped {
        tcp_to_cube: Iso {
            r,
            t: Vector3::new(0.0, p.y, p.z),
        },
        width_m,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]

    use twinarm_shared::PAPER_CELL;

    use super::*;
    use crate::cell_world::body::{CubeBody, yaw_rotation};

    const TCP_Z_M: f32 = 0.145;

    /// The tool straight down over `xy` at height `z`, its closing axis turned by `yaw`.
    fn tool_down(xy: [f32; 2], z: f32, yaw: f32) -> Iso {
        let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        Iso {
            r: yaw_rotation(yaw) * down,
            t: Vector3::new(xy[0], xy[1], z),
        }
    }

    fn outcome(cube_xy: [f32; 2], cube_yaw: f32, opening_m: f32) -> GraspOutcome {
        let cell = PAPER_CELL;
        // the planner's standard grasp: the TCP 5 mm above the cube's middle
        let tcp = tool_down([0.0, 0.4], cell.cube_size_m[2] / 2.0 + 0.005, 0.0);
        let cube = CubeBody {
            id: 0,
            xy_m: cube_xy,
            bottom_z_m: 0.0,
            yaw_rad: cube_yaw,
        };
        grasp_outcome(
            &cell.gripper,
            TCP_Z_M,
            &tcp,
            &cube.frame(&cell.cube_size_m),
            &cell.cube_size_m,
            opening_m,
        )
    }

    #[test]
    fn a_cube_between_the_fingers_is_gripped_centred_at_its_width() {
        let open = PAPER_CELL.approach_opening_m();
        for (dx, dy, yaw) in [
            (0.0, 0.0, 0.0),
            (0.006, 0.0, 0.0),
            (-0.004, 0.005, 0.03),
            (0.0, -0.009, -0.05),
            (0.0, 0.0, 0.7),
        ] {
            let GraspOutcome::Gripped { tcp_to_cube, width_m } = outcome([dx, 0.4 + dy], yaw, open) else {
                panic!(
                    "({dx}, {dy}, {yaw}) not gripped: {:?}",
                    outcome([dx, 0.4 + dy], yaw, open)
                );
            };
            assert!((width_m - 0.03).abs() < 1e-6);
            // centred along the closing axis, still off along the pads by as much as it was
            assert!(tcp_to_cube.t.x.abs() < 1e-6);
            assert!((tcp_to_cube.t.y.abs() - dy.abs()).abs() < 1e-5, "{tcp_to_cube:?}");
            // squared: the cube's edges along the tool's axes, its top up (tool z down)
            assert_eq!(tcp_to_cube.r[(2, 2)], -1.0);
        }
    }

    #[test]
    fn a_cube_beside_the_fingers_is_not_gripped() {
        let open = PAPER_CELL.approach_opening_m();
        // 2 cm off along the pads: 5 mm of the 20 mm pads on it
        assert_eq!(
            outcome([0.0, 0.42], 0.0, open),
            GraspOutcome::Contact(ContactKind::PadsOnEdge)
        );
        // 4 cm off along the pads: clear of them
        assert_eq!(outcome([0.0, 0.44], 0.0, open), GraspOutcome::Clear);
        // 2 cm off across: under a finger
        assert_eq!(
            outcome([0.02, 0.4], 0.0, open),
            GraspOutcome::Contact(ContactKind::FingerOnCube)
        );
        // 6 cm off across: beyond the finger
        assert_eq!(outcome([0.06, 0.4], 0.0, open), GraspOutcome::Clear);
        // turned 45 degrees and 1 cm off across: its diagonal reaches under a finger
        assert_eq!(
            outcome([0.01, 0.4], core::f32::consts::FRAC_PI_4, open),
            GraspOutcome::Contact(ContactKind::FingerOnCube)
        );
        // fingers closed already: nothing fits
        assert_eq!(
            outcome([0.0, 0.4], 0.0, 0.01),
            GraspOutcome::Contact(ContactKind::FingerOnCube)
        );
    }

    #[test]
    fn a_cube_below_the_fingertips_is_not_between_them() {
        let cell = PAPER_CELL;
        // the TCP 10 cm above the grasp height
        let tcp = tool_down([0.0, 0.4], cell.cube_size_m[2] / 2.0 + 0.105, 0.0);
        let cube = CubeBody {
            id: 0,
            xy_m: [0.0, 0.4],
            bottom_z_m: 0.0,
            yaw_rad: 0.0,
        };
        let o = grasp_outcome(
            &cell.gripper,
            TCP_Z_M,
            &tcp,
            &cube.frame(&cell.cube_size_m),
            &cell.cube_size_m,
            cell.approach_opening_m(),
        );
        assert_eq!(o, GraspOutcome::Clear);
    }
}
