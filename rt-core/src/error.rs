//! Errors of the core's kinematics.

use core::fmt;

use twinarm_shared::ModelError;

/// Why an IK request was refused (an unconverged solve is not an error: its
/// result says `converged: false`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum IkError {
    /// The target position or yaw is NaN or infinite.
    TargetNotFinite,
    /// A target coordinate is beyond [`crate::MAX_TARGET_DISTANCE_M`].
    TargetOutOfRange,
    /// The seed joint vector holds NaN or infinity.
    SeedNotFinite,
    /// A seed joint is outside its limits (joint index, 0-based).
    SeedOutsideLimits(u8),
    /// The robot model was refused.
    Model(ModelError),
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::TargetNotFinite => write!(f, "IK target is not finite (NaN or infinity)"),
            Self::TargetOutOfRange => {
                write!(f, "IK target is beyond {} m of the base", crate::MAX_TARGET_DISTANCE_M)
            }
            Self::SeedNotFinite => write!(f, "IK seed holds a non-finite joint angle"),
            Self::SeedOutsideLimits(i) => write!(f, "IK seed joint {} is outside its limits", i + 1),
            Self::Model(e) => write!(f, "robot model: {e}"),
        }
    }
}

impl core::error::Error for IkError {}

impl From<ModelError> for IkError {
    fn from(e: ModelError) -> Self {
        Self::Model(e)
    }
}
