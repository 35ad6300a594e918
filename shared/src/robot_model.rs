//! The robot model as data: joint origins, axes and limits, link collision
//! boxes and the tool, with validation that names the offending field.

use core::fmt;

use crate::joints::{JOINT_COUNT, JointVector};

/// Number of links, `Link_0` (base) to `Link_6` (flange).
pub const LINK_COUNT: usize = JOINT_COUNT + 1;

/// A fixed transform in the parent frame, as in a URDF `<origin>`: translation
/// in metres, then roll-pitch-yaw in radians (fixed axes x, y, z).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct Origin {
    /// Translation in the parent frame, metres.
    pub xyz_m: [f32; 3],
    /// Roll, pitch, yaw, radians.
    pub rpy_rad: [f32; 3],
}

/// One revolute joint: where it sits in its parent link, its axis, its limits.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct JointSpec {
    /// Joint frame in the parent link frame.
    pub origin: Origin,
    /// Rotation axis in the joint frame (unit vector).
    pub axis: [f32; 3],
    /// Lower position limit, radians.
    pub lower_rad: f32,
    /// Upper position limit, radians.
    pub upper_rad: f32,
    /// Velocity limit, radians per second.
    pub velocity_rad_s: f32,
}

/// A link's collision shape: a box, axis-aligned in the link's own frame,
/// from corner `min_m` to corner `max_m`. It covers the real link when it
/// contains the convex hull of the link's mesh (every hull point).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct LinkBox {
    /// The smallest corner in the link frame, metres.
    pub min_m: [f32; 3],
    /// The largest corner in the link frame, metres.
    pub max_m: [f32; 3],
}

impl LinkBox {
    /// The box's centre in the link frame, metres.
    pub fn center_m(&self) -> [f32; 3] {
        [
            0.5 * (self.min_m[0] + self.max_m[0]),
            0.5 * (self.min_m[1] + self.max_m[1]),
            0.5 * (self.min_m[2] + self.max_m[2]),
        ]
    }

    /// The box's half sizes along the link frame's axes, metres.
    pub fn half_extents_m(&self) -> [f32; 3] {
        [
            0.5 * (self.max_m[0] - self.min_m[0]),
            0.5 * (self.max_m[1] - self.min_m[1]),
            0.5 * (self.max_m[2] - self.min_m[2]),
        ]
    }

    /// The signed distance from `p` (link frame, metres) to the box's
    /// surface: negative inside, 0 on a face, positive outside.
    pub fn signed_distance_m(&self, p: &[f32; 3]) -> f32 {
        let c = self.center_m();
        let h = self.half_extents_m();
        let q = [
            abs(p[0] - c[0]) - h[0],
            abs(p[1] - c[1]) - h[1],
            abs(p[2] - c[2]) - h[2],
        ];
        let outside = [q[0].max(0.0), q[1].max(0.0), q[2].max(0.0)];
        let inside = q[0].max(q[1]).max(q[2]).min(0.0);
        norm(&outside) + inside
    }
}

/// The tool on the flange (the two-finger gripper).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct ToolSpec {
    /// The tool centre point (the catch centre between the finger pads) in the
    /// flange frame. Its z axis is the approach direction, its x axis the
    /// direction in which the fingers close.
    pub tcp: Origin,
    /// Distance from the flange face to the fingertips along the tool axis, metres.
    pub fingertip_length_m: f32,
}

/// How the arm's controller is held to a streamed servo target.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct ServoSpec {
    /// The largest distance of a measured joint from the executor's last
    /// setpoint, radians, before the executor faults (the following-error
    /// bound on this arm: its servo lag plus the transport of the
    /// measurement), at most [`MAX_FOLLOWING_ERROR_RAD`].
    pub following_error_rad: f32,
}

/// The largest following-error bound a robot file may set, radians.
pub const MAX_FOLLOWING_ERROR_RAD: f32 = 0.5;

