//! Joint vectors: six revolute joints, radians.

/// Number of joints of the arm.
pub const JOINT_COUNT: usize = 6;

/// Joint positions of the six-axis arm, in radians, joint 1 first.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
pub struct JointVector {
    /// Joint angles, radians.
    pub rad: [f32; JOINT_COUNT],
}

impl JointVector {
    /// All joints at zero.
    pub const ZERO: Self = Self {
        rad: [0.0; JOINT_COUNT],
    };

    /// Joint vector from radians.
    pub const fn from_rad(rad: [f32; JOINT_COUNT]) -> Self {
        Self { rad }
    }

    /// True when every component is finite (no NaN or infinity).
    pub fn is_finite(&self) -> bool {
        self.rad.iter().all(|q| q.is_finite())
    }

    /// Largest absolute per-joint difference to `other`, radians.
    pub fn max_abs_diff_rad(&self, other: &Self) -> f32 {
        let mut m = 0.0_f32;
        for (a, b) in self.rad.iter().zip(other.rad.iter()) {
            let d = (a - b).abs();
            if d > m {
                m = d;
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_joint_vector_is_not_finite() {
        let mut q = JointVector::ZERO;
        assert!(q.is_finite());
        q.rad[3] = f32::NAN;
        assert!(!q.is_finite());
    }

    #[test]
    fn max_abs_diff_picks_the_largest_joint_difference() {
        let a = JointVector::from_rad([0.0, 1.0, 0.0, 0.0, -2.0, 0.0]);
        let b = JointVector::from_rad([0.1, 1.0, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(a.max_abs_diff_rad(&b), 3.0);
    }
}
