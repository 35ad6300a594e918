//! Forward kinematics of a serial revolute chain built from a [`RobotModel`].

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use twinarm_shared::{JOINT_COUNT, JointVector, ModelError, Origin, Pose, RobotModel};

/// A rigid transform: rotation matrix and translation (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iso {
    /// Rotation; its columns are the frame's x, y, z axes in the parent frame.
    pub r: Matrix3<f32>,
    /// Origin of the frame in the parent frame, metres.
    pub t: Vector3<f32>,
}

impl Iso {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            r: Matrix3::identity(),
            t: Vector3::zeros(),
        }
    }

    /// The transform of a URDF `<origin xyz rpy>`.
    pub fn from_origin(o: &Origin) -> Self {
        let [roll, pitch, yaw] = o.rpy_rad;
        let r = Rotation3::from_euler_angles(roll, pitch, yaw).into_inner();
        Self {
            r,
            t: Vector3::new(o.xyz_m[0], o.xyz_m[1], o.xyz_m[2]),
        }
    }

    /// `self * other`.
    pub fn compose(&self, other: &Iso) -> Iso {
        Iso {
            r: self.r * other.r,
            t: self.r * other.t + self.t,
        }
    }

    /// The frame's z axis in the parent frame.
    pub fn z_axis(&self) -> Vector3<f32> {
        self.r.column(2).into_owned()
    }

    /// The frame's x axis in the parent frame.
    pub fn x_axis(&self) -> Vector3<f32> {
        self.r.column(0).into_owned()
    }

    /// As a [`Pose`] (position and unit quaternion `[w, x, y, z]`).
    pub fn to_pose(&self) -> Pose {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(self.r));
        // one hemisphere, so equal rotations print equal quaternions
        let q = if q.w < 0.0 { -q.into_inner() } else { q.into_inner() };
        Pose {
            position_m: [self.t.x, self.t.y, self.t.z],
            quaternion_wxyz: [q.w, q.i, q.j, q.k],
        }
    }
}

/// Every frame of the arm at one joint vector, in world coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Frames {
    /// Frame of link `i + 1` (the frame of joint `i + 1` after its rotation):
    /// its origin is the joint origin, its axis the joint axis.
    pub joints: [Iso; JOINT_COUNT],
    /// World frame of each joint's rotation axis (unit vectors).
    pub axes: [Vector3<f32>; JOINT_COUNT],
    /// The flange (`Link_6`) frame.
    pub flange: Iso,
    /// The tool centre point frame.
    pub tcp: Iso,
}

/// The kinematic chain with fixed transforms precomputed, ready for FK and IK.
#[derive(Clone, Copy, Debug)]
pub struct Chain {
    base: Iso,
    /// `base` composed with joint 1's origin: the fixed part of joint 1's frame.
    first_fixed: Iso,
    origins: [Iso; JOINT_COUNT],
    axes_local: [Vector3<f32>; JOINT_COUNT],
    axis_is_z: [bool; JOINT_COUNT],
    lower_rad: [f32; JOINT_COUNT],
    upper_rad: [f32; JOINT_COUNT],
    tool: Iso,
    reach_m: f32,
}

impl Chain {
    /// Validates `model` and precomputes its fixed transforms.
    pub fn new(model: &RobotModel) -> Result<Self, ModelError> {
        model.validate()?;
        let mut origins = [Iso::identity(); JOINT_COUNT];
        let mut axes_local = [Vector3::z(); JOINT_COUNT];
        let mut axis_is_z = [true; JOINT_COUNT];
        let mut lower_rad = [0.0; JOINT_COUNT];
        let mut upper_rad = [0.0; JOINT_COUNT];
        for (i, j) in model.joints.iter().enumerate() {
            origins[i] = Iso::from_origin(&j.origin);
            let a = Vector3::new(j.axis[0], j.axis[1], j.axis[2]).normalize();
            axes_local[i] = a;
            axis_is_z[i] = j.axis == [0.0, 0.0, 1.0];
            lower_rad[i] = j.lower_rad;
            upper_rad[i] = j.upper_rad;
        }
        // no point of the chain beyond joint 1 is farther from joint 1's origin
        // than the sum of the offsets after it, whatever the joint angles
        let tool = Iso::from_origin(&model.tool.tcp);
        let reach_m = origins[1..].iter().map(|o| o.t.norm()).sum::<f32>() + tool.t.norm();
        let base = Iso::from_origin(&model.base);
        Ok(Self {
            reach_m,
            base,
            first_fixed: base.compose(&origins[0]),
            origins,
            axes_local,
            axis_is_z,
            lower_rad,
            upper_rad,
            tool,
        })
    }

