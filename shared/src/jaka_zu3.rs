//! The JAKA Zu3 as a built-in model, from the official URDF
//! (JakaCobot/jaka_robot, `jaka_robot_v2.2/src/jaka_description/urdf/jaka_zu3.urdf`),
//! with the CTEK two-finger gripper as its tool. `assets/robot/jaka_zu3.toml`
//! holds the same numbers as data; a host test keeps the two equal.

// The URDF writes 1.5708, 3.14 and 6.28 where pi/2, pi and 2 pi are meant; the
// model keeps its digits, so these are not the `core::f32::consts` values.
#![allow(clippy::approx_constant)]

use crate::robot_model::{Capsule, JointSpec, Origin, RobotModel, ToolSpec};

const Z: [f32; 3] = [0.0, 0.0, 1.0];

const fn joint(xyz_m: [f32; 3], rpy_rad: [f32; 3], lower_rad: f32, upper_rad: f32, velocity_rad_s: f32) -> JointSpec {
    JointSpec {
        origin: Origin { xyz_m, rpy_rad },
        axis: Z,
        lower_rad,
        upper_rad,
        velocity_rad_s,
    }
}

const fn capsule(link: u8, a_m: [f32; 3], b_m: [f32; 3], radius_m: f32) -> Capsule {
    Capsule {
        link,
        a_m,
        b_m,
        radius_m,
    }
}

/// The JAKA Zu3 with the CTEK CTP2F50 gripper.
///
/// Joint origins, axes, limits and velocities are the URDF's, digit for digit
/// (including its 1.5708 for pi/2). Capsules cover the segments between joint
/// origins with the tube radii of the official STL meshes' bounding boxes.
/// The tool lengths are chosen, not measured: measure them on the real cell.
pub const JAKA_ZU3: RobotModel = RobotModel {
    base: Origin {
        xyz_m: [-0.002, 0.0, -0.00001],
        rpy_rad: [0.0, 0.0, 0.0],
    },
    joints: [
        joint([0.0, 0.0, 0.15055], [0.0, 0.0, 0.0], -6.28, 6.28, 3.14),
        joint([0.0, 0.0, 0.0], [1.5708, 0.0, 0.0], -1.48, 4.62, 3.14),
        joint([0.248, 0.0, 0.0], [0.0, 0.0, 0.0], -3.05, 3.05, 3.14),
        joint([0.228, 1.1925e-05, -0.115], [0.0, 0.0, 0.0], -1.48, 4.62, 3.84),
        joint([0.0, -0.1175, 0.0], [1.5708, 0.0, 0.0], -6.28, 6.28, 3.84),
        joint([0.0, 0.1065, 0.0], [-1.5708, 0.0, 0.0], -6.28, 6.28, 3.84),
    ],
    capsules: [
        capsule(0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.086], 0.0645),
        capsule(1, [0.0, 0.0, -0.0645], [0.0, 0.0, 0.0], 0.0645),
        capsule(2, [0.0, 0.0, 0.0], [0.248, 0.0, 0.0], 0.047),
        capsule(3, [0.0, 0.0, 0.0], [0.228, 0.0, 0.0], 0.0405),
        capsule(4, [0.0, 0.0, 0.115], [0.0, 0.0, 0.0], 0.035),
        capsule(4, [0.0, 0.0, 0.0], [0.0, -0.1175, 0.0], 0.035),
        capsule(5, [0.0, 0.0, 0.0], [0.0, 0.1065, 0.0], 0.035),
        capsule(6, [0.0, 0.0, -0.0305], [0.0, 0.0, 0.0], 0.034),
    ],
    tool: ToolSpec {
        tcp: Origin {
            xyz_m: [0.0, 0.0, 0.145],
            rpy_rad: [0.0, 0.0, 0.0],
        },
        fingertip_length_m: 0.160,
    },
};
