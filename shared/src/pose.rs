//! Poses: position in metres and a unit quaternion.

/// A rigid pose in the world frame: position in metres and orientation as a
/// unit quaternion `[w, x, y, z]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct Pose {
    /// Position, metres.
    pub position_m: [f32; 3],
    /// Orientation, unit quaternion `[w, x, y, z]`.
    pub quaternion_wxyz: [f32; 4],
}

impl Pose {
    /// The identity pose at the world origin.
    pub const IDENTITY: Self = Self {
        position_m: [0.0; 3],
        quaternion_wxyz: [1.0, 0.0, 0.0, 0.0],
    };

    /// True when all components are finite and the quaternion has unit norm
    /// within `1e-3`.
    pub fn is_valid(&self) -> bool {
        let finite = self
            .position_m
            .iter()
            .chain(self.quaternion_wxyz.iter())
            .all(|v| v.is_finite());
        let n2: f32 = self.quaternion_wxyz.iter().map(|v| v * v).sum();
        finite && (n2 - 1.0).abs() < 2e-3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_pose_is_valid_and_a_scaled_quaternion_is_not() {
        assert!(Pose::IDENTITY.is_valid());
        let bad = Pose {
            quaternion_wxyz: [2.0, 0.0, 0.0, 0.0],
            ..Pose::IDENTITY
        };
        assert!(!bad.is_valid());
    }
}
