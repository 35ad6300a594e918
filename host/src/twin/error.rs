//! Why the twin refuses an input.

use twinarm_shared::{CellError, ModelError, SceneError};

/// A bad input to the twin: its construction (model, cell, scene, config) or a
/// query (a state it cannot stand for). Every variant says what is wrong.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TwinError {
    /// The robot model is refused.
    #[error("robot model: {0}")]
    Model(#[from] ModelError),
    /// The cell is refused.
    #[error("cell: {0}")]
    Cell(#[from] CellError),
    /// The scene is refused.
    #[error("scene: {0}")]
    Scene(#[from] SceneError),
    /// A [`crate::twin::TwinConfig`] field is NaN, infinite or out of range.
    #[error("twin config: {field} must be {requirement}")]
    Config {
        /// The field.
        field: &'static str,
        /// What it must be.
        requirement: &'static str,
    },
    /// A joint angle is NaN or infinite.
    #[error("joint_{} is not a finite number", .joint + 1)]
    JointNotFinite {
        /// The joint, 0-based.
        joint: u8,
    },
    /// A joint angle is outside the model's limits.
    #[error("joint_{}: {value_rad} rad is outside its limits {lower_rad} ..= {upper_rad} rad", .joint + 1)]
    JointOutOfLimits {
        /// The joint, 0-based.
        joint: u8,
        /// The angle given, radians.
        value_rad: f32,
        /// The lower limit, radians.
        lower_rad: f32,
        /// The upper limit, radians.
        upper_rad: f32,
    },
    /// The gripper opening is NaN, negative or beyond the gripper's maximum.
    #[error("gripper opening {opening_m} m is outside 0 ..= {max_m} m")]
    OpeningOutOfRange {
        /// The opening given, metres.
        opening_m: f32,
        /// The gripper's largest opening, metres.
        max_m: f32,
    },
    /// The grasp names a cube the scene does not have.
    #[error("cube {0} is not in the scene")]
    UnknownCube(u8),
    /// A held cube's attachment pose has a NaN or infinite entry, or its
    /// rotation is not a rotation (columns not orthonormal within 1e-3), or
    /// it puts the cube 1 m or more from the TCP.
    #[error("held cube {0}: its pose relative to the TCP is not a finite rigid transform")]
    BadAttachment(u8),
    /// Two consecutive states of a motion or path differ in their grasp while
    /// the joints or the opening change too (a grasp may change only while
    /// the arm and the fingers stand still).
    #[error("path states {from} -> {}: the grasp changes while the arm or the fingers move", .from + 1)]
    GraspChangesInMotion {
        /// Index of the first of the two states.
        from: usize,
    },
    /// A query's distance cutoff is NaN.
    #[error("the clearance cutoff is not a number")]
    CutoffNotANumber,
    /// A path with no states.
    #[error("the path has no states")]
    EmptyPath,
}