    /// Lower joint limits, radians.
    pub fn lower_rad(&self) -> &[f32; JOINT_COUNT] {
        &self.lower_rad
    }

    /// Upper joint limits, radians.
    pub fn upper_rad(&self) -> &[f32; JOINT_COUNT] {
        &self.upper_rad
    }

    /// The fixed transform of each joint in its parent's frame (joint 1's in
    /// the base frame), before the joint's own turn.
    pub fn origins(&self) -> &[Iso; JOINT_COUNT] {
        &self.origins
    }

    /// The base in the world frame.
    pub fn base(&self) -> &Iso {
        &self.base
    }

    /// The TCP in the flange frame.
    pub fn tool(&self) -> &Iso {
        &self.tool
    }

    /// True when `p` (world, metres) is beyond any TCP position: farther from
    /// joint 1's origin than the sum of every offset after it.
    pub fn beyond_reach(&self, p: &Vector3<f32>) -> bool {
        let o1 = self.base.compose(&self.origins[0]).t;
        (p - o1).norm() > self.reach_m
    }

    /// True when every joint is finite and within its limits.
    pub fn within_limits(&self, q: &JointVector) -> bool {
        q.rad
            .iter()
            .zip(self.lower_rad.iter().zip(self.upper_rad.iter()))
            .all(|(&v, (&lo, &hi))| v.is_finite() && v >= lo && v <= hi)
    }

    /// All frames at joint vector `q`.
    pub fn forward(&self, q: &JointVector) -> Frames {
        let mut axes = [Vector3::z(); JOINT_COUNT];
        let joints = self.walk(q, |i, fixed_r| axes[i] = fixed_r * self.axes_local[i]);
        let flange = joints[JOINT_COUNT - 1];
        Frames {
            joints,
            axes,
            flange,
            tcp: flange.compose(&self.tool),
        }
    }

    /// The frames of links 1 ..= 6 at `q`, as [`Frames::joints`] has them
    /// (bit for bit), without the axes and the TCP: what posing the links
    /// needs.
    pub fn link_frames(&self, q: &JointVector) -> [Iso; JOINT_COUNT] {
        self.walk(q, |_, _| ())
    }

    /// The frames of links 1 ..= 6 at `q`, down the chain; `axis(i, r)` is
    /// told each joint's fixed rotation `r` (its frame before its own turn).
    #[inline(always)]
    fn walk(&self, q: &JointVector, mut axis: impl FnMut(usize, &Matrix3<f32>)) -> [Iso; JOINT_COUNT] {
        let mut joints = [Iso::identity(); JOINT_COUNT];
        let mut parent = self.base;
        for (i, slot) in joints.iter_mut().enumerate() {
            let fixed = if i == 0 {
                self.first_fixed
            } else {
                parent.compose(&self.origins[i])
            };
            let (s, c) = libm::sincosf(q.rad[i]);
            let r = if self.axis_is_z[i] {
                let c0 = fixed.r.column(0).into_owned();
                let c1 = fixed.r.column(1).into_owned();
                let c2 = fixed.r.column(2).into_owned();
                Matrix3::from_columns(&[c0 * c + c1 * s, c1 * c - c0 * s, c2])
            } else {
                fixed.r * rodrigues(&self.axes_local[i], s, c)
            };
            axis(i, &fixed.r);
            let frame = Iso { r, t: fixed.t };
            *slot = frame;
            parent = frame;
        }
        joints
    }

    /// The TCP frame at `q` (cheaper to read than a full [`Frames`]).
    pub fn tcp(&self, q: &JointVector) -> Iso {
        self.forward(q).tcp
    }
}

