//! A plan: a short list of segments over one scene snapshot (docs/design.md), each
//! recording which method made it, and the digest of its certified trajectory.

use crate::joints::JointVector;

/// Most segments a plan holds.
pub const MAX_SEGMENTS: usize = 32;
/// Most waypoints a joint segment holds.
pub const MAX_WAYPOINTS: usize = 64;

/// Open or close the gripper.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
#[repr(u8)]
pub enum GripperCommand {
    /// Open to the full opening.
    Open,
    /// Close on the cube.
    Close,
}

/// The planning method that made a segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
#[repr(u8)]
pub enum Method {
    /// CCD inverse kinematics.
    Ik,
    /// The PPO policy.
    Policy,
}

/// One segment of a plan. Fixed capacity, no allocation: a joint segment is
/// large and a gripper segment small, which the core accepts.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
pub enum Segment {
    /// Straight lines in joint space through the waypoints (the first starts
    /// where the previous segment ended).
    Joint {
        /// Joint vectors to pass through, in order.
        waypoints: heapless::Vec<JointVector, MAX_WAYPOINTS>,
    },
    /// Open or close the gripper, the arm standing still.
    Gripper {
        /// What to do.
        command: GripperCommand,
    },
    /// Towards a TCP pose (tool straight down, yaw any quarter turn): one
    /// fixed-budget, warm-started CCD step per trajectory point, until converged.
    Cartesian {
        /// TCP position, metres, world frame.
        position_m: [f32; 3],
        /// Tool yaw (finger closing direction), radians; any quarter turn will do.
        yaw_rad: f32,
        /// Most CCD steps before the segment fails.
        max_steps: u16,
    },
    /// The int8 policy picks a +-1 degree step per joint, one decision per
    /// trajectory point (paper eq. 6).
    Policy(PolicySegment),
}

/// Which of the three curricula's policies drives a policy segment, and so
/// when the segment ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
#[repr(u8)]
pub enum PolicyCurriculum {
    /// Ends when the TCP is within `tolerance_m` of the goal; the policy's
    /// gripper choice is ignored.
    Approach = 0,
    /// Ends when the policy closes the gripper.
    Grab = 1,
    /// Ends when the policy opens the gripper.
    Place = 2,
}

impl PolicyCurriculum {
    /// All three, in index order.
    pub const ALL: [Self; 3] = [Self::Approach, Self::Grab, Self::Place];

    /// The index (0 approach, 1 grab, 2 place).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// A policy segment: goal, curriculum, seed, step budget.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PolicySegment {
    /// The hand-over point for the TCP (the observation's goal), metres.
    pub goal_m: [f32; 3],
    /// The joints whose TCP is `goal_m` (the plan's configuration at the
    /// hand-over point; the observation's goal joints), radians.
    pub goal_joints_rad: [f32; 6],
    /// An approach segment ends when the TCP is this close to the goal, metres.
    pub tolerance_m: f32,
    /// Whose policy, and when the segment ends.
    pub curriculum: PolicyCurriculum,
    /// Seed of the action sampler (stream: the segment index).
    pub seed: u64,
    /// Most decisions before the segment fails.
    pub max_steps: u32,
    /// Sample actions from the softmax (true) or take the greedy ones.
    pub stochastic: bool,
}

/// A segment with the method that made it and what it is for.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PlanSegment {
    /// The motion.
    pub segment: Segment,
    /// Who made it.
    pub made_by: Method,
    /// The task phase it serves (e.g. `Phase::Approach`).
    pub phase: Phase,
}

/// Phases of a pick-and-place task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
#[repr(u8)]
pub enum Phase {
    /// From the start pose to above the cube.
    Approach,
    /// Down to the cube, close.
    Grasp,
    /// Up with the cube and across to above the place target.
    Transfer,
    /// Down to the place target, open.
    Place,
    /// Up and away.
    Retreat,
}

/// A plan for one task.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Plan {
    /// The cube picked.
    pub cube_id: u8,
    /// Where the arm starts.
    pub start: JointVector,
    /// The segments, in order.
    pub segments: heapless::Vec<PlanSegment, MAX_SEGMENTS>,
    /// [`trajectory_digest`] of the certified joint trajectory.
    pub trajectory_digest: u64,
}

/// FNV-1a over the bits of every joint of every point: the real-time core
/// recomputes it and refuses a plan whose trajectory differs by one bit.
///
/// The points are the plan's trajectory points (the vertices of its joint
/// path, see `rt_core::controller`): the start, every joint waypoint, the
/// joints standing still at each gripper command, every CCD step of a
/// Cartesian segment and every decision of a policy segment; each joint's
/// `f32` bits, little-endian, joint 1 first.
pub fn trajectory_digest(points: impl IntoIterator<Item = JointVector>) -> u64 {
    let mut d = TrajectoryDigest::new();
    for q in points {
        d.push(&q);
    }
    d.value()
}

/// [`trajectory_digest`] computed point by point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrajectoryDigest {
    hash: u64,
    points: u32,
}

impl Default for TrajectoryDigest {
    fn default() -> Self {
        Self::new()
    }
}

impl TrajectoryDigest {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0100_0000_01b3;

    /// The digest of no points.
    pub const fn new() -> Self {
        Self {
            hash: Self::OFFSET,
            points: 0,
        }
    }

    /// Adds one point.
    #[inline]
    pub fn push(&mut self, q: &JointVector) {
        for v in q.rad {
            for b in v.to_bits().to_le_bytes() {
                self.hash ^= u64::from(b);
                self.hash = self.hash.wrapping_mul(Self::PRIME);
            }
        }
        self.points = self.points.wrapping_add(1);
    }

    /// The digest so far.
    pub fn value(&self) -> u64 {
        self.hash
    }

    /// Points added so far.
    pub fn points(&self) -> u32 {
        self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digest_changes_with_one_bit_of_one_joint() {
        let a = [JointVector::ZERO, JointVector::from_rad([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])];
        let mut b = a;
        b[1].rad[4] = f32::from_bits(b[1].rad[4].to_bits() ^ 1);
        assert_ne!(trajectory_digest(a), trajectory_digest(b));
        assert_eq!(trajectory_digest(a), trajectory_digest(a));
    }

    #[test]
    fn the_incremental_digest_equals_the_whole_one() {
        let a = [
            JointVector::ZERO,
            JointVector::from_rad([0.1, -0.2, 0.3, 0.4, 0.5, 0.6]),
        ];
        let mut d = TrajectoryDigest::new();
        assert_eq!(d.value(), trajectory_digest([]));
        d.push(&a[0]);
        d.push(&a[1]);
        assert_eq!(d.value(), trajectory_digest(a));
        assert_eq!(d.points(), 2);
    }
}
