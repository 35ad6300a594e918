//! A plan: a short list of segments over one scene snapshot (DESIGN.md), each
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
pub fn trajectory_digest(points: impl IntoIterator<Item = JointVector>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for q in points {
        for v in q.rad {
            for b in v.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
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
}