/// Rotation matrix about unit axis `a` by the angle whose sine and cosine are `s`, `c`.
pub(crate) fn rodrigues(a: &Vector3<f32>, s: f32, c: f32) -> Matrix3<f32> {
    let k = a.cross_matrix();
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use twinarm_shared::JAKA_ZU3;

    fn close(a: Vector3<f32>, b: [f32; 3], tol: f32) -> bool {
        (a - Vector3::new(b[0], b[1], b[2])).norm() < tol
    }

    proptest::proptest! {
        /// The link frames alone are forward's, bit for bit, and the
        /// flange is the last of them.
        #[test]
        fn link_frames_are_forwards_joints_bit_for_bit(u in proptest::array::uniform6(0.0f32..=1.0)) {
            let c = Chain::new(&JAKA_ZU3).unwrap();
            let mut q = JointVector::ZERO;
            for (i, v) in q.rad.iter_mut().enumerate() {
                *v = c.lower_rad()[i] + u[i] * (c.upper_rad()[i] - c.lower_rad()[i]);
            }
            let f = c.forward(&q);
            let l = c.link_frames(&q);
            for (a, b) in f.joints.iter().zip(l.iter()) {
                proptest::prop_assert!(a.r.iter().chain(a.t.iter()).map(|v| v.to_bits()).eq(b.r.iter().chain(b.t.iter()).map(|v| v.to_bits())));
            }
            proptest::prop_assert_eq!(f.flange.t, l[JOINT_COUNT - 1].t);
        }
    }

    #[test]
    fn zero_pose_matches_the_urdf_chain_computed_by_hand() {
        // q = 0: the arm lies along +x. Base at (-0.002, 0, -1e-5); shoulder 0.15055 up;
        // upper arm 0.248 along x; forearm 0.228 along x and 0.115 towards +y (its -z);
        // wrist 1 0.1175 down; wrist 2 0.1065 towards -y; the flange looks along -y.
        let c = Chain::new(&JAKA_ZU3).unwrap();
        let f = c.forward(&JointVector::ZERO);
        let z0 = 0.15054;
        assert!(close(f.joints[0].t, [-0.002, 0.0, z0], 1e-6));
        assert!(close(f.joints[1].t, [-0.002, 0.0, z0], 1e-6));
        assert!(close(f.joints[2].t, [0.246, 0.0, z0], 1e-5));
        assert!(close(f.joints[3].t, [0.474, 0.115, z0], 2e-5));
        assert!(close(f.joints[4].t, [0.474, 0.115, z0 - 0.1175], 2e-5));
        assert!(close(f.joints[5].t, [0.474, 0.0085, z0 - 0.1175], 2e-5));
        assert!(close(f.flange.z_axis(), [0.0, -1.0, 0.0], 1e-4));
        assert!(close(f.tcp.t, [0.474, 0.0085 - 0.145, z0 - 0.1175], 2e-5));
        // joint axes: 1 up, 2..4 along -y, 5 along -z, 6 along -y
        assert!(close(f.axes[0], [0.0, 0.0, 1.0], 1e-4));
        for i in 1..4 {
            assert!(close(f.axes[i], [0.0, -1.0, 0.0], 1e-4));
        }
        assert!(close(f.axes[4], [0.0, 0.0, -1.0], 1e-4));
        assert!(close(f.axes[5], [0.0, -1.0, 0.0], 1e-4));
    }

    #[test]
    fn moveit_pose_1_points_the_flange_straight_down() {
        // pose_1 = (0, pi/2, -pi/2, pi/2, pi/2, 0): upper arm straight up, forearm
        // along +x, wrist 1 down, flange down. By hand: joint 3 at (-0.002, 0, 0.15054+0.248);
        // joint 4 = +0.228 in x, +0.115 in y; joint 5 = -0.1175 in z;
        // joint 6 = +0.1065 in y... then the flange looks along -z.
        let c = Chain::new(&JAKA_ZU3).unwrap();
        let q = JointVector::from_rad([0.0, 1.5707, -1.5707, 1.5707, 1.5707, 0.0]);
        let f = c.forward(&q);
        let z0 = 0.15054;
        assert!(close(f.joints[2].t, [-0.002, 0.0, z0 + 0.248], 1e-4));
        assert!(close(f.joints[3].t, [0.226, 0.115, z0 + 0.248], 2e-4));
        assert!(close(f.joints[4].t, [0.226 + 0.1175, 0.115, z0 + 0.248], 2e-4));
        assert!(close(f.flange.z_axis(), [0.0, 0.0, -1.0], 1e-3));
        assert!(close(f.tcp.t - f.flange.t, [0.0, 0.0, -0.145], 2e-4));
    }

    #[test]
    fn tcp_pose_quaternion_is_unit_and_in_the_upper_hemisphere() {
        let c = Chain::new(&JAKA_ZU3).unwrap();
        let p = c
            .tcp(&JointVector::from_rad([0.3, 1.0, -0.7, 2.0, 1.1, -0.4]))
            .to_pose();
        assert!(p.is_valid());
        assert!(p.quaternion_wxyz[0] >= 0.0);
    }
}
