//! The twin's state variables: joints, gripper opening and what the gripper
//! does with which cube.

use twinarm_rt_core::Iso;
use twinarm_shared::JointVector;

/// A cube attached rigidly to the tool centre point: its pose relative to the
/// TCP was fixed when it was grasped ([`crate::twin::Twin::attach_cube`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldCube {
    /// The cube's id in the scene.
    pub id: u8,
    /// The cube's centre frame in the TCP frame (its axes are the cube's
    /// edges, its size the cell's `cube_size_m`).
    pub tcp_to_cube: Iso,
    /// True while the cube rests on the table for release: then the held cube
    /// is not checked against the table. (Otherwise it is, with a margin of 0,
    /// so a cube set down 1-2 mm above the table is clear.)
    pub resting: bool,
}

impl HeldCube {
    /// The same cube, resting on the table or not.
    pub fn with_resting(self, resting: bool) -> Self {
        Self { resting, ..self }
    }
}

/// What the gripper does with the cubes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Grasp {
    /// Nothing held, no cube expected between the fingers: every contact counts.
    #[default]
    Free,
    /// The fingers are at (or on their way to) cube `id`, which still stands
    /// where the scene says: the fingers may touch it (approach, closing,
    /// opening after release). The palm and the links may not.
    AtCube(u8),
    /// The cube rides on the gripper: it is checked against the table,
    /// the obstacles and the other cubes; its place in the scene is empty.
    Holding(HeldCube),
}

impl Grasp {
    /// The id of the cube the gripper is at or holds.
    pub fn cube(&self) -> Option<u8> {
        match self {
            Self::Free => None,
            Self::AtCube(id) => Some(*id),
            Self::Holding(h) => Some(h.id),
        }
    }

    /// The held cube, when holding one.
    pub fn held(&self) -> Option<&HeldCube> {
        match self {
            Self::Holding(h) => Some(h),
            _ => None,
        }
    }

    /// The grasp that holds along a motion from a state with grasp `a` to one
    /// with grasp `b`: `a` when they are equal; when they differ only in the
    /// held cube's `resting` (lifting it off the table, setting it down), the
    /// resting one, so the cube is not checked against the table during that
    /// motion. `None` when the grasp changes otherwise.
    pub fn along_motion(a: &Grasp, b: &Grasp) -> Option<Grasp> {
        match (a, b) {
            _ if a == b => Some(*a),
            (Self::Holding(x), Self::Holding(y)) if x.id == y.id && x.tcp_to_cube == y.tcp_to_cube => {
                Some(Self::Holding(x.with_resting(true)))
            }
            _ => None,
        }
    }
}

/// One configuration of the twin: the arm's joints, the gripper opening and
/// the grasp.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwinState {
    /// Joint angles, radians.
    pub joints: JointVector,
    /// Gap between the fingers' inner faces, metres (0 ..= the cell's `max_opening_m`).
    pub opening_m: f32,
    /// What the gripper does with the cubes.
    pub grasp: Grasp,
}

impl TwinState {
    /// The arm at `joints` with the fingers `opening_m` apart, holding nothing.
    pub fn new(joints: JointVector, opening_m: f32) -> Self {
        Self {
            joints,
            opening_m,
            grasp: Grasp::Free,
        }
    }

    /// The same state with another grasp.
    pub fn with_grasp(self, grasp: Grasp) -> Self {
        Self { grasp, ..self }
    }

    /// The same state at other joints.
    pub fn with_joints(self, joints: JointVector) -> Self {
        Self { joints, ..self }
    }

    /// The same state with another opening.
    pub fn with_opening(self, opening_m: f32) -> Self {
        Self { opening_m, ..self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grasp_names_its_cube() {
        assert_eq!(Grasp::Free.cube(), None);
        assert_eq!(Grasp::AtCube(3).cube(), Some(3));
        let h = HeldCube {
            id: 5,
            tcp_to_cube: Iso::identity(),
            resting: false,
        };
        assert_eq!(Grasp::Holding(h).cube(), Some(5));
        assert_eq!(Grasp::Holding(h).held(), Some(&h));
        assert_eq!(Grasp::AtCube(3).held(), None);
    }

    #[test]
    fn a_motion_may_lift_a_held_cube_off_the_table_but_not_change_cubes() {
        let h = HeldCube {
            id: 5,
            tcp_to_cube: Iso::identity(),
            resting: false,
        };
        let lifted = Grasp::Holding(h);
        let resting = Grasp::Holding(h.with_resting(true));
        assert_eq!(Grasp::along_motion(&resting, &lifted), Some(resting));
        assert_eq!(Grasp::along_motion(&lifted, &lifted), Some(lifted));
        let other = Grasp::Holding(HeldCube { id: 6, ..h });
        assert_eq!(Grasp::along_motion(&lifted, &other), None);
        assert_eq!(Grasp::along_motion(&Grasp::Free, &Grasp::AtCube(5)), None);
    }

    #[test]
    fn builders_change_one_field() {
        let s = TwinState::new(JointVector::ZERO, 0.04);
        assert_eq!(s.grasp, Grasp::Free);
        let t = s.with_grasp(Grasp::AtCube(1)).with_opening(0.03);
        assert_eq!(t.grasp, Grasp::AtCube(1));
        assert_eq!(t.opening_m, 0.03);
        assert_eq!(t.joints, s.joints);
    }
}