/// A serial six-joint arm with a tool.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
#[repr(C)]
pub struct RobotModel {
    /// The fixed joint from the world frame to `Link_0`.
    pub base: Origin,
    /// Joint 1 to joint 6.
    pub joints: [JointSpec; JOINT_COUNT],
    /// One collision box per link, `Link_0` (base) to `Link_6` (flange), each
    /// in its own link frame.
    pub link_boxes: [LinkBox; LINK_COUNT],
    /// The tool; the flange frame is the `Link_6` frame.
    pub tool: ToolSpec,
    /// The servo link's bound.
    pub servo: ServoSpec,
}

/// A field of [`RobotModel`], named as in the robot file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ModelField {
    /// `base.xyz_m` or `base.rpy_rad`.
    Base,
    /// `joints[i].origin`.
    JointOrigin(u8),
    /// `joints[i].axis`.
    JointAxis(u8),
    /// `joints[i].lower_rad` / `joints[i].upper_rad`.
    JointLimits(u8),
    /// `joints[i].velocity_rad_s`.
    JointVelocity(u8),
    /// `link_boxes[i]` (the box of `Link_i`).
    LinkBox(u8),
    /// `tool.tcp`.
    ToolTcp,
    /// `tool.fingertip_length_m`.
    ToolFingertipLength,
    /// `servo.following_error_rad`.
    ServoFollowingError,
}

impl fmt::Display for ModelField {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Base => write!(f, "base"),
            Self::JointOrigin(i) => write!(f, "joints[{i}].origin (joint_{})", i + 1),
            Self::JointAxis(i) => write!(f, "joints[{i}].axis (joint_{})", i + 1),
            Self::JointLimits(i) => write!(f, "joints[{i}].lower_rad/upper_rad (joint_{})", i + 1),
            Self::JointVelocity(i) => write!(f, "joints[{i}].velocity_rad_s (joint_{})", i + 1),
            Self::LinkBox(i) => write!(f, "link_boxes[{i}].min_m/max_m (Link_{i})"),
            Self::ToolTcp => write!(f, "tool.tcp"),
            Self::ToolFingertipLength => write!(f, "tool.fingertip_length_m"),
            Self::ServoFollowingError => write!(f, "servo.following_error_rad"),
        }
    }
}

/// Why a robot model was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ModelError {
    /// A value is NaN or infinite.
    NotFinite(ModelField),
    /// A joint axis is not a unit vector (norm outside 1 +- 1e-3).
    AxisNotUnit(ModelField),
    /// A lower limit is not below its upper limit, or a limit is beyond +-2 turns.
    LimitsInvalid(ModelField),
    /// A velocity limit or length is zero or negative, or a box's `max_m` is
    /// not above its `min_m` on every axis.
    NotPositive(ModelField),
    /// A length is implausible for a 3 kg-payload arm (beyond 1 m).
    OutOfRange(ModelField),
}

impl ModelError {
    /// The field the error is about.
    pub fn field(&self) -> ModelField {
        match *self {
            Self::NotFinite(f)
            | Self::AxisNotUnit(f)
            | Self::LimitsInvalid(f)
            | Self::NotPositive(f)
            | Self::OutOfRange(f) => f,
        }
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotFinite(fl) => write!(f, "{fl}: value is not a finite number"),
            Self::AxisNotUnit(fl) => write!(f, "{fl}: axis must be a unit vector"),
            Self::LimitsInvalid(fl) => {
                write!(
                    f,
                    "{fl}: lower limit must be below upper limit, both within +-12.57 rad"
                )
            }
            Self::NotPositive(fl) => write!(f, "{fl}: must be greater than zero (a box: max_m above min_m)"),
            Self::OutOfRange(ModelField::ServoFollowingError) => write!(
                f,
                "{}: out of range (up to {MAX_FOLLOWING_ERROR_RAD} rad)",
                ModelField::ServoFollowingError
            ),
            Self::OutOfRange(fl) => write!(f, "{fl}: out of range (lengths up to 1 m)"),
        }
    }
}

