//! A planned task: the plan, its joint trajectory point by point with the
//! gripper state, and how long planning took.

use serde::Serialize;
use twinarm_shared::{JointVector, Phase, Plan};

/// One point of the joint trajectory: the arm's joints, the finger gap and
/// the cube held (if any). Consecutive points are joined by straight lines in
/// joint space with the gripper state of the later point's predecessor; a
/// change of gripper state happens standing still.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrajectoryPoint {
    /// Joint angles, radians.
    pub joints: JointVector,
    /// Gap between the fingers, metres.
    pub opening_m: f32,
    /// The id of the cube held in the fingers.
    pub held_cube: Option<u8>,
    /// The task phase the point belongs to.
    pub phase: Phase,
}

/// A plan and the trajectory it stands for.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannedTask {
    /// The plan (segments, method per segment, trajectory digest).
    pub plan: Plan,
    /// Every point of the trajectory, in order.
    pub trajectory: Vec<TrajectoryPoint>,
    /// Whether the tool had to tilt for some waypoint (out of reach straight down).
    pub tilted: bool,
}

impl PlannedTask {
    /// Total joint-space path length, radians: the sum of the Euclidean norms
    /// of the steps between consecutive points.
    pub fn path_length_rad(&self) -> f32 {
        self.trajectory
            .windows(2)
            .map(|w| {
                let d: f32 = w[0]
                    .joints
                    .rad
                    .iter()
                    .zip(w[1].joints.rad.iter())
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                d.sqrt()
            })
            .sum()
    }
}