impl core::error::Error for ModelError {}

/// Largest plausible offset or length in the model, metres.
const MAX_LENGTH_M: f32 = 1.0;
/// Joint limits beyond two turns are refused.
const MAX_LIMIT_RAD: f32 = 4.0 * core::f32::consts::PI;

fn all_finite(values: &[f32]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn abs(v: f32) -> f32 {
    if v < 0.0 { -v } else { v }
}

fn norm(v: &[f32; 3]) -> f32 {
    let n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    // no libm here: one Newton step on a good guess is enough to compare to 1 +- 1e-3
    if n2 <= 0.0 {
        return 0.0;
    }
    let mut x = if n2 > 1.0 { n2 } else { 1.0 };
    for _ in 0..32 {
        x = 0.5 * (x + n2 / x);
    }
    x
}

fn check_origin(o: &Origin, field: ModelField) -> Result<(), ModelError> {
    if !all_finite(&o.xyz_m) || !all_finite(&o.rpy_rad) {
        return Err(ModelError::NotFinite(field));
    }
    if norm(&o.xyz_m) > MAX_LENGTH_M {
        return Err(ModelError::OutOfRange(field));
    }
    Ok(())
}

impl RobotModel {
    /// Checks every field; the first problem found is returned, naming its field.
    pub fn validate(&self) -> Result<(), ModelError> {
        check_origin(&self.base, ModelField::Base)?;
        for (i, j) in self.joints.iter().enumerate() {
            let i = i as u8;
            check_origin(&j.origin, ModelField::JointOrigin(i))?;
            if !all_finite(&j.axis) {
                return Err(ModelError::NotFinite(ModelField::JointAxis(i)));
            }
            if (norm(&j.axis) - 1.0).abs() > 1e-3 {
                return Err(ModelError::AxisNotUnit(ModelField::JointAxis(i)));
            }
            if !j.lower_rad.is_finite() || !j.upper_rad.is_finite() {
                return Err(ModelError::NotFinite(ModelField::JointLimits(i)));
            }
            if j.lower_rad >= j.upper_rad || j.lower_rad < -MAX_LIMIT_RAD || j.upper_rad > MAX_LIMIT_RAD {
                return Err(ModelError::LimitsInvalid(ModelField::JointLimits(i)));
            }
            if !j.velocity_rad_s.is_finite() {
                return Err(ModelError::NotFinite(ModelField::JointVelocity(i)));
            }
            if j.velocity_rad_s <= 0.0 {
                return Err(ModelError::NotPositive(ModelField::JointVelocity(i)));
            }
        }
        for (i, b) in self.link_boxes.iter().enumerate() {
            let field = ModelField::LinkBox(i as u8);
            if !all_finite(&b.min_m) || !all_finite(&b.max_m) {
                return Err(ModelError::NotFinite(field));
            }
            if norm(&b.min_m) > MAX_LENGTH_M || norm(&b.max_m) > MAX_LENGTH_M {
                return Err(ModelError::OutOfRange(field));
            }
            if b.min_m.iter().zip(b.max_m.iter()).any(|(lo, hi)| lo >= hi) {
                return Err(ModelError::NotPositive(field));
            }
        }
        check_origin(&self.tool.tcp, ModelField::ToolTcp)?;
        let l = self.tool.fingertip_length_m;
        if !l.is_finite() {
            return Err(ModelError::NotFinite(ModelField::ToolFingertipLength));
        }
        if l <= 0.0 {
            return Err(ModelError::NotPositive(ModelField::ToolFingertipLength));
        }
        if l > MAX_LENGTH_M {
            return Err(ModelError::OutOfRange(ModelField::ToolFingertipLength));
        }
        let e = self.servo.following_error_rad;
        if !e.is_finite() {
            return Err(ModelError::NotFinite(ModelField::ServoFollowingError));
        }
        if e <= 0.0 {
            return Err(ModelError::NotPositive(ModelField::ServoFollowingError));
        }
        if e > MAX_FOLLOWING_ERROR_RAD {
            return Err(ModelError::OutOfRange(ModelField::ServoFollowingError));
        }
        Ok(())
    }

    /// True when every joint of `q` is finite and within its limits.
    pub fn within_limits(&self, q: &JointVector) -> bool {
        self.joints
            .iter()
            .zip(q.rad.iter())
            .all(|(j, &v)| v.is_finite() && v >= j.lower_rad && v <= j.upper_rad)
    }

    /// `q` with every joint clamped into its limits (NaN becomes the lower limit).
    pub fn clamp(&self, q: &JointVector) -> JointVector {
        let mut out = *q;
        for (v, j) in out.rad.iter_mut().zip(self.joints.iter()) {
            *v = if v.is_nan() {
                j.lower_rad
            } else {
                v.clamp(j.lower_rad, j.upper_rad)
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::JAKA_ZU3;

    #[test]
    fn built_in_model_is_valid() {
        assert_eq!(JAKA_ZU3.validate(), Ok(()));
    }

    #[test]
    fn inverted_limits_are_refused_naming_the_joint() {
        let mut m = JAKA_ZU3;
        m.joints[2].lower_rad = 1.0;
        m.joints[2].upper_rad = -1.0;
        let e = m.validate().unwrap_err();
        assert_eq!(e, ModelError::LimitsInvalid(ModelField::JointLimits(2)));
        assert_eq!(e.field(), ModelField::JointLimits(2));
    }

    #[test]
    fn nan_origin_and_an_empty_box_are_refused() {
        let mut m = JAKA_ZU3;
        m.joints[4].origin.xyz_m[1] = f32::NAN;
        assert_eq!(m.validate(), Err(ModelError::NotFinite(ModelField::JointOrigin(4))));
        let mut m = JAKA_ZU3;
        m.link_boxes[3].max_m[1] = m.link_boxes[3].min_m[1];
        assert_eq!(m.validate(), Err(ModelError::NotPositive(ModelField::LinkBox(3))));
        let mut m = JAKA_ZU3;
        m.link_boxes[5].min_m[0] = f32::INFINITY;
        assert_eq!(m.validate(), Err(ModelError::NotFinite(ModelField::LinkBox(5))));
    }

    #[test]
    fn a_box_s_signed_distance_is_negative_inside_and_the_gap_outside() {
        let b = LinkBox {
            min_m: [-1.0, -2.0, 0.0],
            max_m: [1.0, 2.0, 4.0],
        };
        assert_eq!(b.center_m(), [0.0, 0.0, 2.0]);
        assert_eq!(b.half_extents_m(), [1.0, 2.0, 2.0]);
        assert!((b.signed_distance_m(&[0.0, 0.0, 2.0]) + 1.0).abs() < 1e-6);
        assert!(b.signed_distance_m(&[1.0, 0.0, 2.0]).abs() < 1e-6);
        assert!((b.signed_distance_m(&[4.0, 6.0, 2.0]) - 5.0).abs() < 1e-5);
    }

    #[test]
    fn non_unit_axis_is_refused() {
        let mut m = JAKA_ZU3;
        m.joints[0].axis = [0.0, 0.0, 2.0];
        assert_eq!(m.validate(), Err(ModelError::AxisNotUnit(ModelField::JointAxis(0))));
    }

    #[test]
    fn clamp_brings_joints_into_limits() {
        let q = JointVector::from_rad([100.0, -100.0, f32::NAN, 0.0, 0.0, 0.0]);
        let c = JAKA_ZU3.clamp(&q);
        assert!(JAKA_ZU3.within_limits(&c));
        assert!(!JAKA_ZU3.within_limits(&q));
    }
}
